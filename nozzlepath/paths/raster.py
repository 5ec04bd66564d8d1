"""The raster frame: feed/pick coordinates, where a pass crosses material, and the part's boundary loops.

Geometry shared by the planner, the tuner (``optim``) and the environments (``envs``): none of it plans.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..cspace import field as nlfield
from ..cspace.nlsurface import NLSurface
from ..errors import SurfaceError
from ..surface.zmap import ZMap
from ..tolerances import PARALLEL_EPS, PASS_END_INSET_MM


@dataclass(frozen=True)
class RasterFrame:
    """Feed/pick coordinates: u along the feed (``angle_deg`` from +x), v along the pick (+90 deg).

    ``origin_mm`` is the XY point at (u, v) = (0, 0).
    """

    angle_deg: float = 0.0
    origin_mm: tuple[float, float] = (0.0, 0.0)

    @property
    def _cs(self):
        a = math.radians(self.angle_deg)
        return math.cos(a), math.sin(a)

    def to_frame(self, x_mm, y_mm):
        """XY (mm) to (u, v) (mm)."""
        c, s = self._cs
        dx = np.asarray(x_mm, float) - self.origin_mm[0]
        dy = np.asarray(y_mm, float) - self.origin_mm[1]
        return dx * c + dy * s, -dx * s + dy * c

    def to_xy(self, u_mm, v_mm):
        """(u, v) (mm) to XY (mm)."""
        c, s = self._cs
        u, v = np.asarray(u_mm, float), np.asarray(v_mm, float)
        return self.origin_mm[0] + u * c - v * s, self.origin_mm[1] + u * s + v * c

    def field(self, nls: NLSurface) -> tuple:
        return nlfield.field(nls, self.origin_mm, self.angle_deg)


def _full_cells(zmap: ZMap) -> np.ndarray:
    """(ny - 1, nx - 1) bool: cells with material at all four nodes (where the design's bilinear exists)."""
    m = zmap.mask
    full = m[:-1, :-1] & m[1:, :-1] & m[:-1, 1:] & m[1:, 1:]
    if not full.any():
        raise SurfaceError("the Z-map has no grid cell with material at all four corners: nothing to print")
    return full


def raster_frame(zmap: ZMap, angle_deg: float = 0.0, *, loops=None) -> tuple[RasterFrame, float, float]:
    """The frame whose first pass (v = 0) and pass starts (u = 0) touch the part's edges.

    Returns ``(frame, u_max_mm, v_max_mm)``: the part spans [0, u_max] x [0, v_max] in the frame.
    The extremes of u and v over the part are at corners of its boundary (``perimeter_loops``,
    which may be passed in when already made).
    """
    xy = np.concatenate(perimeter_loops(zmap) if loops is None else loops)
    u, v = RasterFrame(angle_deg).to_frame(xy[:, 0], xy[:, 1])
    u0, v0 = float(u.min()), float(v.min())
    ox, oy = RasterFrame(angle_deg).to_xy(u0, v0)
    return RasterFrame(angle_deg, (float(ox), float(oy))), float(u.max() - u0), float(v.max() - v0)


def pass_segments(nls: NLSurface, frame: RasterFrame, v_mm: float) -> list[tuple[float, float]]:
    """Where the pass at pick coordinate ``v_mm`` crosses material: [(u_start, u_end), ...] in mm, increasing u.

    Material is where the design surface's bilinear interpolation exists (all four nodes of the
    cell finite). Exact: the line is cut where it crosses the grid lines and each piece is tested
    inside its cell; ends are pulled ``PASS_END_INSET_MM`` inwards so they lie in a material cell.
    """
    zm = nls.zmap
    x0, x1, y0, y1 = zm.extent_mm
    c, s = frame._cs
    u_c, _ = frame.to_frame(np.array([x0, x1, x0, x1]), np.array([y0, y0, y1, y1]))
    lo, hi = float(u_c.min()), float(u_c.max())
    px, py = frame.to_xy(0.0, float(v_mm))  # the line is (px, py) + u (c, s)
    cuts = [np.array([lo, hi])]
    if abs(c) > PARALLEL_EPS:
        cuts.append((zm.x_mm - px) / c)
    if abs(s) > PARALLEL_EPS:
        cuts.append((zm.y_mm - py) / s)
    u = np.unique(np.clip(np.concatenate(cuts), lo, hi))
    if u.size < 2:
        return []
    xm, ym = frame.to_xy(0.5 * (u[:-1] + u[1:]), float(v_mm))
    inside = np.isfinite(nls.design_at(xm, ym)).astype(np.int8)
    flips = np.diff(np.concatenate(([0], inside, [0])))
    starts, ends = np.nonzero(flips == 1)[0], np.nonzero(flips == -1)[0]
    eps = PASS_END_INSET_MM
    return [(float(u[a]) + eps, float(u[b]) - eps) for a, b in zip(starts, ends, strict=True)
            if u[b] - u[a] > 4 * eps]


def perimeter_loops(zmap: ZMap) -> list[np.ndarray]:
    """Boundaries of the material domain (union of full cells) as closed XY polylines (m, 2), mm.

    Counter-clockwise around material (holes clockwise), along cell edges, straight runs merged;
    each loop's last vertex repeats its first. Deterministic order.
    """
    full = np.pad(_full_cells(zmap), 1)
    c = full[1:-1, 1:-1]
    # (neighbour across the edge, start node offset, end node offset) per edge, material on the left.
    sides = (
        (full[:-2, 1:-1], (0, 0), (0, 1)),   # bottom, +x
        (full[1:-1, 2:], (0, 1), (1, 1)),    # right, +y
        (full[2:, 1:-1], (1, 1), (1, 0)),    # top, -x
        (full[1:-1, :-2], (1, 0), (0, 0)),   # left, -y
    )
    edges = []
    for other, a, b in sides:
        i, j = np.nonzero(c & ~other)
        edges += [((ii + a[0], jj + a[1]), (ii + b[0], jj + b[1]))
                  for ii, jj in zip(i.tolist(), j.tolist(), strict=True)]
    edges.sort()
    out: dict = {}
    for e in edges:
        out.setdefault(e[0], []).append(e[1])
    loops = []
    for start in sorted(out):
        while out.get(start):
            loop = [start]
            node = start
            while True:
                nxt = out[node].pop(0)
                loop.append(nxt)
                node = nxt
                if node == start:
                    break
            pts = np.array(loop, dtype=np.float64)
            d = np.diff(pts, axis=0)
            turn = np.ones(len(pts), dtype=bool)
            turn[1:-1] = np.any(d[1:] != d[:-1], axis=1)
            pts = pts[turn]
            h = zmap.spacing_mm
            loops.append(np.column_stack((zmap.origin_mm[0] + pts[:, 1] * h, zmap.origin_mm[1] + pts[:, 0] * h)))
    return loops
