"""Sliding-window certificate: nodes whose own height is provably their NL-surface height (numba)."""

from __future__ import annotations

import math

import numba
import numpy as np

from .nozzle import FOOTPRINT_EPS, Nozzle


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
def _row_pass(base, cj, c0, c1, out):
    """out[i, j] = max over column offsets dx in [c0, c1] of base[i, j + dx] - cj * (j + dx); -inf off the map."""
    ny, nx = base.shape
    m = nx + c1 - c0
    for i in numba.prange(ny):
        line = np.empty(nx)
        for j in range(nx):
            line[j] = base[i, j] - cj * j
        _slide_line(line, nx, c0, c1, np.empty(m), np.empty(m), out[i])


_CHUNK = 32


@numba.njit(cache=True, parallel=True)
def _col_pass_min(src, ci, r0, r1, cj, extra, acc):
    """acc = min(acc, W + ci*i + cj*j + extra), W[i, j] = max over dy in [r0, r1] of src[i + dy, j] - ci * (i + dy).

    The van Herk blocks run down the rows for a chunk of columns at a time, so every access is
    along a row.
    """
    ny, nx = src.shape
    width = r1 - r0 + 1
    m = ny + width - 1
    for cb in numba.prange((nx + _CHUNK - 1) // _CHUNK):
        j0 = cb * _CHUNK
        w = min(_CHUNK, nx - j0)
        pre = np.empty((m, w))
        suf = np.empty((m, w))
        for k0 in range(0, m, width):
            k1 = min(k0 + width, m)
            for k in range(k0, k1):
                t = k + r0
                for jj in range(w):
                    v = src[t, j0 + jj] - ci * t if 0 <= t < ny else -np.inf
                    pre[k, jj] = v if k == k0 else max(pre[k - 1, jj], v)
            for k in range(k1 - 1, k0 - 1, -1):
                t = k + r0
                for jj in range(w):
                    v = src[t, j0 + jj] - ci * t if 0 <= t < ny else -np.inf
                    suf[k, jj] = v if k == k1 - 1 else max(suf[k + 1, jj], v)
        for i in range(ny):
            for jj in range(w):
                j = j0 + jj
                v = max(suf[i, jj], pre[i + width - 1, jj]) + ci * i + cj * j + extra
                if v < acc[i, j]:
                    acc[i, j] = v


def _window_bound(base, rows, r0, r1, c0, c1, extra):
    """max over offsets [r0, r1] x [c0, c1] of base, plus ``extra``: the bound of a flat part of the nozzle."""
    _row_pass(base, 0.0, c0, c1, rows)
    acc = np.full(base.shape, np.inf)
    _col_pass_min(rows, 0.0, r0, r1, 0.0, extra, acc)
    return acc


def certify(z: np.ndarray, nozzle: Nozzle, h: float) -> np.ndarray:
    """(ny, nx) bool: nodes where no other sample can lift the nozzle above the node's own height.

    A cheap exact-safe filter before the search. The footprint's bounding square less the node is
    split into the right half (dx >= 1), the left half (dx <= -1) and the column dx = 0; the halves
    into quadrants above and below. In a quadrant r >= a*|dx| + b*|dy| for (a, b) in {(1, 0),
    (0, 1), (1/sqrt2, 1/sqrt2)}, so inside the cone T >= cot * (a|dx| + b|dy| - r_tip) and a
    sliding-window maximum of the correspondingly tilted surface bounds every sample's
    S(p) - T(p - q) there; the row pass of a tilt serves both quadrants of a half. The shoulder's
    and block's flat heights are bounded by window maxima of S itself. Where every bound stays
    at or below S(q), z_NL(q) = S(q) exactly.
    """
    base = np.where(np.isfinite(z), z, -np.inf)
    c = nozzle.cone_slope * h
    rt = nozzle.tip_radius_mm / h
    r = int(math.floor(math.sqrt((nozzle.reach_radius_mm / h) ** 2 + FOOTPRINT_EPS)))
    ok = np.isfinite(z)
    rows = np.empty(z.shape)
    if nozzle.reach_radius_mm > nozzle.cone_radius_mm and r > 0:
        # Within the cone the cap at cone_h is never reached (a|dx| + b|dy| <= r); the shoulder
        # beyond it needs its own bound.
        ok &= _window_bound(base, rows, -r, r, -r, r, -nozzle.cone_height_mm) <= base
    if nozzle.has_block:
        x0, x1, y0, y1 = (v / h for v in nozzle.block_bounds_mm())
        lo_j, hi_j = math.ceil(x0 - FOOTPRINT_EPS), math.floor(x1 + FOOTPRINT_EPS)
        lo_i, hi_i = math.ceil(y0 - FOOTPRINT_EPS), math.floor(y1 + FOOTPRINT_EPS)
        if lo_j <= hi_j and lo_i <= hi_i:
            ok &= _window_bound(base, rows, lo_i, hi_i, lo_j, hi_j, -nozzle.block_height_mm) <= base
    if r == 0:
        return ok
    d = 1 / math.sqrt(2)
    tip = c * rt
    for sx, (c0, c1) in ((1, (1, r)), (-1, (-r, -1))):
        upper = np.full(z.shape, np.inf)
        lower = np.full(z.shape, np.inf)
        for a, b in ((1.0, 0.0), (0.0, 1.0), (d, d)):
            _row_pass(base, c * a * sx, c0, c1, rows)
            _col_pass_min(rows, c * b, 0, r, c * a * sx, tip, upper)  # dy >= 0
            _col_pass_min(rows, -c * b, -r, -1, c * a * sx, tip, lower)  # dy <= -1
        ok &= (upper <= base) & (lower <= base)
    # the column dx = 0 above and below the node: r = |dy| exactly
    above = np.full(z.shape, np.inf)
    _col_pass_min(base, c, 1, r, 0.0, tip, above)
    below = np.full(z.shape, np.inf)
    _col_pass_min(base, -c, -r, -1, 0.0, tip, below)
    return ok & (above <= base) & (below <= base)
