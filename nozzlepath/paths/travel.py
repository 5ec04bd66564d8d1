"""Collision-free travel between extruding runs: lift, move straight at a safe height, descend.

The NL-surface is the C-space of the whole nozzle (cone, shoulder, block): above it the nozzle
touches nothing. A vertical move up from an NL-point stays above it; the straight XY move is
made at the exact supremum of the C-space along it (``NLSurface.max_along``, true across posts
and the block's footprint) plus the clearance; then it descends vertically.
"""

from __future__ import annotations

import numpy as np

from ..cspace.nlsurface import NLSurface
from .rounding import on_lattice


def safe_height_mm(nls: NLSurface, a_mm, b_mm, clearance_mm: float, *, printed: NLSurface | None = None) -> float:
    """Height (mm) at which the straight XY move a -> b clears the C-space (and both ends) by ``clearance_mm``.

    ``printed``: the NL-surface of the design raised by the beads laid above it
    (:func:`nozzlepath.paths.printed.printed_surface`), cleared too.
    """
    xy = (float(a_mm[0]), float(a_mm[1]), float(b_mm[0]), float(b_mm[1]))
    tops = [nls.max_along(*xy)] + ([printed.max_along(*xy)] if printed is not None else [])
    return float(np.nanmax([*tops, a_mm[2], b_mm[2]])) + clearance_mm


def travel_between(nls: NLSurface, a_mm, b_mm, clearance_mm: float, *, printed: NLSurface | None = None) -> np.ndarray:
    """(4, 3) polyline (mm): a, above a, above b, b at the safe height of :func:`safe_height_mm`."""
    z = safe_height_mm(nls, a_mm, b_mm, clearance_mm, printed=printed)
    return np.array([a_mm, (a_mm[0], a_mm[1], z), (b_mm[0], b_mm[1], z), b_mm], dtype=np.float64)


def approach(first_mm, safe_z_mm: float) -> np.ndarray:
    """(2, 3): from the safe height above the first NL-point down to it."""
    return np.array([(first_mm[0], first_mm[1], safe_z_mm), first_mm], dtype=np.float64)


def lift_off(last_mm, safe_z_mm: float) -> np.ndarray:
    """(2, 3): from the last NL-point up to the safe height."""
    return np.array([last_mm, (last_mm[0], last_mm[1], safe_z_mm)], dtype=np.float64)


#: How far (mm) outside the Z-map's extent the travels around the part go.
AROUND_MARGIN_MM = 2.0


def route_between(nls: NLSurface, a_mm, b_mm, clearance_mm: float, *, z_weight: float = 0.0, leg_mm: float = 0.0,
                  printed: NLSurface | None = None) -> np.ndarray:
    """The cheaper collision-free travel a -> b: straight over the part, or around it (either way).

    Around: from a to the nearest point of the Z-map's extent grown by :data:`AROUND_MARGIN_MM`,
    along that rectangle, in to b. Each straight leg runs at its own safe height
    (:func:`safe_height_mm`: the exact supremum along the leg plus ``clearance_mm``), with vertical
    moves at the corners, so a travel lifts only as high as the C-space along its own legs needs.
    The cost is the XY length plus ``z_weight`` times the Z travel (``z_weight`` = XY speed over Z
    speed: the time in units of XY travel) plus ``leg_mm`` for every straight piece (what starting
    and stopping it costs, in mm of XY travel); ``z_weight`` 0 keeps the straight travel of
    :func:`travel_between`.
    Returns an (m, 3) polyline (mm) from a to b.
    """
    also = {} if printed is None else {"printed": printed}
    straight = travel_between(nls, a_mm, b_mm, clearance_mm, **also)
    if z_weight <= 0:
        return straight
    x0, x1, y0, y1 = nls.zmap.extent_mm
    m = AROUND_MARGIN_MM
    box = (x0 - m, y0 - m, x1 + m, y1 + m)
    best, best_cost = straight, _route_cost(straight, z_weight, leg_mm)
    for waypoints in _around(box, a_mm, b_mm):
        route = _legs(nls, a_mm, b_mm, waypoints, clearance_mm, also)
        cost = _route_cost(route, z_weight, leg_mm)
        if cost < best_cost - 1e-9:
            best, best_cost = route, cost
    return best


