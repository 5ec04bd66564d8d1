"""Exact C-space search kernels (numba): max-pyramids of a Z-map and branch-and-bound over them.

z_NL(q) = max over samples p of S(p) - T(p - q). A block of samples is skipped when its maximum
minus the lowest envelope height over it cannot beat the best value found so far; the bound is
a true bound (T is monotone in distance; the block test uses the block's bounding rectangle),
so pruning never changes the result. Offsets are in grid cells, heights in mm.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from .._threading import serialized
from ..tolerances import FOOTPRINT_EPS
from .nozzle import Nozzle

# Depth-first, a search holds at most 3 entries per pyramid level plus its 4 seeds: 512 covers any map.
STACK_SIZE = 512


class KernelParams(NamedTuple):
    """The nozzle's lower envelope as the kernels read it: radii and footprints in cells, heights in mm.

    Every part above the round one (the heater block of the nozzle flags and each of ``Nozzle.parts``) is a row of
    ``boxes`` (rectangles: heater block, sock, duct, gantry) or ``discs`` (cylinders, hexes); a nozzle without any
    has (0, 5) and (0, 4) arrays.
    """

    r_tip: float        # tip face radius (cells)
    reach2: float       # squared radius of the round part's reach (cells^2)
    slope: float        # cone rise per cell (mm)
    cone_h: float       # height of the cone's top above the tip (mm)
    boxes: np.ndarray   # (n, 5): x0, x1, y0, y1 relative to the tip (cells), bottom height (mm)
    discs: np.ndarray   # (n, 4): centre x, y relative to the tip (cells), squared radius (cells^2), bottom height (mm)


def kernel_params(nozzle: Nozzle, h: float) -> KernelParams:
    """The envelope parameters of ``nozzle`` on a grid of spacing ``h`` (mm)."""
    rb = nozzle.reach_radius_mm / h
    rects = [(*nozzle.block_bounds_mm(), nozzle.block_height_mm)] if nozzle.has_block else []
    rects += [(*p.rect_mm(), p.height_mm) for p in nozzle.parts if not p.is_disc]
    boxes = np.array([(x0 / h, x1 / h, y0 / h, y1 / h, bh) for x0, x1, y0, y1, bh in rects], np.float64)
    discs = np.array([(p.offset_mm[0] / h, p.offset_mm[1] / h, (p.radius_mm / h) ** 2, p.height_mm)
                      for p in nozzle.parts if p.is_disc], np.float64)
    return KernelParams(float(nozzle.tip_radius_mm / h), float(rb * rb), float(nozzle.cone_slope * h),
                        float(nozzle.cone_height_mm), np.ascontiguousarray(boxes.reshape(-1, 5)),
                        np.ascontiguousarray(discs.reshape(-1, 4)))


@numba.njit(cache=True, inline="always")
def _interval_gap(lo, hi):
    """Distance from 0 to the interval [lo, hi]."""
    if lo > 0.0:
        return lo
    if hi < 0.0:
        return -hi
    return 0.0


@numba.njit(cache=True, inline="always")
def _t_radial(dx0, dx1, dy0, dy1, kp):
    """Lowest height (mm) of the round part (tip face, cone, shoulder) over offsets [dx0, dx1] x [dy0, dy1] (cells).

    Exact for a single offset; +inf beyond the reach radius.
    """
    gx = _interval_gap(dx0, dx1)
    gy = _interval_gap(dy0, dy1)
    d2 = gx * gx + gy * gy
    if d2 > kp.reach2 + FOOTPRINT_EPS:
        return np.inf
    r = math.sqrt(d2)
    if r <= kp.r_tip:
        return 0.0
    return min((r - kp.r_tip) * kp.slope, kp.cone_h)


@numba.njit(cache=True, inline="always")
def _t_parts(dx0, dx1, dy0, dy1, kp):
    """Lowest bottom (mm) of the parts above the round one (boxes, discs) whose footprint meets offsets
    [dx0, dx1] x [dy0, dy1] (cells); +inf where none does. Footprints are closed with ``FOOTPRINT_EPS``."""
    eps = FOOTPRINT_EPS
    t = np.inf
    b = kp.boxes
    for k in range(b.shape[0]):
        if dx1 >= b[k, 0] - eps and dx0 <= b[k, 1] + eps and dy1 >= b[k, 2] - eps and dy0 <= b[k, 3] + eps:
            t = min(t, b[k, 4])
    c = kp.discs
    for k in range(c.shape[0]):
        gx = _interval_gap(dx0 - c[k, 0], dx1 - c[k, 0])
        gy = _interval_gap(dy0 - c[k, 1], dy1 - c[k, 1])
        if gx * gx + gy * gy <= c[k, 2] + eps:
            t = min(t, c[k, 3])
    return t


@numba.njit(cache=True, inline="always")
def _t_upper(dx0, dx1, dy0, dy1, kp):
    """A height (mm) the envelope T stays at or under over every offset in [dx0, dx1] x [dy0, dy1] (cells): the
    round part's at the farthest corner where all of it lies in reach, or the bottom of a part whose footprint
    holds all of it; +inf where neither. Computed as the single-offset T is, so it bounds each offset's T as the
    kernels compute it (every step is monotone in the offset's distance)."""
    eps = FOOTPRINT_EPS
    gx = max(abs(dx0), abs(dx1))
    gy = max(abs(dy0), abs(dy1))
    d2 = gx * gx + gy * gy
    t = np.inf
    if d2 <= kp.reach2 + eps:
        r = math.sqrt(d2)
        t = 0.0 if r <= kp.r_tip else min((r - kp.r_tip) * kp.slope, kp.cone_h)
    b = kp.boxes
    for k in range(b.shape[0]):
        if dx0 >= b[k, 0] - eps and dx1 <= b[k, 1] + eps and dy0 >= b[k, 2] - eps and dy1 <= b[k, 3] + eps:
            t = min(t, b[k, 4])
    c = kp.discs
    for k in range(c.shape[0]):
        gx = max(abs(dx0 - c[k, 0]), abs(dx1 - c[k, 0]))
        gy = max(abs(dy0 - c[k, 1]), abs(dy1 - c[k, 1]))
        if gx * gx + gy * gy <= c[k, 2] + eps:
            t = min(t, c[k, 3])
    return t


@numba.njit(cache=True, inline="always")
def _t_lower(dx0, dx1, dy0, dy1, kp):
    """Lowest envelope height T (mm) over offsets [dx0, dx1] x [dy0, dy1] (cells); exact for a single offset."""
    return min(_t_radial(dx0, dx1, dy0, dy1, kp), _t_parts(dx0, dx1, dy0, dy1, kp))


@numba.njit(cache=True)
def search_point(pyr, offs, shapes, qi, qj, best, kp, stack, bounds):
    """max(best, max over samples p of S(p) - T(p - q)) for q = (qi, qj) in grid units.

    Depth-first over the pyramids; children are bounded before they are pushed, and a popped node
    is dropped if ``best`` has since risen above its bound. A block wholly to one side of q is
    also bounded through the tilted pyramids: T >= min(cot * (``|dx|`` - r_tip), cone_h), so
    S(p) - T <= max(max(S -/+ cot*x) +/- cot*(x_q +/- r_tip), max S - cone_h); this sees a
    surface's slope inside the block and prunes uphill neighbours early. ``stack`` (3, STACK_SIZE)
    int64 and ``bounds`` (STACK_SIZE,) float64 are scratch space, allocated once per thread of work.
    """
    ny = shapes[0, 0]
    nx = shapes[0, 1]
    rt, s, hc = kp.r_tip, kp.slope, kp.cone_h
    # Start below the root: at the level whose blocks are at least as wide as the footprint's
    # bounding box, seeded with the (at most 2 x 2) blocks of that level that the box overlaps.
    r = math.sqrt(kp.reach2)
    lo_j, hi_j, lo_i, hi_i = qj - r, qj + r, qi - r, qi + r
    for k in range(kp.boxes.shape[0]):
        lo_j, hi_j = min(lo_j, qj + kp.boxes[k, 0]), max(hi_j, qj + kp.boxes[k, 1])
        lo_i, hi_i = min(lo_i, qi + kp.boxes[k, 2]), max(hi_i, qi + kp.boxes[k, 3])
    for k in range(kp.discs.shape[0]):
        rd = math.sqrt(kp.discs[k, 2])
        lo_j, hi_j = min(lo_j, qj + kp.discs[k, 0] - rd), max(hi_j, qj + kp.discs[k, 0] + rd)
        lo_i, hi_i = min(lo_i, qi + kp.discs[k, 1] - rd), max(hi_i, qi + kp.discs[k, 1] + rd)
    lo_j, lo_i = max(lo_j - 1.0, 0.0), max(lo_i - 1.0, 0.0)
    hi_j, hi_i = min(hi_j + 1.0, nx - 1.0), min(hi_i + 1.0, ny - 1.0)
    sp = 0
    if lo_j > hi_j or lo_i > hi_i:
        return best
    top = shapes.shape[0] - 1
    lev = 1
    while lev < top and (1 << lev) < max(hi_j - lo_j, hi_i - lo_i) + 1.0:
        lev += 1
    size = 1 << lev
    for bi in range(int(lo_i) // size, int(hi_i) // size + 1):
        for bj in range(int(lo_j) // size, int(hi_j) // size + 1):
            # a stack entry (level, bi, bj) stands for the children of that block
            stack[0, sp] = lev
            stack[1, sp] = bi
            stack[2, sp] = bj
            bounds[sp] = np.inf
            sp += 1
    while sp > 0:
        sp -= 1
        if bounds[sp] <= best:
            continue
        cl = stack[0, sp] - 1
        bi = stack[1, sp]
        bj = stack[2, sp]
        size = 1 << cl
        nci = shapes[cl, 0]
        ncj = shapes[cl, 1]
        base = sp
        for ci in range(2 * bi, min(2 * bi + 2, nci)):
            i0 = ci * size
            i1 = min(i0 + size, ny) - 1
            for cj in range(2 * bj, min(2 * bj + 2, ncj)):
                k = offs[cl] + ci * ncj + cj
                v = pyr[0, k]
                if v <= best:
                    continue
                j0 = cj * size
                j1 = min(j0 + size, nx) - 1
                dx0, dx1, dy0, dy1 = j0 - qj, j1 - qj, i0 - qi, i1 - qi
                bound = v - _t_radial(dx0, dx1, dy0, dy1, kp)
                if cl > 0 and bound > best:
                    flat = v - hc
                    if dx0 > rt:
                        bound = min(bound, max(pyr[1, k] + s * (qj + rt), flat))
                    elif dx1 < -rt:
                        bound = min(bound, max(pyr[2, k] + s * (rt - qj), flat))
                    if dy0 > rt:
                        bound = min(bound, max(pyr[3, k] + s * (qi + rt), flat))
                    elif dy1 < -rt:
                        bound = min(bound, max(pyr[4, k] + s * (rt - qi), flat))
                bound = max(bound, v - _t_parts(dx0, dx1, dy0, dy1, kp))
                if bound <= best:
                    continue
                if cl == 0:
                    best = bound  # a single sample: the bound is its exact contribution
                    continue
                # The block's highest sample (S = v) contributes at least v - T_upper: a value the maximum reaches,
                # so it may raise best (pruning more, the result unchanged: the maximum of the same exact values).
                best = max(best, v - _t_upper(dx0, dx1, dy0, dy1, kp))
                if bound > best:
                    # pushed in ascending bound, so that the most promising child is searched first
                    e = sp
                    while e > base and bounds[e - 1] > bound:
                        stack[0, e] = stack[0, e - 1]
                        stack[1, e] = stack[1, e - 1]
                        stack[2, e] = stack[2, e - 1]
                        bounds[e] = bounds[e - 1]
                        e -= 1
                    stack[0, e] = cl
                    stack[1, e] = ci
                    stack[2, e] = cj
                    bounds[e] = bound
                    sp += 1
    return best


# Row combs of search_grid: 32 per thread on 2 cores, 4 on 16 (a fixed count: numba.get_num_threads() in a kernel
# stops numba caching it).
_COMBS = 64


@serialized
@numba.njit(cache=True, parallel=True)
def search_grid(pyr, offs, shapes, kp, certified):
    """The ITO on the grid: a node's own height where ``certified`` proves nothing beats it, else the search.

    The nodes left to search cluster (steep flanks, the block's side), and numba hands each thread one contiguous
    range of the loop, so the loop runs over _COMBS combs of rows (comb c: rows c, c + _COMBS, ...): every
    thread's share samples the whole map (peaks with a block: 26 % of the searched nodes in the upper half).
    """
    ny = shapes[0, 0]
    nx = shapes[0, 1]
    out = np.empty((ny, nx), np.float64)
    t0 = _t_lower(0.0, 0.0, 0.0, 0.0, kp)
    n_combs = min(ny, _COMBS)
    for c in numba.prange(n_combs):
        stack = np.empty((3, STACK_SIZE), np.int64)
        bounds = np.empty(STACK_SIZE, np.float64)
        for i in range(c, ny, n_combs):
            for j in range(nx):
                own = pyr[0, i * nx + j] - t0
                if certified[i, j]:
                    out[i, j] = own
                else:
                    out[i, j] = search_point(pyr, offs, shapes, float(i), float(j), own, kp, stack, bounds)
    return out


@serialized
@numba.njit(cache=True, parallel=True)
def search_points(pyr, offs, shapes, qi, qj, kp):
    ny = shapes[0, 0]
    nx = shapes[0, 1]
    n = qi.shape[0]
    out = np.empty(n, np.float64)
    chunk = 256
    for c in numba.prange((n + chunk - 1) // chunk):
        stack = np.empty((3, STACK_SIZE), np.int64)
        bounds = np.empty(STACK_SIZE, np.float64)
        for k in range(c * chunk, min(n, (c + 1) * chunk)):
            out[k] = _point(pyr, offs, shapes, qi[k], qj[k], kp, stack, bounds, ny, nx)
    return out


@numba.njit(cache=True, inline="always")
def _point(pyr, offs, shapes, qi, qj, kp, stack, bounds, ny, nx):
    """Exact C-space at one point, seeded with the nearest node's contribution (a good first bound)."""
    ni = min(max(int(round(qi)), 0), ny - 1)
    nj = min(max(int(round(qj)), 0), nx - 1)
    di = ni - qi
    dj = nj - qj
    seed = pyr[0, ni * nx + nj] - _t_lower(dj, dj, di, di, kp)
    if not seed == seed:  # -inf - inf
        seed = -np.inf
    return search_point(pyr, offs, shapes, qi, qj, seed, kp, stack, bounds)


@numba.njit(cache=True, inline="always")
def _point_seg_d2(px, py, ax, ay, dx, dy):
    """Squared distance from (px, py) to the segment a -> a + d."""
    ll = dx * dx + dy * dy
    t = 0.0 if ll == 0.0 else min(max(((px - ax) * dx + (py - ay) * dy) / ll, 0.0), 1.0)
    ex = px - (ax + t * dx)
    ey = py - (ay + t * dy)
    return ex * ex + ey * ey


@numba.njit(cache=True, inline="always")
def _t_window(a, d, lo, hi, t0, t1):
    """Narrow [t0, t1] to the t where a + t*d lies in [lo, hi]; returns (t0, t1), empty if t0 > t1."""
    if d == 0.0:
        if a < lo or a > hi:
            return 1.0, 0.0
        return t0, t1
    u = (lo - a) / d
    w = (hi - a) / d
    if u > w:
        u, w = w, u
    return max(t0, u), min(t1, w)


@numba.njit(cache=True)
def _seg_rect_d2(ax, ay, dx, dy, x0, x1, y0, y1):
    """Squared distance between the segment a -> a + d and the rectangle [x0, x1] x [y0, y1]."""
    t0, t1 = _t_window(ax, dx, x0, x1, 0.0, 1.0)
    t0, t1 = _t_window(ay, dy, y0, y1, t0, t1)
    if t0 <= t1:
        return 0.0
    gx = _interval_gap(x0 - ax, x1 - ax)
    gy = _interval_gap(y0 - ay, y1 - ay)
    best = gx * gx + gy * gy
    gx = _interval_gap(x0 - ax - dx, x1 - ax - dx)
    gy = _interval_gap(y0 - ay - dy, y1 - ay - dy)
    best = min(best, gx * gx + gy * gy)
    for cx in (x0, x1):
        for cy in (y0, y1):
            best = min(best, _point_seg_d2(cx, cy, ax, ay, dx, dy))
    return best


@numba.njit(cache=True, inline="always")
def _t_round(r, kp):
    """The round part's height (mm) at distance ``r`` (cells) with no reach cut-off: nondecreasing in r."""
    if r <= kp.r_tip:
        return 0.0
    return min((r - kp.r_tip) * kp.slope, kp.cone_h)


@numba.njit(cache=True)
def _side_low(g_lo, g_hi, seg_len, dseg, perp, zr, dzg, kp):
    """Lowest T_lb(g) + zr + g * dzg over g in [g_lo, g_hi] (parameter distance from a block's shadow); inf if
    none of it is in reach.

    T_lb(g) = T(max(dseg, sqrt(perp^2 + (g seg_len)^2))) bounds the round part's height below for every sample of the
    block (exact for one sample: its distance to the line point). The reach cut-off (T = +inf beyond it) ends the
    range. Between the places where T bends (the distance reaching dseg, r_tip, the cone's top) the sum is linear
    or convex, so its minimum lies at an end, a bend, or where the cone's rise meets the line's fall.
    """
    e = FOOTPRINT_EPS  # distances are taken this much short, so float rounding cannot lift T over a sample's own
    reach = math.sqrt(kp.reach2 + e) + e
    if reach * reach > perp * perp:
        g_hi = min(g_hi, math.sqrt(reach * reach - perp * perp) / seg_len)
    else:
        g_hi = -1.0
    if g_lo > g_hi:
        return np.inf
    low = np.inf
    rc = kp.r_tip + kp.cone_h / kp.slope
    c = -dzg / (kp.slope * seg_len)  # the line's fall over the cone's rise, per cell along the line
    g_star = c * perp / (seg_len * math.sqrt(1.0 - c * c)) if 0.0 < c < 1.0 else g_lo
    for k in range(6):
        if k == 0:
            g = g_lo
        elif k == 1:
            g = g_hi
        elif k == 2:
            g = g_star
        else:
            r = (dseg, kp.r_tip, rc)[k - 3]
            g = math.sqrt(max(r * r - perp * perp, 0.0)) / seg_len
        if g_lo <= g <= g_hi:
            r = math.sqrt(perp * perp + g * g * seg_len * seg_len) - e
            low = min(low, _t_round(max(dseg, r), kp) + zr + g * dzg)
    return low


@numba.njit(cache=True, inline="always")
def _disc_window(px, py, ax, ay, dx, dy, r2):
    """The t in [0, 1] where the point (px, py) lies within squared distance r2 of a + t d: (t0, t1), empty if
    t0 > t1."""
    wx = px - ax
    wy = py - ay
    dd = dx * dx + dy * dy
    if dd == 0.0:
        return (0.0, 1.0) if wx * wx + wy * wy <= r2 else (1.0, 0.0)
    tc = (wx * dx + wy * dy) / dd
    ex = wx - tc * dx
    ey = wy - tc * dy
    rest = r2 - (ex * ex + ey * ey)
    if rest < 0.0:
        return 1.0, 0.0
    half = math.sqrt(rest / dd)
    return max(tc - half, 0.0), min(tc + half, 1.0)


@numba.njit(cache=True)
def _parts_low(aj, ai, dj, di, j0, j1, i0, i1, za, dz, kp):
    """Lowest part bottom plus line height (mm) where a part (box, disc) swept along the line a + t d covers a
    sample of the block [j0, j1] x [i0, i1] (cells); +inf where none does.

    A box covers the block for the t where a + t d lies in the block less the box's bounds (exact); a disc where
    a + t d + its centre lies within its radius of the block, bounded by the block's box grown by the radius, and
    exact (the chord of the circle) on a single sample.
    """
    eps = FOOTPRINT_EPS
    low = np.inf
    b = kp.boxes
    for k in range(b.shape[0]):
        t0, t1 = _t_window(aj, dj, j0 - b[k, 1] - eps, j1 - b[k, 0] + eps, 0.0, 1.0)
        t0, t1 = _t_window(ai, di, i0 - b[k, 3] - eps, i1 - b[k, 2] + eps, t0, t1)
        if t0 <= t1:
            low = min(low, b[k, 4] + za + min(t0 * dz, t1 * dz))
    c = kp.discs
    for k in range(c.shape[0]):
        if j0 == j1 and i0 == i1:
            t0, t1 = _disc_window(j0 - c[k, 0], i0 - c[k, 1], aj, ai, dj, di, c[k, 2] + eps)
        else:
            r = math.sqrt(c[k, 2] + eps) + eps
            t0, t1 = _t_window(aj, dj, j0 - c[k, 0] - r, j1 - c[k, 0] + r, 0.0, 1.0)
            t0, t1 = _t_window(ai, di, i0 - c[k, 1] - r, i1 - c[k, 1] + r, t0, t1)
        if t0 <= t1:
            low = min(low, c[k, 3] + za + min(t0 * dz, t1 * dz))
    return low


@numba.njit(cache=True)
def search_line(pyr, offs, shapes, ai, aj, bi, bj, za, zb, best, kp):
    """max(best, sup over t in [0, 1] of C(q(t)) - z(t)): the exact C-space C along the line q(t) = a + t (b - a)
    (grid units) above z(t) = za + t (zb - za) (mm); never below the true supremum, and equal to it (up to
    ``FOOTPRINT_EPS``, which only raises it) wherever it beats ``best``.

    A depth-first search over the max-pyramids, bounding the C-space and the line together per block: a sample
    p with projection parameter t_p lies at least max(dist(block, segment), sqrt(perp^2 + ((t - t_p) ``|b - a|``)^2))
    from q(t) (perp: the block's distance from the line through a and b), so over the block's shadow [t_lo, t_hi]
    (its corners' projections) the line enters at its lowest there, and off it T rises with that distance while
    the line's height changes linearly (:func:`_side_low`). On one sample the bound is that sample's own
    supremum, so the search's maximum is exact; on a steep slope it no longer needs the piece shorter than tol
    over the slope (max C minus the line's lowest point did). A box part (heater block): T = its height wherever
    the swept box covers the sample, so the line's lowest point over that window; every other part
    (:func:`_parts_low`) the same way.
    """
    ny = shapes[0, 0]
    nx = shapes[0, 1]
    di = bi - ai
    dj = bj - aj
    dz = zb - za
    ll = di * di + dj * dj
    seg_len = math.sqrt(ll)
    zmin = min(za, zb)
    stack = np.empty((3, STACK_SIZE), np.int64)
    sp = 1
    stack[0, 0] = shapes.shape[0] - 1
    stack[1, 0] = 0
    stack[2, 0] = 0
    while sp > 0:
        sp -= 1
        lev = stack[0, sp]
        bbi = stack[1, sp]
        bbj = stack[2, sp]
        v = pyr[0, offs[lev] + bbi * shapes[lev, 1] + bbj]
        if v - zmin <= best:
            continue
        size = 1 << lev
        i0 = bbi * size
        j0 = bbj * size
        i1 = min(i0 + size, ny) - 1
        j1 = min(j0 + size, nx) - 1
        low = np.inf  # lowest T + z the block's samples can meet along the line
        d2 = _seg_rect_d2(aj, ai, dj, di, float(j0), float(j1), float(i0), float(i1))
        if d2 <= kp.reach2 + FOOTPRINT_EPS:
            dseg = math.sqrt(d2)
            low = _t_round(dseg, kp) + zmin
            if v - low > best and dz != 0.0 and seg_len > 0.0:  # else T(dseg) is each sample's own
                t_lo = np.inf
                t_hi = -np.inf
                c_lo = np.inf
                c_hi = -np.inf
                for cx in (float(j0), float(j1)):
                    for cy in (float(i0), float(i1)):
                        tp = ((cx - aj) * dj + (cy - ai) * di) / ll
                        t_lo = min(t_lo, tp)
                        t_hi = max(t_hi, tp)
                        cr = ((cx - aj) * di - (cy - ai) * dj) / seg_len  # signed distance to the line
                        c_lo = min(c_lo, cr)
                        c_hi = max(c_hi, cr)
                perp = 0.0 if c_lo <= 0.0 <= c_hi else min(abs(c_lo), abs(c_hi))
                s0 = max(t_lo, 0.0)
                s1 = min(t_hi, 1.0)
                low = np.inf
                if s0 <= s1:  # in the shadow T_lb = T(dseg)
                    low = _t_round(dseg, kp) + za + min(s0 * dz, s1 * dz)
                if t_hi < 1.0:  # beyond the shadow's far end, g = t - t_hi
                    low = min(low, _side_low(max(0.0, -t_hi), 1.0 - t_hi, seg_len, dseg, perp, za + t_hi * dz, dz, kp))
                if t_lo > 0.0:  # before its near end, g = t_lo - t
                    low = min(low, _side_low(max(0.0, t_lo - 1.0), t_lo, seg_len, dseg, perp, za + t_lo * dz, -dz, kp))
        low = min(low, _parts_low(aj, ai, dj, di, j0, j1, i0, i1, za, dz, kp))
        bound = v - low
        if bound <= best:
            continue
        if lev == 0:
            best = bound
            continue
        cl = lev - 1
        for ci in range(2 * bbi, min(2 * bbi + 2, shapes[cl, 0])):
            for cj in range(2 * bbj, min(2 * bbj + 2, shapes[cl, 1])):
                stack[0, sp] = cl
                stack[1, sp] = ci
                stack[2, sp] = cj
                sp += 1
    return best


@numba.njit(cache=True)
def search_segment(pyr, offs, shapes, ai, aj, bi, bj, best, kp):
    """max(best, sup over tips q on the segment a -> b of the exact C-space), grid units.

    For each sample the tip comes nearest at the segment's closest point (T grows with distance),
    and the block covers it for some q exactly when the swept block does, so the bound used on a
    pyramid block, exact on a single sample, is S_max - T(distance(block, segment)): :func:`search_line` on a
    level line at height 0.
    """
    return search_line(pyr, offs, shapes, ai, aj, bi, bj, 0.0, 0.0, best, kp)


# Levels 1.._BAND_LEVELS are filled band by band (2^_BAND_LEVELS rows of samples each) in one parallel launch; the
# levels above hold 1/4^_BAND_LEVELS of the cells and are filled after it on one thread. One launch instead of one
# per level: a launch costs a thread wake-up, milliseconds on a busy machine, and the top levels have too few
# rows to split.
_BAND_LEVELS = 4


@numba.njit(cache=True, inline="always")
def _fill_cell(s, pyr, offs, shapes, lev, ci, cj):
    """Cell (ci, cj) of pyramid level ``lev`` >= 1 from its children on level ``lev - 1``."""
    pny, pnx = shapes[lev - 1, 0], shapes[lev - 1, 1]
    k = offs[lev] + ci * shapes[lev, 1] + cj
    for m in range(5):
        best = -np.inf
        for pi in range(2 * ci, min(2 * ci + 2, pny)):
            for pj in range(2 * cj, min(2 * cj + 2, pnx)):
                v = pyr[0, pi * pnx + pj]
                if lev > 1 or m == 0:
                    v = pyr[m, offs[lev - 1] + pi * pnx + pj]
                elif m == 1:
                    v -= s * pj
                elif m == 2:
                    v += s * pj
                elif m == 3:
                    v -= s * pi
                else:
                    v += s * pi
                best = max(best, v)
        pyr[m, k] = best


@numba.njit(cache=True)
def _fill_level_rows(s, pyr, offs, shapes, lev, r0, r1):
    """Rows [r0, r1) of pyramid level ``lev`` >= 1 from level ``lev - 1``."""
    for ci in range(r0, r1):
        for cj in range(shapes[lev, 1]):
            _fill_cell(s, pyr, offs, shapes, lev, ci, cj)


@numba.njit(cache=True)
def _set_nodes(s, pyr, offs, shapes, ii, jj, values):
    """Set level-0 nodes (ii[k], jj[k]) to ``values[k]`` (NaN -> -inf) and refill the cells above each, level by
    level."""
    nx = shapes[0, 1]
    for k in range(ii.shape[0]):
        v = values[k]
        pyr[0, ii[k] * nx + jj[k]] = v if v == v else -np.inf
    for lev in range(1, shapes.shape[0]):
        for k in range(ii.shape[0]):
            ci, cj = ii[k] >> lev, jj[k] >> lev
            _fill_cell(s, pyr, offs, shapes, lev, ci, cj)


@serialized
@numba.njit(cache=True, parallel=True)
def _fill_pyramids(z, s, pyr, offs, shapes):
    """Fill the pyramids. The tilted ones (rows 1-4) bound blocks only, so their level 0 is left unset."""
    ny, nx = z.shape
    top = shapes.shape[0] - 1
    band = min(_BAND_LEVELS, top)
    rows = 1 << band
    for b in numba.prange((ny + rows - 1) // rows):  # a level-l row needs only its band's 2^l sample rows
        for i in range(b * rows, min((b + 1) * rows, ny)):
            for j in range(nx):
                v = z[i, j]
                pyr[0, i * nx + j] = v if v == v else -np.inf
        for lev in range(1, band + 1):
            size = rows >> lev
            _fill_level_rows(s, pyr, offs, shapes, lev, b * size, min((b + 1) * size, shapes[lev, 0]))
    for lev in range(band + 1, top + 1):
        _fill_level_rows(s, pyr, offs, shapes, lev, 0, shapes[lev, 0])


@serialized
@numba.njit(cache=True, parallel=True)
def _envelope_cells(dx, dy, kp, out):
    for k in numba.prange(dx.shape[0]):
        out[k] = _t_lower(dx[k], dx[k], dy[k], dy[k], kp)


def envelope_height(nozzle: Nozzle, dx_mm, dy_mm, spacing_mm: float = 1.0) -> np.ndarray:
    """Height T (mm) of the nozzle's lower envelope above its tip at offsets (dx, dy) mm; +inf outside.

    The kernels' own definition (footprints closed with ``FOOTPRINT_EPS`` in squared units of
    ``spacing_mm``), so it agrees with the ITO sample for sample.
    """
    dx, dy = np.broadcast_arrays(np.asarray(dx_mm, float), np.asarray(dy_mm, float))
    out = np.empty(dx.size)
    h = float(spacing_mm)
    _envelope_cells(np.ascontiguousarray(dx.ravel()) / h, np.ascontiguousarray(dy.ravel()) / h,
                    kernel_params(nozzle, h), out)
    return out.reshape(dx.shape)


def pyramid_layout(ny: int, nx: int):
    """Layout of a flat max-pyramid over a (ny, nx) grid: level k (2^k x 2^k blocks) at ``offs[k]``.

    Returns
    -------
    offs : (levels,) int64
        Start of each level in the flat array.
    shapes : (levels, 2) int64
        Rows and columns of each level, down to (1, 1).
    size : int
        Length of the flat array.

    >>> offs, shapes, size = pyramid_layout(3, 4)
    >>> offs.tolist(), shapes.tolist(), size
    ([0, 12, 16], [[3, 4], [2, 2], [1, 1]], 17)
    """
    shapes = [(ny, nx)]
    while shapes[-1] != (1, 1):
        a, b = shapes[-1]
        shapes.append(((a + 1) // 2, (b + 1) // 2))
    sizes = [a * b for a, b in shapes]
    offs = np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64)
    return offs, np.array(shapes, dtype=np.int64), int(sum(sizes))


def update_pyramids(pyramids, nozzle: Nozzle, h: float, ii, jj, values) -> None:
    """Change nodes of :func:`build_pyramids`' ``(pyr, offs, shapes)`` in place: node (ii[k], jj[k]) of the Z-map to
    ``values[k]``, and every block above it; the same arrays as a build from the changed Z-map, bit for bit (each
    cell above a changed node is refilled from its children by the build's own code), in time proportional to the
    nodes changed times the levels.

    ``ii``, ``jj`` : (k,) int, the nodes' rows and columns; ``values`` : (k,) float, mm (NaN: no sample).
    """
    pyr, offs, shapes = pyramids
    _set_nodes(nozzle.cone_slope * h, pyr, offs, shapes, np.ascontiguousarray(ii, np.int64),
                 np.ascontiguousarray(jj, np.int64), np.ascontiguousarray(values, np.float64))


def build_pyramids(z: np.ndarray, nozzle: Nozzle, h: float):
    """Flat max-pyramids (NaN -> -inf): level k holds maxima over 2^k x 2^k blocks of
    S, S - cot*x, S + cot*x, S - cot*y, S + cot*y (x, y in cells times h), stacked as rows."""
    offs, shapes, size = pyramid_layout(*z.shape)
    pyr = np.empty((5, size), np.float64)
    # read-only, as a ZMap's heights are: one compiled specialisation for every caller (2.5 s of a first run's compile)
    z = np.ascontiguousarray(z, np.float64).view()
    z.flags.writeable = False
    _fill_pyramids(z, nozzle.cone_slope * h, pyr, offs, shapes)
    return pyr, offs, shapes


