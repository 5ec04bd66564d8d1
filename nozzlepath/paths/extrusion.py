"""Extrusion along NL-lines: the paper's equations 1-3 and the slicer bead model, in one place.

Between successive NL-points i and j (paper eq. 1-3)::

    dl  = |p_j - p_i|                      (3-D Euclidean distance, mm)
    dE  = flow * rate * dl                 (mm of filament)
    E_j = E_i + dE

with ``rate = d_n^2 / d_f^2`` (``paper``, eq. 2: the filament volume equals a cylinder of the
aperture's diameter along the path) or ``rate = w * h_bead / (pi * d_f^2 / 4)`` (``bead``: a
w x h_bead rectangle of plastic per mm of path, the usual slicer model). No extrusion while
travelling to a new NL-line: E carries over unchanged.
"""

from __future__ import annotations

import math

import numpy as np

from ..cspace.nozzle import Nozzle
from .toolpath import ExtrusionParams


def filament_per_mm(nozzle: Nozzle, width_mm: float, params: ExtrusionParams) -> float:
    """Filament length fed per mm of NL-line (dE / dl), dimensionless.

    >>> round(filament_per_mm(Nozzle(aperture_mm=0.4, filament_diameter_mm=1.75), 0.45, ExtrusionParams()), 6)
    0.052245
    """
    df = nozzle.filament_diameter_mm
    if params.model == "paper":
        rate = nozzle.aperture_mm**2 / df**2
    else:
        rate = width_mm * params.bead_height_mm / (math.pi * df**2 / 4)
    return params.flow * rate


def extruder_positions(points_mm, rate: float, e0: float = 0.0) -> np.ndarray:
    """Absolute extruder positions E (mm) at each NL-point of a run (eq. 1-3).

    Parameters
    ----------
    points_mm : (n, 3) float, mm
        NL-points of one continuous run.
    rate : float
        dE / dl from :func:`filament_per_mm`.
    e0 : float
        Extruder position at the first point (mm).

    Returns
    -------
    (n,) float64, mm; ``e[0] == e0``.

    >>> extruder_positions([[0, 0, 0], [3, 4, 0], [3, 4, 12]], 0.5).tolist()
    [0.0, 2.5, 8.5]
    """
    p = np.asarray(points_mm, dtype=np.float64)
    dl = np.linalg.norm(np.diff(p, axis=0), axis=1)
    return e0 + np.concatenate(([0.0], np.cumsum(dl * rate)))
