"""The G-code's XY lattice: the planner puts every NL-point on it, so lines are checked as they are written.

G-code carries 3 decimals. A point moved by that rounding can cross a jump of the C-space (a
sample entering the cone's rim, the block's edge: the C-space rises by millimetres within 1e-4 mm),
and on a slope it moves the tip into the surface by up to cot(half-angle) * 0.0007 mm; rounding Z up
covers neither. So the planner rounds each NL-point's XY to the lattice (:data:`LATTICE_MM`, in the
design's coordinates) *before* it takes the point's height (``NLSurface.height_at`` there) and checks
the line to it; travels run between those points. The writer places them with an offset rounded to
the same lattice, so the digits written are the points planned and checked.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: The G-code's XY resolution (mm): 3 decimals.
LATTICE_MM = 1e-3


def on_lattice(values_mm) -> np.ndarray:
    """``values_mm`` rounded to the nearest multiple of :data:`LATTICE_MM` (halves away from zero), mm.

    >>> on_lattice([1.0004, -2.0006, 3.0]).tolist()
    [1.0, -2.001, 3.0]
    """
    v = np.asarray(values_mm, dtype=np.float64) / LATTICE_MM
    return np.sign(v) * np.floor(np.abs(v) + 0.5) * LATTICE_MM


@numba.njit(cache=True)
def snap(value_mm):
    """One value on the lattice, exactly as :func:`on_lattice` rounds it (numba)."""
    v = value_mm / LATTICE_MM
    return math.copysign(math.floor(abs(v) + 0.5), v) * LATTICE_MM
