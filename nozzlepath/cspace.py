"""The nozzle's configuration space: the inverse tool offset (ITO, the NL-surface) of a Z-map.

z_NL(q) = max over surface samples p of [S(p) - T(p - q)], T the nozzle's lower envelope
(``nozzlepath.nozzle``); NaN samples and samples outside the map are no obstacle.

Exact and fast: a max-pyramid of the samples (block maxima of 2^k x 2^k cells) is searched
depth-first per query point; a block is skipped when its maximum minus the lowest envelope
height over it cannot beat the best value found so far. The lower bound is a true bound
(T is monotone in distance; the block test uses the block's bounding rectangle), so pruning
never changes the result: every query returns the same maximum as the brute force over all
samples, to rounding. Cost adapts to the surface: on printable, smooth regions the search
ends a few levels down; near steep flanks, posts and rims it descends further.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from .nozzle import FOOTPRINT_EPS, Nozzle
from .zmap import ZMap

_STACK = 512


def _kernel_params(nozzle: Nozzle, h: float) -> np.ndarray:
    """Envelope parameters in grid units.

    (r_tip, r_reach^2, slope per cell, cone_h, has_block, bx0, bx1, by0, by1, block_h): radii and block
    bounds in cells, heights in mm.
    """
    rb = nozzle.reach_radius_mm / h
    if nozzle.has_block:
        x0, x1, y0, y1 = (v / h for v in nozzle.block_bounds_mm())
        block = (1.0, x0, x1, y0, y1, nozzle.block_height_mm)
    else:
        block = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return np.array(
        (nozzle.tip_radius_mm / h, rb * rb, nozzle.cone_slope * h, nozzle.cone_height_mm) + block, dtype=np.float64
    )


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
    if d2 > kp[1] + FOOTPRINT_EPS:
        return np.inf
    r = math.sqrt(d2)
    if r <= kp[0]:
        return 0.0
    return min((r - kp[0]) * kp[2], kp[3])


@numba.njit(cache=True, inline="always")
def _in_block(dx0, dx1, dy0, dy1, kp):
    """Whether the heater block's footprint meets offsets [dx0, dx1] x [dy0, dy1] (cells)."""
    eps = FOOTPRINT_EPS
    return kp[4] != 0.0 and dx1 >= kp[5] - eps and dx0 <= kp[6] + eps and dy1 >= kp[7] - eps and dy0 <= kp[8] + eps


@numba.njit(cache=True, inline="always")
def _t_lower(dx0, dx1, dy0, dy1, kp):
    """Lowest envelope height T (mm) over offsets [dx0, dx1] x [dy0, dy1] (cells); exact for a single offset."""
    t = _t_radial(dx0, dx1, dy0, dy1, kp)
    if _in_block(dx0, dx1, dy0, dy1, kp):
        t = min(t, kp[9])
    return t


@numba.njit(cache=True)
def _search(pyr, offs, shapes, qi, qj, best, kp, stack, bounds):
    """max(best, max over samples p of S(p) - T(p - q)) for q = (qi, qj) in grid units.

    Depth-first over the pyramids; children are bounded before they are pushed, and a popped node
    is dropped if ``best`` has since risen above its bound. A block wholly to one side of q is
    also bounded through the tilted pyramids: T >= min(cot * (|dx| - r_tip), cone_h), so
    S(p) - T <= max(max(S -/+ cot*x) +/- cot*(x_q +/- r_tip), max S - cone_h); this sees a
    surface's slope inside the block and prunes uphill neighbours early. ``stack`` (3, _STACK)
    int64 and ``bounds`` (_STACK,) float64 are scratch space, allocated once per thread of work.
    """
    ny = shapes[0, 0]
    nx = shapes[0, 1]
    rt, s, hc = kp[0], kp[2], kp[3]
    # Start below the root: at the level whose blocks are at least as wide as the footprint's
    # bounding box, seeded with the (at most 2 x 2) blocks of that level that the box overlaps.
    r = math.sqrt(kp[1])
    lo_j, hi_j, lo_i, hi_i = qj - r, qj + r, qi - r, qi + r
    if kp[4] != 0.0:
        lo_j, hi_j = min(lo_j, qj + kp[5]), max(hi_j, qj + kp[6])
        lo_i, hi_i = min(lo_i, qi + kp[7]), max(hi_i, qi + kp[8])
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
                if _in_block(dx0, dx1, dy0, dy1, kp):
                    bound = max(bound, v - kp[9])
                if bound <= best:
                    continue
                if cl == 0:
                    best = bound  # a single sample: the bound is its exact contribution
                else:
                    stack[0, sp] = cl
                    stack[1, sp] = ci
                    stack[2, sp] = cj
                    bounds[sp] = bound
                    sp += 1
    return best