def _route_cost(route: np.ndarray, z_weight: float, leg_mm: float = 0.0) -> float:
    with np.errstate(over="ignore", invalid="ignore"):  # heights out of float range: inf, refused when written
        d = np.diff(route, axis=0)
        return float(np.hypot(d[:, 0], d[:, 1]).sum() + z_weight * np.abs(d[:, 2]).sum() + leg_mm * len(d))


def _perimeter_t(box, p) -> float:
    """Arc-length position (mm, counter-clockwise from the box's lower-left corner) of the boundary point p."""
    bx0, by0, bx1, by1 = box
    w, h = bx1 - bx0, by1 - by0
    x, y = p
    if y <= by0:
        return x - bx0
    if x >= bx1:
        return w + (y - by0)
    if y >= by1:
        return w + h + (bx1 - x)
    return 2 * w + h + (by1 - y)


def _exit_point(box, p):
    """The point of the box's boundary nearest to p (inside the box)."""
    bx0, by0, bx1, by1 = box
    x, y = float(p[0]), float(p[1])
    sides = [(y - by0, (x, by0)), (bx1 - x, (bx1, y)), (by1 - y, (x, by1)), (x - bx0, (bx0, y))]
    return min(sides, key=lambda s: s[0])[1]


def _around(box, a_mm, b_mm):
    """The two XY waypoint lists (counter-clockwise and clockwise) from a's exit point to b's along the box."""
    bx0, by0, bx1, by1 = box
    if not all(bx0 < p[0] < bx1 and by0 < p[1] < by1 for p in (a_mm, b_mm)):
        return []
    ea, eb = _exit_point(box, a_mm), _exit_point(box, b_mm)
    ta, tb = _perimeter_t(box, ea), _perimeter_t(box, eb)
    w, h = bx1 - bx0, by1 - by0
    corners = [(w, (bx1, by0)), (w + h, (bx1, by1)), (2 * w + h, (bx0, by1)), (2 * (w + h), (bx0, by0))]
    total = 2 * (w + h)
    fwd = lambda t: (t - ta) % total  # noqa: E731
    back = lambda t: (ta - t) % total  # noqa: E731
    ccw = [c for t, c in sorted(corners, key=lambda tc: fwd(tc[0])) if 0 < fwd(t) < fwd(tb)]
    cw = [c for t, c in sorted(corners, key=lambda tc: back(tc[0])) if 0 < back(t) < back(tb)]
    return [[ea, *ccw, eb], [ea, *cw, eb]]


def _legs(nls, a_mm, b_mm, waypoints, clearance_mm, also: dict) -> np.ndarray:
    """Polyline a -> waypoints -> b, each leg at its own safe height, vertical moves between legs."""
    # waypoints on the G-code's lattice, so each leg is checked where it will be written (paths.rounding)
    xy = [(float(a_mm[0]), float(a_mm[1]))] + [tuple(map(float, on_lattice(w))) for w in waypoints] + [
        (float(b_mm[0]), float(b_mm[1]))]
    ends = [float(a_mm[2])] + [-np.inf] * len(waypoints) + [float(b_mm[2])]
    heights = [safe_height_mm(nls, (*xy[k], ends[k]), (*xy[k + 1], ends[k + 1]), clearance_mm, **also)
               for k in range(len(xy) - 1)]
    floor = min(float(a_mm[2]), float(b_mm[2])) + clearance_mm  # a leg nothing reaches: no lower than the ends
    heights = [h if np.isfinite(h) else floor for h in heights]
    pts = [tuple(map(float, a_mm))]
    for k, z in enumerate(heights):
        pts += [(*xy[k], z), (*xy[k + 1], z)]
    pts.append(tuple(map(float, b_mm)))
    out = [pts[0]]
    for p in pts[1:]:
        if p != out[-1]:
            out.append(p)
    return np.array(out, dtype=np.float64)
