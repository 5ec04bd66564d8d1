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
def _t_lower(dx0, dx1, dy0, dy1, kp):
    """Lowest envelope height T (mm) over offsets [dx0, dx1] x [dy0, dy1] (cells); exact for a single offset."""
    gx = _interval_gap(dx0, dx1)
    gy = _interval_gap(dy0, dy1)
    d2 = gx * gx + gy * gy
    t = np.inf
    if d2 <= kp[1] + FOOTPRINT_EPS:
        r = math.sqrt(d2)
        if r <= kp[0]:
            t = 0.0
        else:
            t = min((r - kp[0]) * kp[2], kp[3])
    if kp[4] != 0.0:
        eps = FOOTPRINT_EPS
        if dx1 >= kp[5] - eps and dx0 <= kp[6] + eps and dy1 >= kp[7] - eps and dy0 <= kp[8] + eps:
            t = min(t, kp[9])
    return t


@numba.njit(cache=True)
def _search(pyr, offs, shapes, qi, qj, best, kp):
    """max(best, max over samples p of S(p) - T(p - q)) for q = (qi, qj) in grid units."""
    ny = shapes[0, 0]
    nx = shapes[0, 1]
    top = shapes.shape[0] - 1
    st_l = np.empty(_STACK, np.int64)
    st_i = np.empty(_STACK, np.int64)
    st_j = np.empty(_STACK, np.int64)
    sp = 1
    st_l[0] = top
    st_i[0] = 0
    st_j[0] = 0
    while sp > 0:
        sp -= 1
        lev = st_l[sp]
        bi = st_i[sp]
        bj = st_j[sp]
        v = pyr[offs[lev] + bi * shapes[lev, 1] + bj]
        if v == -np.inf or v <= best:
            continue
        size = 1 << lev
        i0 = bi * size
        j0 = bj * size
        i1 = min(i0 + size, ny) - 1
        j1 = min(j0 + size, nx) - 1
        t = _t_lower(j0 - qj, j1 - qj, i0 - qi, i1 - qi, kp)
        if v - t <= best:
            continue
        if lev == 0:
            best = v - t
            continue
        cl = lev - 1
        for di in range(2):
            ci = 2 * bi + 1 - di
            if ci >= shapes[cl, 0]:
                continue
            for dj in range(2):
                cj = 2 * bj + 1 - dj
                if cj >= shapes[cl, 1]:
                    continue
                st_l[sp] = cl
                st_i[sp] = ci
                st_j[sp] = cj
                sp += 1
    return best


@numba.njit(cache=True, parallel=True)
def _search_grid(pyr, offs, shapes, kp):
    ny = shapes[0, 0]
    nx = shapes[0, 1]
    out = np.empty((ny, nx), np.float64)
    for i in numba.prange(ny):
        for j in range(nx):
            s = pyr[i * nx + j]
            t0 = _t_lower(0.0, 0.0, 0.0, 0.0, kp)
            out[i, j] = _search(pyr, offs, shapes, float(i), float(j), s - t0, kp)
    return out


@numba.njit(cache=True, parallel=True)
def _search_points(pyr, offs, shapes, qi, qj, kp):
    ny = shapes[0, 0]
    nx = shapes[0, 1]
    out = np.empty(qi.shape[0], np.float64)
    for k in numba.prange(qi.shape[0]):
        # Seed with the nearest node's exact contribution: a good bound makes the search short.
        ni = min(max(int(round(qi[k])), 0), ny - 1)
        nj = min(max(int(round(qj[k])), 0), nx - 1)
        di = ni - qi[k]
        dj = nj - qj[k]
        seed = pyr[ni * nx + nj] - _t_lower(dj, dj, di, di, kp)
        if not seed == seed:
            seed = -np.inf
        out[k] = _search(pyr, offs, shapes, qi[k], qj[k], seed, kp)
    return out


def _pyramid(z: np.ndarray):
    """Flat max-pyramid of z (NaN -> -inf): level k holds maxima of 2^k x 2^k blocks."""
    level = np.where(np.isfinite(z), z, -np.inf)
    levels = [level]
    while level.shape != (1, 1):
        ny, nx = level.shape
        padded = np.full((ny + ny % 2, nx + nx % 2), -np.inf)
        padded[:ny, :nx] = level
        level = padded.reshape(padded.shape[0] // 2, 2, padded.shape[1] // 2, 2).max(axis=(1, 3))
        levels.append(level)
    shapes = np.array([lv.shape for lv in levels], dtype=np.int64)
    offs = np.concatenate(([0], np.cumsum([lv.size for lv in levels])[:-1])).astype(np.int64)
    return np.concatenate([lv.ravel() for lv in levels]), offs, shapes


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
    pyr = _pyramid(zmap.z)
    kp = _kernel_params(nozzle, zmap.spacing_mm)
    z_nl = _as_nan(_search_grid(*pyr, kp))
    z_nl.flags.writeable = False
    return NLSurface(zmap, nozzle, z_nl, pyr)


def inverse_tool_offset(zmap: ZMap, nozzle: Nozzle) -> np.ndarray:
    """The NL-surface on the Z-map's grid: (ny, nx) float64 mm, NaN where no sample is in reach."""
    return nl_surface(zmap, nozzle).z_nl