@numba.njit(cache=True, parallel=True)
def _search_grid(pyr, offs, shapes, kp, certified):
    """The ITO on the grid: a node's own height where ``certified`` proves nothing beats it, else the search."""
    ny = shapes[0, 0]
    nx = shapes[0, 1]
    out = np.empty((ny, nx), np.float64)
    t0 = _t_lower(0.0, 0.0, 0.0, 0.0, kp)
    for i in numba.prange(ny):
        stack = np.empty((3, _STACK), np.int64)
        bounds = np.empty(_STACK, np.float64)
        for j in range(nx):
            own = pyr[0, i * nx + j] - t0
            if certified[i, j]:
                out[i, j] = own
            else:
                out[i, j] = _search(pyr, offs, shapes, float(i), float(j), own, kp, stack, bounds)
    return out


@numba.njit(cache=True, inline="always")
def _slide_line(g, n, lo, hi, pre, suf, res):
    """res[k] = max(g(k + lo), ..., g(k + hi)) for k < n, g = -inf outside [0, n) (van Herk / Gil-Werman)."""
    width = hi - lo + 1
    m = n + width - 1
    for k0 in range(0, m, width):
        k1 = min(k0 + width, m)
        run = -np.inf
        for k in range(k0, k1):
            t = k + lo
            if 0 <= t < n:
                run = max(run, g[t])
            pre[k] = run
        run = -np.inf
        for k in range(k1 - 1, k0 - 1, -1):
            t = k + lo
            if 0 <= t < n:
                run = max(run, g[t])
            suf[k] = run
    for k in range(n):
        res[k] = max(suf[k], pre[k + width - 1])


@numba.njit(cache=True, parallel=True)
def _tilted_rows(base, ci, cj, c0, c1, out):
    """out[i, j] = max over column offsets [c0, c1] of base - ci*i - cj*j (the row pass)."""
    ny, nx = base.shape
    m = nx + c1 - c0
    for i in numba.prange(ny):
        line = np.empty(nx)
        for j in range(nx):
            line[j] = base[i, j] - ci * i - cj * j
        _slide_line(line, nx, c0, c1, np.empty(m), np.empty(m), out[i])


@numba.njit(cache=True, parallel=True)
def _untilted_cols_min(rows_t, ci, cj, r0, r1, extra, acc_t):
    """acc_t[j, i] = min(acc_t[j, i], max over row offsets [r0, r1] of rows_t[j] + ci*i + cj*j + extra)."""
    nx, ny = rows_t.shape
    m = ny + r1 - r0
    for j in numba.prange(nx):
        res = np.empty(ny)
        _slide_line(rows_t[j], ny, r0, r1, np.empty(m), np.empty(m), res)
        for i in range(ny):
            acc_t[j, i] = min(acc_t[j, i], res[i] + ci * i + cj * j + extra)


def _tilted_window_min(base, ci, cj, r0, r1, c0, c1, extra, acc_t, rows):
    """acc_t (transposed) = min(acc_t, W + ci*i + cj*j + extra).

    W is the max of base - ci*i - cj*j over offsets [r0, r1] x [c0, c1]; ``rows`` is (ny, nx) scratch.
    """
    _tilted_rows(base, ci, cj, c0, c1, rows)
    _untilted_cols_min(np.ascontiguousarray(rows.T), ci, cj, r0, r1, extra, acc_t)


