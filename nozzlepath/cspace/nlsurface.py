"""The nozzle's configuration space: the inverse tool offset (ITO, the NL-surface) of a Z-map.

z_NL(q) = max over surface samples p of [S(p) - T(p - q)], T the nozzle's lower envelope
(``nozzlepath.cspace.nozzle``); NaN samples and samples outside the map are no obstacle.

Exact and fast, in two stages: a sliding-window certificate (``nozzlepath.cspace._certify``) proves, for
most nodes of a smooth surface, that no other sample can lift the nozzle above the node's own
height; the remaining nodes, and every off-grid query, run a branch-and-bound search over
max-pyramids of the samples (``nozzlepath.cspace.pyramid``). Both use only true bounds, so the result
equals the brute force over all samples to rounding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..surface.zmap import ZMap
from ..tolerances import GRID_EDGE_EPS
from ._certify import certify
from .face import disc_extreme
from .nozzle import Nozzle
from .pyramid import build_pyramids, envelope_height, kernel_params, search_grid, search_points, search_segment

__all__ = ["NLSurface", "bilinear", "envelope_height", "inverse_tool_offset", "nl_surface"]


def _as_nan(values: np.ndarray) -> np.ndarray:
    values[np.isneginf(values)] = np.nan
    return values


@dataclass(frozen=True)
class NLSurface:
    """The NL-surface of a Z-map and nozzle: the grid ITO and exact evaluation anywhere.

    ``z_nl`` : (ny, nx) float64, mm; NaN where no sample is within the nozzle's reach.
    ``pyramids`` : ``(pyr, offs, shapes)`` of :func:`nozzlepath.cspace.pyramid.build_pyramids`, for numba callers
    of :func:`nozzlepath.cspace.pyramid.search_point` (the planner's point kernels).
    """

    zmap: ZMap
    nozzle: Nozzle
    z_nl: np.ndarray = field(repr=False)
    pyramids: tuple = field(repr=False, compare=False)

    def exact_at(self, x_mm, y_mm) -> np.ndarray:
        """Exact C-space of the samples at points (mm): max over samples p of S(p) - T(p - q); NaN if none in reach."""
        x, y = np.broadcast_arrays(np.asarray(x_mm, float), np.asarray(y_mm, float))
        qi, qj = self.zmap.to_grid(x.ravel(), y.ravel())
        kp = kernel_params(self.nozzle, self.zmap.spacing_mm)
        out = search_points(*self.pyramids, np.ascontiguousarray(qi), np.ascontiguousarray(qj), kp)
        return _as_nan(out).reshape(x.shape)

    def max_along(self, x0_mm, y0_mm, x1_mm, y1_mm) -> float:
        """Exact supremum (mm) of the C-space over the XY segment (x0, y0) -> (x1, y1); NaN if nothing in reach.

        A tip moved straight along the segment at or above this height touches nothing, however
        the C-space jumps between samples (posts entering the cone's rim or the block's footprint).
        """
        (ai, bi), (aj, bj) = self.zmap.to_grid((x0_mm, x1_mm), (y0_mm, y1_mm))
        kp = kernel_params(self.nozzle, self.zmap.spacing_mm)
        best = search_segment(*self.pyramids, float(ai), float(aj), float(bi), float(bj), -np.inf, kp)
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
    eps = GRID_EDGE_EPS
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
    """Compute the grid ITO of ``zmap`` for ``nozzle`` and wrap it for evaluation anywhere.

    With a flat tip face the grid ITO at each node is also at least the highest point of the design's bilinear
    interpolant under the face's disc (:func:`nozzlepath.cspace.face.disc_extreme`): the face rests on the
    design between the samples, not only on them, so its C-space does not ripple as samples cross its rim.
    ``exact_at`` and ``max_along`` stay the exact C-space of the samples (the collision reference, never above
    the grid ITO where the design is linear between samples).
    """
    pyr = build_pyramids(zmap.z, nozzle, zmap.spacing_mm)
    kp = kernel_params(nozzle, zmap.spacing_mm)
    certified = certify(zmap.z, nozzle, zmap.spacing_mm)
    z_nl = _as_nan(search_grid(*pyr, kp, certified))
    if nozzle.tip_radius_mm > 0:  # the face rests on the design between the samples too (cspace.face)
        rim = disc_extreme(zmap.z, zmap.spacing_mm, nozzle.tip_radius_mm, "max")
        z_nl = np.where(np.isnan(z_nl), np.nan, np.fmax(z_nl, rim))
    z_nl.flags.writeable = False
    return NLSurface(zmap, nozzle, z_nl, pyr)


def inverse_tool_offset(zmap: ZMap, nozzle: Nozzle) -> np.ndarray:
    """The NL-surface on the Z-map's grid: (ny, nx) float64 mm, NaN where no sample is in reach."""
    return nl_surface(zmap, nozzle).z_nl
