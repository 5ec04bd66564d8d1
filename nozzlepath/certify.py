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


def certify(z: np.ndarray, nozzle: Nozzle, h: float) -> np.ndarray:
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


