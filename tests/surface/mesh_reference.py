"""Brute-force top envelope for the mesh tests: every triangle against every node, in exact rational arithmetic.

Written independently of nozzlepath.surface._envelope: Fractions decide containment and give the height,
so the only rounding is the final conversion of the height to float.
"""

from fractions import Fraction

import numpy as np


def _orient(a, b, c):
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def _on_segment_top(v, p):
    """Top z over p of a triangle whose XY projection is a segment or a point; None if p is not on it."""
    pts = [(x, y) for x, y, _ in v]
    far = max(((i, j) for i in range(3) for j in range(3)),
              key=lambda ij: abs(pts[ij[0]][0] - pts[ij[1]][0]) + abs(pts[ij[0]][1] - pts[ij[1]][1]))
    a, b = pts[far[0]], pts[far[1]]
    if a == b:
        return max(z for _, _, z in v) if p == a else None
    if _orient(a, b, p) != 0:
        return None
    best = None
    for k in range(3):
        (ux, uy, uz), (wx, wy, wz) = v[k], v[(k + 1) % 3]
        if not (min(ux, wx) <= p[0] <= max(ux, wx) and min(uy, wy) <= p[1] <= max(uy, wy)):
            continue
        if (ux, uy) == (wx, wy):
            z = max(uz, wz)
        else:
            s = (p[0] - ux) / (wx - ux) if wx != ux else (p[1] - uy) / (wy - uy)
            z = uz + s * (wz - uz)
        best = z if best is None else max(best, z)
    return best


def brute_envelope(tri, xs, ys) -> np.ndarray:
    """(ny, nx) highest z of closed triangles ``tri`` (n, 3, 3) over the nodes (xs[j], ys[i]); NaN where none."""
    tri = np.asarray(tri, dtype=np.float64)
    out = np.full((len(ys), len(xs)), np.nan)
    fx = [Fraction(float(x)) for x in xs]
    fy = [Fraction(float(y)) for y in ys]
    for t in tri:
        v = [tuple(Fraction(float(c)) for c in row) for row in t]
        cols = np.nonzero((xs >= t[:, 0].min()) & (xs <= t[:, 0].max()))[0]
        rows = np.nonzero((ys >= t[:, 1].min()) & (ys <= t[:, 1].max()))[0]
        area = _orient(v[0], v[1], v[2])
        for i in rows:
            for j in cols:
                p = (fx[j], fy[i])
                if area == 0:
                    z = _on_segment_top(v, p)
                else:
                    w = [_orient(v[1], v[2], p), _orient(v[2], v[0], p), _orient(v[0], v[1], p)]
                    if any(wk * area < 0 for wk in w):
                        continue
                    z = (w[0] * v[0][2] + w[1] * v[1][2] + w[2] * v[2][2]) / area
                if z is not None and not (float(z) <= out[i, j]):
                    out[i, j] = float(z)
    return out


def ray_envelope(tri, xs, ys) -> np.ndarray:
    """(ny, nx) z of trimesh's first hit of a ray cast straight down from above each node; NaN where none hits."""
    import trimesh
    from trimesh.ray.ray_triangle import RayMeshIntersector

    tri = np.asarray(tri, dtype=np.float64)
    mesh = trimesh.Trimesh(tri.reshape(-1, 3), np.arange(3 * len(tri)).reshape(-1, 3), process=False)
    gx, gy = np.meshgrid(xs, ys)
    top = tri[..., 2].max() + 1.0
    origins = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, top)], axis=1)
    dirs = np.tile([0.0, 0.0, -1.0], (gx.size, 1))
    loc, idx, _ = RayMeshIntersector(mesh).intersects_location(origins, dirs, multiple_hits=False)
    out = np.full(gx.size, np.nan)
    out[idx] = loc[:, 2]
    return out.reshape(gx.shape)