def _certify(z: np.ndarray, nozzle: Nozzle, h: float) -> np.ndarray:
    """(ny, nx) bool: nodes where no other sample can lift the nozzle above the node's own height.

    A cheap exact-safe filter before the search. The footprint's bounding square is split into
    four quadrant rectangles around the node; in each, r >= a*|dx| + b*|dy| for (a, b) in
    {(1, 0), (0, 1), (1/sqrt2, 1/sqrt2)}, so T >= min(cot * (a|dx| + b|dy| - r_tip), cone_h) and a
    sliding-window maximum of the correspondingly tilted surface bounds every sample's
    S(p) - T(p - q) there (inside the cone the cap is never reached, as a|dx| + b|dy| <= r). The
    shoulder's and block's flat heights are bounded by window maxima of S itself. Where all bounds
    stay at or below S(q), z_NL(q) = S(q) exactly.
    """
    base = np.where(np.isfinite(z), z, -np.inf)
    c = nozzle.cone_slope * h
    rt = nozzle.tip_radius_mm / h
    r = int(math.floor(math.sqrt((nozzle.reach_radius_mm / h) ** 2 + FOOTPRINT_EPS)))
    ok = np.isfinite(z)
    if r == 0 and not nozzle.has_block:
        return ok
    rows = np.empty(z.shape)
    shape_t = z.shape[::-1]
    if nozzle.reach_radius_mm > nozzle.cone_radius_mm:
        # Within the cone, T >= cot * (a|dx| + b|dy| - r_tip) holds without the cap at cone_h; the
        # shoulder beyond it needs its own bound.
        flat = np.full(shape_t, np.inf)
        _tilted_window_min(base, 0.0, 0.0, -r, r, -r, r, -nozzle.cone_height_mm, flat, rows)
        ok &= flat.T <= base
    if nozzle.has_block:
        x0, x1, y0, y1 = (v / h for v in nozzle.block_bounds_mm())
        lo_j, hi_j = math.ceil(x0 - FOOTPRINT_EPS), math.floor(x1 + FOOTPRINT_EPS)
        lo_i, hi_i = math.ceil(y0 - FOOTPRINT_EPS), math.floor(y1 + FOOTPRINT_EPS)
        if lo_j <= hi_j and lo_i <= hi_i:
            box = np.full(shape_t, np.inf)
            _tilted_window_min(base, 0.0, 0.0, lo_i, hi_i, lo_j, hi_j, -nozzle.block_height_mm, box, rows)
            ok &= box.T <= base
    if r == 0:
        return ok
    d = 1 / math.sqrt(2)
    # (row offsets, column offsets, sign of dy, sign of dx) of the four quadrants around the node
    quadrants = (
        ((0, r), (1, r), 1, 1),
        ((1, r), (-r, 0), 1, -1),
        ((-r, 0), (-r, -1), -1, -1),
        ((-r, -1), (0, r), -1, 1),
    )
    for (r0, r1), (c0, c1), sy, sx in quadrants:
        acc = np.full(shape_t, np.inf)
        for a, b in ((1.0, 0.0), (0.0, 1.0), (d, d)):
            _tilted_window_min(base, c * b * sy, c * a * sx, r0, r1, c0, c1, c * rt, acc, rows)
        ok &= acc.T <= base
    return ok


