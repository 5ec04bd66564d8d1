"""Point kernels over the NL-surface for the planner and travel: height, material, line deviation (numba).

Each kernel takes a *field* tuple ``(z_nl, z, pyr, offs, shapes, kp, geo, scratch)`` made by
:func:`field`: the grid ITO, the design samples, the exact C-space search structure of
:mod:`nozzlepath.cspace`, ``geo = (x0, y0, h, ox, oy, cos, sin)`` (grid origin and spacing,
raster-frame origin and direction) and the search's scratch space. Single-point calls cost about a microsecond, so the
planner (and the Gymnasium env) can evaluate the paper's rule point by point.

Heights are ``NLSurface.height_at``: max of the bilinear grid ITO and the exact C-space of the
samples. Between samples a check along a line uses the C-space's Lipschitz constant in the
cone's range, cot(half-angle) (``cspace-notes.md``), to bound what lies between its samples.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .cspace import NLSurface
from .pyramid import _STACK, _kernel_params, _search

# A line is sampled at most this many grid spacings apart (the issue: at most h/2).
SAMPLE_CELLS = 0.5
# Intervals between samples are bisected while the Lipschitz bound could exceed the threshold,
# down to this many grid spacings.
REFINE_CELLS = 1.0 / 64.0
_EDGE_EPS = 1e-9


def field(nls: NLSurface, origin_mm=(0.0, 0.0), angle_deg: float = 0.0) -> tuple:
    """The kernels' view of ``nls`` with a raster frame at ``origin_mm`` pointing ``angle_deg`` from +x."""
    zm = nls.zmap
    a = math.radians(angle_deg)
    geo = np.array((zm.origin_mm[0], zm.origin_mm[1], zm.spacing_mm, origin_mm[0], origin_mm[1],
                    math.cos(a), math.sin(a)))
    # The exact search's scratch space, shared by every call (these kernels run serially).
    scratch = (np.empty((3, _STACK), np.int64), np.empty(_STACK, np.float64))
    return (nls.z_nl, zm.z, *nls._pyr, _kernel_params(nls.nozzle, zm.spacing_mm), geo, scratch)


def lipschitz(nls: NLSurface) -> float:
    """Largest slope (mm/mm) of the C-space in the cone's range: cot(half-angle)."""
    return nls.nozzle.cone_slope


@numba.njit(cache=True)
def bilinear1(grid, gi, gj):
    """Bilinear value of ``grid`` at fractional (row, col); NaN outside or next to a NaN node (as cspace.bilinear)."""
    ny, nx = grid.shape
    if gi < -_EDGE_EPS or gi > ny - 1 + _EDGE_EPS or gj < -_EDGE_EPS or gj > nx - 1 + _EDGE_EPS:
        return np.nan
    gi = min(max(gi, 0.0), ny - 1.0)
    gj = min(max(gj, 0.0), nx - 1.0)
    i0 = min(int(math.floor(gi)), ny - 2)
    j0 = min(int(math.floor(gj)), nx - 2)
    fi = gi - i0
    fj = gj - j0
    return (grid[i0, j0] * (1 - fi) * (1 - fj) + grid[i0, j0 + 1] * (1 - fi) * fj
            + grid[i0 + 1, j0] * fi * (1 - fj) + grid[i0 + 1, j0 + 1] * fi * fj)


@numba.njit(cache=True)
def height(fld, x, y):
    """NL-point height (mm) at (x, y) mm: max(bilinear grid ITO, exact C-space); NaN if nothing in reach."""
    z_nl, _, pyr, offs, shapes, kp, geo, scratch = fld
    gi = (y - geo[1]) / geo[2]
    gj = (x - geo[0]) / geo[2]
    seed = bilinear1(z_nl, gi, gj)
    if not seed == seed:
        seed = -np.inf
    best = _search(pyr, offs, shapes, gi, gj, seed, kp, scratch[0], scratch[1])
    if best == -np.inf:
        return np.nan
    return best


@numba.njit(cache=True)
def in_material(fld, x, y):
    """True where the design surface's bilinear interpolation exists (its cell's four nodes hold material)."""
    geo = fld[6]
    s = bilinear1(fld[1], (y - geo[1]) / geo[2], (x - geo[0]) / geo[2])
    return s == s


