"""The head's parts one by one, as the collision check's kernels read them: to name the part a collision is by.

The lower envelope T of a head is the lowest of its parts' (:mod:`nozzlepath.cspace.nozzle`), so a move's
penetration max D - z - T is the largest of its parts' own. The round part (tip face, cone, shoulder) is one
profile in the kernels, so it is taken nested: the face alone, the face and cone, the whole round part; each box
or disc (heater block, sock, duct, probe, gantry) with only a point tip beside it (the kernels always have a
round part). The deepest part is then the first of these, in this order, that reaches the whole head's
penetration: a nested kernel reaches it only by its outer ring where the inner ones did not, and a box's point tip
is never deeper than the face. Names as :func:`nozzlepath.cspace.toolhead.head_dict` gives them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..cspace.nozzle import Nozzle
from ..cspace.pyramid import kernel_params


class PartKernels(NamedTuple):
    """Each part's kernel, packed for numba (P parts; cells and mm as :class:`~nozzlepath.cspace.pyramid.KernelParams`).
    """

    names: tuple              # the parts: tip face, cone, shoulder if any, then the boxes and discs in kernel order
    scalars: np.ndarray       # (P, 4): r_tip, reach2, slope, cone_h of each part's kernel
    boxes: np.ndarray         # (nb, 5): every box row of the head's kernel
    discs: np.ndarray         # (nd, 4): every disc row
    box_span: np.ndarray      # (P, 2) int64: each part's rows [lo, hi) of boxes
    disc_span: np.ndarray     # (P, 2) int64: each part's rows [lo, hi) of discs


def part_kernels(nozzle: Nozzle, spacing_mm: float) -> PartKernels:
    """The kernels of ``nozzle``'s parts one by one on a grid of ``spacing_mm`` (module docstring)."""
    kp = kernel_params(nozzle, spacing_mm)
    rc = nozzle.cone_radius_mm / spacing_mm
    names = ["tip face", "cone"]
    scalars = [(kp.r_tip, kp.r_tip * kp.r_tip, kp.slope, kp.cone_h), (kp.r_tip, rc * rc, kp.slope, kp.cone_h)]
    if nozzle.body_diameter_mm is not None:
        names.append("shoulder")
        scalars.append((kp.r_tip, kp.reach2, kp.slope, kp.cone_h))
    box_names = (["heater block"] if nozzle.has_block else []) + [p.name for p in nozzle.parts if not p.is_disc]
    disc_names = [p.name for p in nozzle.parts if p.is_disc]
    n_round = len(names)
    names += box_names + disc_names
    scalars += [(0.0, 0.0, kp.slope, kp.cone_h)] * (len(box_names) + len(disc_names))
    p = len(names)
    box_span = np.zeros((p, 2), np.int64)
    disc_span = np.zeros((p, 2), np.int64)
    for k in range(len(box_names)):
        box_span[n_round + k] = (k, k + 1)
    for k in range(len(disc_names)):
        disc_span[n_round + len(box_names) + k] = (k, k + 1)
    return PartKernels(tuple(names), np.array(scalars, np.float64), kp.boxes, kp.discs, box_span, disc_span)