@numba.njit(cache=True, parallel=True)
def _search_points(pyr, offs, shapes, qi, qj, kp):
    ny = shapes[0, 0]
    nx = shapes[0, 1]
    n = qi.shape[0]
    out = np.empty(n, np.float64)
    chunk = 256
    for c in numba.prange((n + chunk - 1) // chunk):
        stack = np.empty((3, _STACK), np.int64)
        bounds = np.empty(_STACK, np.float64)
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
    return _search(pyr, offs, shapes, qi, qj, seed, kp, stack, bounds)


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


@numba.njit(cache=True)
def _search_segment(pyr, offs, shapes, ai, aj, bi, bj, best, kp):
    """max(best, sup over tips q on the segment a -> b of the exact C-space), grid units.

    For each sample the tip comes nearest at the segment's closest point (T grows with distance),
    and the block covers it for some q exactly when the swept block does, so the bound used on a
    pyramid block, exact on a single sample, is S_max - T(distance(block, segment)).
    """
    ny = shapes[0, 0]
    nx = shapes[0, 1]
    di = bi - ai
    dj = bj - aj
    stack = np.empty((3, _STACK), np.int64)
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
        if v <= best:
            continue
        size = 1 << lev
        i0 = bbi * size
        j0 = bbj * size
        i1 = min(i0 + size, ny) - 1
        j1 = min(j0 + size, nx) - 1
        d2 = _seg_rect_d2(aj, ai, dj, di, float(j0), float(j1), float(i0), float(i1))
        t = np.inf
        if d2 <= kp[1] + FOOTPRINT_EPS:
            r = math.sqrt(d2)
            t = 0.0 if r <= kp[0] else min((r - kp[0]) * kp[2], kp[3])
        if kp[4] != 0.0:
            eps = FOOTPRINT_EPS
            t0, t1 = _t_window(aj, dj, j0 - kp[6] - eps, j1 - kp[5] + eps, 0.0, 1.0)
            t0, t1 = _t_window(ai, di, i0 - kp[8] - eps, i1 - kp[7] + eps, t0, t1)
            if t0 <= t1:
                t = min(t, kp[9])
        if v - t <= best:
            continue
        if lev == 0:
            best = v - t
            continue
        cl = lev - 1
        for ci in range(2 * bbi, min(2 * bbi + 2, shapes[cl, 0])):
            for cj in range(2 * bbj, min(2 * bbj + 2, shapes[cl, 1])):
                stack[0, sp] = cl
                stack[1, sp] = ci
                stack[2, sp] = cj
                sp += 1
    return best


@numba.njit(cache=True, parallel=True)
def _fill_pyramids(z, s, pyr, offs, shapes):
    """Fill the pyramids. The tilted ones (rows 1-4) bound blocks only, so their level 0 is left unset."""
    ny, nx = z.shape
    for i in numba.prange(ny):
        for j in range(nx):
            v = z[i, j]
            pyr[0, i * nx + j] = v if v == v else -np.inf
    for lev in range(1, shapes.shape[0]):
        pny, pnx = shapes[lev - 1, 0], shapes[lev - 1, 1]
        cny, cnx = shapes[lev, 0], shapes[lev, 1]
        for ci in numba.prange(cny):
            for cj in range(cnx):
                k = offs[lev] + ci * cnx + cj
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
                    _kernel_params(nozzle, h), out)
    return out.reshape(dx.shape)


