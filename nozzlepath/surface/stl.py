"""A Z-map as a watertight solid: triangulated top surface, flat bottom, vertical side walls; binary STL out (and in).

The solid covers the grid cells whose four corner nodes all hold material (finite heights). Each such
cell gives two top triangles (diagonal from node (i, j) to (i+1, j+1)) and two bottom triangles; every
cell edge not shared with another such cell gets a wall quad from the bottom up to the surface. All
triangles are wound counter-clockwise seen from outside, so every edge is shared by exactly two
triangles in opposite directions (a closed, consistently oriented mesh).
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError, SurfaceError
from ..fileio import write_bytes_atomic
from .zmap import ZMap

_STL_HEADER = b"nozzlepath Z-map solid".ljust(80, b" ")
#: One triangle of a binary STL: normal, three vertices (float32, little-endian), attribute bytes.
STL_RECORD = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])


def is_binary_stl(data: bytes) -> bool:
    """Whether ``data`` is a binary STL by its length: the 84-byte header and as many records as it counts (the test
    trimesh's reader makes; anything else is read as ASCII)."""
    return len(data) >= 84 and len(data) == 84 + STL_RECORD.itemsize * int.from_bytes(data[80:84], "little")


def read_binary_stl(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (3n, 3) float32 mm, faces (n, 3) int64) of a binary STL (:func:`is_binary_stl`), as trimesh's
    reader gives them (every triangle's own three vertices in file order), without importing trimesh."""
    vertices = np.frombuffer(data, STL_RECORD, offset=84)["vertices"].reshape(-1, 3)
    return vertices, np.arange(vertices.shape[0], dtype=np.int64).reshape(-1, 3)


def zmap_solid_triangles(zmap: ZMap, bottom_mm: float) -> np.ndarray:
    """Triangles of the watertight solid between the Z-map and the plane z = ``bottom_mm``.

    Parameters
    ----------
    zmap : ZMap
        Design surface; x, y of node (i, j) from its origin and spacing.
    bottom_mm : float
        Height of the flat bottom, below every material height.

    Returns
    -------
    (n, 3, 3) float64, mm
        Triangle vertices, counter-clockwise seen from outside.
    """
    z = zmap.z
    bottom = float(bottom_mm)
    if not np.isfinite(bottom) or bottom >= np.nanmin(z):
        raise ParameterError(f"the solid's bottom must be finite and below the lowest height {np.nanmin(z):.6g} mm, "
                             f"got {bottom_mm!r}")
    fin = np.isfinite(z)
    cells = fin[:-1, :-1] & fin[1:, :-1] & fin[:-1, 1:] & fin[1:, 1:]
    if not cells.any():
        raise SurfaceError("the Z-map has no cell with four material corners: no solid to build")
    ny, nx = z.shape
    xs, ys = zmap.x_mm, zmap.y_mm
    ci, cj = np.nonzero(cells)

    def node(i, j, top):
        zz = z[i, j] if top else np.full(i.shape, bottom)
        return np.stack([xs[j], ys[i], zz], axis=-1)

    p00, p10, p11, p01 = ((ci, cj), (ci, cj + 1), (ci + 1, cj + 1), (ci + 1, cj))
    tris = [
        np.stack([node(*p00, True), node(*p10, True), node(*p11, True)], axis=1),
        np.stack([node(*p00, True), node(*p11, True), node(*p01, True)], axis=1),
        np.stack([node(*p00, False), node(*p11, False), node(*p10, False)], axis=1),
        np.stack([node(*p00, False), node(*p01, False), node(*p11, False)], axis=1),
    ]
    padded = np.pad(cells, 1, constant_values=False)
    # Cell edges walked counter-clockwise (seen from above): (start corner, end corner, neighbour cell offset).
    edges = (((0, 0), (0, 1), (-1, 0)), ((0, 1), (1, 1), (0, 1)), ((1, 1), (1, 0), (1, 0)), ((1, 0), (0, 0), (0, -1)))
    for (ai, aj), (bi, bj), (di, dj) in edges:
        open_side = ~padded[1 + ci + di, 1 + cj + dj]
        i0, j0 = ci[open_side], cj[open_side]
        a = (i0 + ai, j0 + aj)
        b = (i0 + bi, j0 + bj)
        tris.append(np.stack([node(*a, False), node(*b, False), node(*b, True)], axis=1))
        tris.append(np.stack([node(*a, False), node(*b, True), node(*a, True)], axis=1))
    return np.concatenate(tris, axis=0)


def stl_bytes(triangles) -> bytes:
    """Binary STL of (n, 3, 3) triangles (mm), with unit normals from the winding; same input, same bytes."""
    tri = np.asarray(triangles, dtype=np.float64)
    if tri.ndim != 3 or tri.shape[1:] != (3, 3):
        raise ParameterError(f"triangles must have shape (n, 3, 3), got {tri.shape}")
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)
    rec = np.zeros(tri.shape[0], dtype=STL_RECORD)
    rec["normal"] = n
    rec["vertices"] = tri
    return _STL_HEADER + np.uint32(tri.shape[0]).tobytes() + rec.tobytes()


def write_zmap_stl(path, zmap: ZMap, *, base_mm: float = 1.0) -> float:
    """Write the Z-map's watertight solid as a binary STL, its bottom ``base_mm`` below the lowest height.

    Returns the bottom's height (mm, in the Z-map's frame): a slicer that drops the part onto its bed
    prints design height z at G-code Z = z - bottom.
    """
    base = float(base_mm)
    if not np.isfinite(base) or base <= 0:
        raise ParameterError(f"base thickness must be finite and > 0 mm, got {base_mm!r}")
    bottom = float(np.nanmin(zmap.z)) - base
    write_bytes_atomic(path, stl_bytes(zmap_solid_triangles(zmap, bottom)))
    return bottom