@numba.njit(cache=True)
def frame_xy(fld, u, v):
    """Raster-frame (u along the feed, v along the pick) to XY, mm."""
    geo = fld[6]
    return geo[3] + u * geo[5] - v * geo[6], geo[4] + u * geo[6] + v * geo[5]


@numba.njit(cache=True)
def _refine(fld, x0, y0, z0, dx, dy, dz, ta, tb, da, db, sign, best, slope, stop, min_len, length):
    """Bisect [ta, tb] (fractions of the line) while the Lipschitz bound on sign*d could beat max(best, stop)."""
    st_a = np.empty(128)
    st_b = np.empty(128)
    st_da = np.empty(128)
    st_db = np.empty(128)
    sp = 0
    st_a[0], st_b[0], st_da[0], st_db[0] = ta, tb, da, db
    sp = 1
    while sp > 0:
        sp -= 1
        a, b, fa, fb = st_a[sp], st_b[sp], st_da[sp], st_db[sp]
        span = (b - a) * length
        bound = 0.5 * (fa + fb) + 0.5 * slope * span
        if bound <= best or bound <= stop or span < min_len or sp > 125:
            continue
        m = 0.5 * (a + b)
        fm = sign * (height(fld, x0 + m * dx, y0 + m * dy) - (z0 + m * dz))
        if fm > best:
            best = fm
        st_a[sp], st_b[sp], st_da[sp], st_db[sp] = a, m, fa, fm
        st_a[sp + 1], st_b[sp + 1], st_da[sp + 1], st_db[sp + 1] = m, b, fm, fb
        sp += 2
    return best


@numba.njit(cache=True)
def line_dev(fld, x0, y0, z0, x1, y1, z1, lip, stop):
    """(gouge, float) in mm of the straight line p0 -> p1 against the NL-surface (both >= 0).

    Sampled at most ``SAMPLE_CELLS`` grid spacings apart; where the Lipschitz bound (``lip`` plus
    the line's own slope) says a gap between samples could exceed ``stop``, it is bisected.
    """
    h = fld[6][2]
    dx = x1 - x0
    dy = y1 - y0
    dz = z1 - z0
    length = math.hypot(dx, dy)
    if length == 0.0:
        hz = height(fld, x0, y0)
        return max(0.0, hz - min(z0, z1)), max(0.0, max(z0, z1) - hz)
    n = max(1, int(math.ceil(length / (SAMPLE_CELLS * h))))
    d = np.empty(n + 1)
    gouge = 0.0
    flt = 0.0
    for k in range(n + 1):
        t = k / n
        d[k] = height(fld, x0 + t * dx, y0 + t * dy) - (z0 + t * dz)
        gouge = max(gouge, d[k])
        flt = max(flt, -d[k])
    slope = lip + abs(dz) / length
    min_len = REFINE_CELLS * h
    for k in range(n):
        ta = k / n
        tb = (k + 1) / n
        gouge = _refine(fld, x0, y0, z0, dx, dy, dz, ta, tb, d[k], d[k + 1], 1.0, gouge, slope, stop, min_len, length)
        flt = _refine(fld, x0, y0, z0, dx, dy, dz, ta, tb, -d[k], -d[k + 1], -1.0, flt, slope, stop, min_len, length)
    return gouge, flt


@numba.njit(cache=True)
def max_height_along(fld, x0, y0, x1, y1, lip):
    """An upper bound (mm) of the NL-surface along the XY segment p0 -> p1: sampled maximum + Lipschitz margin.

    Each sample's exact search is seeded with the running maximum, so it only has to look for
    samples above what is already known (the bilinear part is taken at every sample as well).
    """
    z_nl, _, pyr, offs, shapes, kp, geo, scratch = fld
    h = geo[2]
    length = math.hypot(x1 - x0, y1 - y0)
    n = max(1, int(math.ceil(length / (SAMPLE_CELLS * h))))
    best = -np.inf
    for k in range(n + 1):
        t = k / n
        gi = (y0 + t * (y1 - y0) - geo[1]) / h
        gj = (x0 + t * (x1 - x0) - geo[0]) / h
        b = bilinear1(z_nl, gi, gj)
        if b > best:
            best = b
        best = _search(pyr, offs, shapes, gi, gj, best, kp, scratch[0], scratch[1])
    return best + 0.5 * lip * length / n