def _pyramid(z: np.ndarray, nozzle: Nozzle, h: float):
    """Flat max-pyramids (NaN -> -inf): level k holds maxima over 2^k x 2^k blocks of
    S, S - cot*x, S + cot*x, S - cot*y, S + cot*y (x, y in cells times h), stacked as rows."""
    shapes = [z.shape]
    while shapes[-1] != (1, 1):
        ny, nx = shapes[-1]
        shapes.append(((ny + 1) // 2, (nx + 1) // 2))
    sizes = [a * b for a, b in shapes]
    offs = np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64)
    shapes = np.array(shapes, dtype=np.int64)
    pyr = np.empty((5, sum(sizes)), np.float64)
    _fill_pyramids(z, nozzle.cone_slope * h, pyr, offs, shapes)
    return pyr, offs, shapes


def _as_nan(values: np.ndarray) -> np.ndarray:
    values[np.isneginf(values)] = np.nan
    return values


@dataclass(frozen=True)
class NLSurface:
    """The NL-surface of a Z-map and nozzle: the grid ITO and exact evaluation anywhere.

    ``z_nl`` : (ny, nx) float64, mm; NaN where no sample is within the nozzle's reach.
    """

    zmap: ZMap
    nozzle: Nozzle
    z_nl: np.ndarray = field(repr=False)
    _pyr: tuple = field(repr=False, compare=False)

    def exact_at(self, x_mm, y_mm) -> np.ndarray:
        """Exact C-space of the samples at points (mm): max over samples p of S(p) - T(p - q); NaN if none in reach."""
        x, y = np.broadcast_arrays(np.asarray(x_mm, float), np.asarray(y_mm, float))
        qi, qj = self.zmap.to_grid(x.ravel(), y.ravel())
        kp = _kernel_params(self.nozzle, self.zmap.spacing_mm)
        out = _search_points(*self._pyr, np.ascontiguousarray(qi), np.ascontiguousarray(qj), kp)
        return _as_nan(out).reshape(x.shape)

    def max_along(self, x0_mm, y0_mm, x1_mm, y1_mm) -> float:
        """Exact supremum (mm) of the C-space over the XY segment (x0, y0) -> (x1, y1); NaN if nothing in reach.

        A tip moved straight along the segment at or above this height touches nothing, however
        the C-space jumps between samples (posts entering the cone's rim or the block's footprint).
        """
        (ai, bi), (aj, bj) = self.zmap.to_grid((x0_mm, x1_mm), (y0_mm, y1_mm))
        kp = _kernel_params(self.nozzle, self.zmap.spacing_mm)
        best = _search_segment(*self._pyr, float(ai), float(aj), float(bi), float(bj), -np.inf, kp)
        return float(best) if best > -np.inf else math.nan

    def bilinear_at(self, x_mm, y_mm) -> np.ndarray:
        """Bilinear interpolation of the grid ITO at points (mm); NaN outside the grid or next to a NaN node."""
        return bilinear(self.z_nl, self.zmap, x_mm, y_mm)

    def height_at(self, x_mm, y_mm) -> np.ndarray:
        """NL-point height (mm): the larger of the bilinear grid ITO and the exact C-space; never below either."""
        return np.fmax(self.bilinear_at(x_mm, y_mm), self.exact_at(x_mm, y_mm))

    def design_at(self, x_mm, y_mm) -> np.ndarray:
        """Design surface between nodes: bilinear interpolation of the samples (NaN next to no-material)."""
        return bilinear(self.zmap.z, self.zmap, x_mm, y_mm)


def bilinear(grid: np.ndarray, zmap: ZMap, x_mm, y_mm) -> np.ndarray:
    """Bilinear interpolation of a (ny, nx) grid on ``zmap``'s nodes at points (mm); NaN outside."""
    x, y = np.broadcast_arrays(np.asarray(x_mm, float), np.asarray(y_mm, float))
    gi, gj = zmap.to_grid(x, y)
    ny, nx = grid.shape
    eps = 1e-9
    inside = (gi >= -eps) & (gi <= ny - 1 + eps) & (gj >= -eps) & (gj <= nx - 1 + eps)
    gi = np.clip(np.where(inside, gi, 0.0), 0.0, ny - 1)
    gj = np.clip(np.where(inside, gj, 0.0), 0.0, nx - 1)
    i0 = np.minimum(np.floor(gi).astype(np.intp), ny - 2)
    j0 = np.minimum(np.floor(gj).astype(np.intp), nx - 2)
    fi, fj = gi - i0, gj - j0
    v = (
        grid[i0, j0] * (1 - fi) * (1 - fj)
        + grid[i0, j0 + 1] * (1 - fi) * fj
        + grid[i0 + 1, j0] * fi * (1 - fj)
        + grid[i0 + 1, j0 + 1] * fi * fj
    )
    return np.where(inside, v, np.nan)


def nl_surface(zmap: ZMap, nozzle: Nozzle) -> NLSurface:
    """Compute the grid ITO of ``zmap`` for ``nozzle`` and wrap it for evaluation anywhere."""
    pyr = _pyramid(zmap.z, nozzle, zmap.spacing_mm)
    kp = _kernel_params(nozzle, zmap.spacing_mm)
    certified = _certify(zmap.z, nozzle, zmap.spacing_mm)
    z_nl = _as_nan(_search_grid(*pyr, kp, certified))
    z_nl.flags.writeable = False
    return NLSurface(zmap, nozzle, z_nl, pyr)


def inverse_tool_offset(zmap: ZMap, nozzle: Nozzle) -> np.ndarray:
    """The NL-surface on the Z-map's grid: (ny, nx) float64 mm, NaN where no sample is in reach."""
    return nl_surface(zmap, nozzle).z_nl
