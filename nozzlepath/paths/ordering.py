"""Ordering of many short extruding runs, and the low travel between them.

* :func:`chain_nearest`: greedy nearest-end chaining with reversal: from where the nozzle is, the run
  whose nearer end (start or end) is closest comes next, reversed when its end is the nearer one.
* :func:`low_travel`: the cheaper of two collision-free travels from NL-point a to NL-point b: the
  planner's own (:func:`nozzlepath.paths.travel.route_between`: straight at the exact supremum of the
  C-space along the XY segment plus the clearance, or around the part) and a sloped one that follows the straight line
  a -> b raised by its exact gouge (``field.line_dev`` with no early stop, never under-reported) plus
  the clearance. Both clear the C-space (and the beads laid, where given) by the clearance everywhere;
  the sloped one saves the climb when a and b are at different heights on a concave or straight stretch.
  Neither goes to the safe height.
"""

from __future__ import annotations

import numpy as np

from ..cspace import field as nlfield
from ..cspace.nlsurface import NLSurface
from .travel import route_between


def chain_nearest(starts_xy, ends_xy, from_xy, reversible=None) -> tuple[np.ndarray, np.ndarray]:
    """Greedy nearest-end order of runs: ``(order, reversed)`` (both (n,)), starting next to ``from_xy``.

    Parameters
    ----------
    starts_xy, ends_xy : (n, 2) float, mm
        First and last XY point of each run.
    from_xy : (2,) float, mm
        Where the nozzle is before the first run.
    reversible : (n,) bool, optional
        Runs that may be printed end to start (default: all); the others are entered at their start.

    Ties go to the lower index, the start before the end, so the order is deterministic.

    >>> o, r = chain_nearest([[0, 0], [5, 0]], [[1, 0], [2, 0]], [6, 0])
    >>> o.tolist(), r.tolist()
    ([1, 0], [False, True])
    """
    s = np.asarray(starts_xy, dtype=np.float64).reshape(-1, 2)
    e = np.asarray(ends_xy, dtype=np.float64).reshape(-1, 2)
    n = s.shape[0]
    left = np.ones(n, dtype=bool)
    order = np.empty(n, dtype=np.int64)
    rev = np.zeros(n, dtype=bool)
    may_flip = np.ones(n, dtype=bool) if reversible is None else np.asarray(reversible, dtype=bool)
    here = np.asarray(from_xy, dtype=np.float64)
    for k in range(n):
        ds = np.where(left, np.hypot(s[:, 0] - here[0], s[:, 1] - here[1]), np.inf)
        de = np.where(left & may_flip, np.hypot(e[:, 0] - here[0], e[:, 1] - here[1]), np.inf)
        i, j = int(np.argmin(ds)), int(np.argmin(de))
        flip = de[j] < ds[i]
        pick = j if flip else i
        order[k], rev[k] = pick, flip
        left[pick] = False
        here = s[pick] if flip else e[pick]
    return order, rev


def low_travel(nls: NLSurface, a_mm, b_mm, clearance_mm: float, *, z_weight: float = 0.0,
               printed: NLSurface | None = None) -> np.ndarray:
    """(m, 3) polyline (mm) a -> b: the cheaper of :func:`~nozzlepath.paths.travel.route_between`'s travel and the
    sloped one (module docstring), by XY length plus ``z_weight`` times the Z travel, then by the Z travel.

    ``printed``: the NL-surface raised by the beads laid (:func:`nozzlepath.paths.printed.printed_surface`),
    cleared by both travels too.
    """
    route = route_between(nls, a_mm, b_mm, clearance_mm, z_weight=z_weight, printed=printed)
    (x0, y0, z0), (x1, y1, z1) = (tuple(float(c) for c in p) for p in (a_mm, b_mm))
    gouge = 0.0
    for surface in (nls, printed) if printed is not None else (nls,):
        gouge = max(gouge, nlfield.line_dev(nlfield.field(surface), x0, y0, z0, x1, y1, z1, 0.0)[0])
    lift = gouge + clearance_mm
    sloped = np.array([a_mm, (x0, y0, z0 + lift), (x1, y1, z1 + lift), b_mm], dtype=np.float64)

    def cost(path):
        d = np.diff(path, axis=0)
        z = float(np.abs(d[:, 2]).sum())
        return float(np.hypot(d[:, 0], d[:, 1]).sum()) + z_weight * z, z

    return sloped if cost(sloped) < cost(route) else route
