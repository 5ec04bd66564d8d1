"""Meshes (STL, 3MF, OBJ, PLY, OFF) as Z-maps: read (binary STL by numpy, the rest by trimesh) and check, place, take
the exact top envelope.

The Z-map of a mesh holds, at each node, the highest z of the mesh over it (NaN where no triangle lies
over the node): the part's top as seen from above, overhangs below it ignored. Placement, as a slicer
does it: Z up, the lowest vertex on the bed (z = 0) unless ``keep_z``; XY stays the mesh's own, node
(0, 0) at the corner (x_min, y_min) of its bounding box, unless ``origin_mm`` moves that corner or
``center`` puts the box's centre at (0, 0).
"""

from __future__ import annotations

import io
import math
import os
import re
import warnings
import zipfile
from dataclasses import dataclass

import numpy as np

from ..checks import number, xy_pair
from ..errors import InputError, ParameterError, SurfaceError, SurfaceWarning, reason
from ..fileio import MAX_INPUT_ENV, max_input_bytes, read_input
from ..limits import POSITION_MM
from ..memory import GRID_BYTES_PER_NODE, MESH_BYTES_PER_FILE_BYTE, MESH_BYTES_PER_STL_TRIANGLE, require_memory
from .stl import STL_RECORD, is_binary_stl, read_binary_stl
from .zmap import DEFAULT_SPACING_MM, ZMap, validate_spacing

MESH_SUFFIXES = {".stl": "stl", ".3mf": "3mf", ".obj": "obj", ".ply": "ply", ".off": "off"}
# Length units a mesh file may be in, as mm per unit; 3MF names its own (trimesh's spelling included).
UNITS_MM = {"um": 1e-3, "mm": 1.0, "cm": 10.0, "m": 1000.0, "inch": 25.4, "ft": 304.8}
_UNIT_NAMES = {"micron": "um", "millimeter": "mm", "millimeters": "mm", "centimeter": "cm", "meter": "m",
               "inch": "inch", "inches": "inch", "foot": "ft", "feet": "ft"}
MAX_PART_MM = 2000.0  # larger than any printer: a part this big was read in the wrong units
# Largest coordinate a mesh may hold (mm, its units applied): 1000 km, beyond any part in any wrong unit (a 2 m part
# in micrometres is 2e6), small enough that every size, product and cross product nozzlepath forms stays finite.
MAX_COORDINATE_MM = 1e9
# Largest grid a surface may make: 50 M nodes, 400 MB of float64 heights (the C-space needs a few times that).
MAX_GRID_NODES = 50_000_000
# A last node within this many cells beyond the bounding box's far edge is put on it: the rounding of x0 + j*h
# and of a float32 STL's coordinates (about 1e-7 of their size) must not drop the part's edge row or column.
EDGE_SLACK_CELLS = 1e-3

# First bytes of files that are something else, to say what a misnamed file really is.
_MAGIC = ((b"\x89PNG", "a PNG image"), (b"II*\x00", "a TIFF image"), (b"MM\x00*", "a TIFF image"),
          (b"\xff\xd8\xff", "a JPEG image"), (b"\x93NUMPY", "a .npy array"), (b"PK\x03\x04", "a ZIP archive"),
          (b"%PDF", "a PDF document"), (b"ply", "a PLY mesh"), (b"OFF", "an OFF mesh"), (b"GIF8", "a GIF image"))


@dataclass(frozen=True)
class MeshParams:
    """How a mesh becomes a Z-map.

    Parameters
    ----------
    spacing_mm : float
        Grid spacing (mm).
    units : str or None
        Length unit of the file's coordinates (a key of ``UNITS_MM``); None: the file's own (3MF), else mm.
    rotate_x_deg, rotate_y_deg : float
        Rotations about the X axis, then the Y axis (degrees, right-handed), before placement.
    keep_z : bool
        Keep the file's z (default: the lowest vertex on the bed, z = 0).
    """

    spacing_mm: float = DEFAULT_SPACING_MM
    units: str | None = None
    rotate_x_deg: float = 0.0
    rotate_y_deg: float = 0.0
    keep_z: bool = False

    def __post_init__(self):
        object.__setattr__(self, "spacing_mm", validate_spacing(self.spacing_mm))
        if self.units is not None and self.units not in UNITS_MM:
            raise ParameterError(f"units must be one of {', '.join(UNITS_MM)}, got {self.units!r}")
        for name in ("rotate_x_deg", "rotate_y_deg"):
            object.__setattr__(self, name, number(name, getattr(self, name), low=-360.0, high=360.0))
        if not isinstance(self.keep_z, bool):
            raise ParameterError(f"keep_z must be True or False, got {self.keep_z!r}")


@dataclass(frozen=True)
class Placement:
    """Where node (0, 0) goes: ``origin_mm`` (x, y) mm, or the grid's centre at (0, 0) with ``center``."""

    origin_mm: tuple[float, float] | None = None
    center: bool = False

    def __post_init__(self):
        if self.origin_mm is not None:
            object.__setattr__(self, "origin_mm", tuple(POSITION_MM.check("origin_mm", v)
                                                        for v in xy_pair("origin_mm", self.origin_mm)))
        if not isinstance(self.center, bool):
            raise ParameterError(f"center must be True or False, got {self.center!r}")
        if self.center and self.origin_mm is not None:
            raise ParameterError("give an origin or center, not both")

    def origin(self, own_mm, extent_mm) -> tuple[float, float]:
        """Node (0, 0)'s position: the given origin, ``-extent/2`` when centred, else ``own_mm``."""
        if self.origin_mm is not None:
            return self.origin_mm
        if self.center:
            return -0.5 * extent_mm[0], -0.5 * extent_mm[1]
        return float(own_mm[0]), float(own_mm[1])


def check_grid_size(ny: int, nx: int, spacing_mm: float) -> None:
    """SurfaceError when an ny x nx grid exceeds ``MAX_GRID_NODES``, or InputError when making it
    (:data:`~nozzlepath.memory.GRID_BYTES_PER_NODE`) exceeds the free memory; both name a spacing that fits."""
    if ny * nx > MAX_GRID_NODES:
        fit = spacing_mm * math.sqrt(ny * nx / MAX_GRID_NODES)
        raise SurfaceError(f"the grid would be {ny} x {nx} = {ny * nx:,} nodes at {spacing_mm:g} mm, over the "
                           f"limit of {MAX_GRID_NODES:,} ({8 * MAX_GRID_NODES // 10**6} MB of heights); use a "
                           f"spacing of at least {_round_up(fit)} mm")
    require_memory(ny * nx * GRID_BYTES_PER_NODE, f"a {nx} x {ny} grid at {spacing_mm:g} mm",
                   f"use a spacing of at least {_round_up(2 * spacing_mm)} mm (a quarter of the nodes)")


def _round_up(v: float) -> str:
    """``v`` rounded up to 2 significant digits, as text."""
    e = math.floor(math.log10(v)) - 1
    return f"{math.ceil(v / 10**e - 1e-9) * 10**e:.{max(0, -e)}f}"


def _round_down(v: float) -> str:
    e = math.floor(math.log10(v)) - 1
    return f"{math.floor(v / 10**e + 1e-9) * 10**e:.{max(0, -e)}f}"


def _what_it_is(data: bytes) -> str | None:
    for magic, what in _MAGIC:
        if data.startswith(magic):
            return what
    return None


def _check_content(path: str, data: bytes, kind: str) -> None:
    """SurfaceError when the bytes cannot be a ``kind`` file (empty, or another format's signature)."""
    if not data:
        raise SurfaceError(f"{path} is empty (0 bytes): not a mesh")
    other = _what_it_is(data)
    expected = {"3mf": "a ZIP archive", "ply": "a PLY mesh", "off": "an OFF mesh"}.get(kind)
    if kind == "stl":
        n = int.from_bytes(data[80:84], "little") if len(data) >= 84 else -1
        if len(data) == 84 + 50 * n or data.lstrip()[:5].lower() == b"solid":
            return
        raise SurfaceError(f"{path} is not an STL file: neither binary STL (its {len(data)} bytes are not 84 + 50 "
                           f"per triangle) nor ASCII STL (which starts with 'solid')"
                           + (f"; it looks like {other}" if other else ""))
    head = data.lstrip()[:8].split(maxsplit=1)
    if kind == "off" and head and head[0].upper().endswith(b"OFF"):
        return  # OFF, COFF, NOFF, STOFF ...
    if expected is not None and other != expected or expected is None and other is not None:
        article = "an" if kind in ("obj", "off") else "a"
        looks = f": it looks like {other}" if other else ""
        raise SurfaceError(f"{path} is not {article} {kind.upper()} file{looks}")


def _inflated_size(path: str, data: bytes) -> int:
    """The bytes a 3MF's zip members inflate to, from its directory (nothing decompressed): SurfaceError naming
    the file, its largest member and the limit (:func:`~nozzlepath.fileio.max_input_bytes`) when they exceed it,
    read or not (a thumbnail too: the reader inflates every member)."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            members = zf.infolist()
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
        raise SurfaceError(f"cannot read {path} as 3MF: {exc}") from None
    total = sum(m.file_size for m in members)
    limit = max_input_bytes()
    if total > limit:
        big = max(members, key=lambda m: m.file_size)
        raise SurfaceError(f"{path}: its zip members inflate to {total / 2**20:.4g} MiB (the largest, "
                           f"{big.filename[:80]!r}, to {big.file_size / 2**20:.4g} MiB), more than the limit of "
                           f"{limit / 2**20:.4g} MiB on an input; set {MAX_INPUT_ENV} to a larger size in MiB to "
                           "read it")
    return total


def _require_parse_memory(path: str, data: bytes, kind: str) -> None:
    """InputError before parsing a mesh whose reading would need more than the free memory, estimated from its
    triangle count (binary STL) or its bytes (a 3MF's inflated: :data:`~nozzlepath.memory.MESH_BYTES_PER_FILE_BYTE`)."""
    if kind == "stl" and data.lstrip()[:5].lower() != b"solid":
        n = int.from_bytes(data[80:84], "little")
        need, what = n * MESH_BYTES_PER_STL_TRIANGLE, f"reading {path} ({n:,} triangles)"
    else:
        size = _inflated_size(path, data) if kind == "3mf" else len(data)
        key = "stl_ascii" if kind == "stl" else kind
        need, what = size * MESH_BYTES_PER_FILE_BYTE[key], f"reading {path} ({size / 2**20:.4g} MiB of {kind.upper()})"
    require_memory(need, what, "simplify the mesh (fewer triangles) or free memory")


# An OBJ face line whose vertex index (the number before any '/') is 0: OBJ counts from 1 (negative: from the end).
_OBJ_ZERO_INDEX = re.compile(rb"^[ \t]*f[ \t](?:.*[ \t])?[+-]?0+(?:/[^ \t]*)?[ \t]*(?:$|[ \t#])", re.MULTILINE)


def _check_obj_indices(path: str, data: bytes) -> None:
    """SurfaceError naming the line of an OBJ face that uses vertex index 0 (trimesh would drop the face silently)."""
    m = _OBJ_ZERO_INDEX.search(data)
    if m is not None:
        line = data.count(b"\n", 0, m.start()) + 1
        end = data.find(b"\n", m.start())
        text = data[m.start():end if end >= 0 else len(data)].strip().decode("ascii", "replace")[:60]
        raise SurfaceError(f"{path}, line {line}: face {text!r} uses vertex index 0; OBJ numbers vertices from 1 "
                           "(or from the end with negative indices)")


def read_mesh(path, *, units: str | None = None, params: MeshParams | None = None) -> np.ndarray:
    """The triangles of a mesh file, in mm, checked.

    Parameters
    ----------
    path : str or path-like
        ``.stl`` (binary or ASCII), ``.3mf``, ``.obj``, ``.ply`` or ``.off``; a 3MF's build transforms and
        unit are applied.
    units : str or None
        Unit of the file's coordinates (key of ``UNITS_MM``); None: the 3MF's own, else mm.
    params : MeshParams, optional
        How the Z-map will be made: its grid's size and memory (:func:`check_grid_size`) are checked before
        the open-edge count, the first large allocation after parsing.

    Returns
    -------
    (n, 3, 3) float64, mm
        Triangle vertices. Warns (SurfaceWarning) when the mesh has open edges.

    The memory parsing needs is estimated before it (:data:`~nozzlepath.memory.MESH_BYTES_PER_FILE_BYTE`), and a
    3MF's members' inflated sizes are bounded from its zip directory.
    """
    path = os.fspath(path)
    suffix = os.path.splitext(path)[1].lower()
    kind = MESH_SUFFIXES.get(suffix)
    if kind is None:
        raise SurfaceError(f"a mesh file must be {', '.join(MESH_SUFFIXES)}, got {path}")
    data = read_input(path, "mesh file", SurfaceError)
    _check_content(path, data, kind)
    if kind == "obj":
        _check_obj_indices(path, data)
    _require_parse_memory(path, data, kind)
    binary = kind == "stl" and is_binary_stl(data)
    if params is not None and binary:
        # a binary STL's grid from its records as they lie in the file, before they are copied
        with np.errstate(invalid="ignore", over="ignore"):
            check_mesh_grid(np.frombuffer(data, STL_RECORD, offset=84)["vertices"], params, UNITS_MM[units or "mm"])
    file_units = None
    try:
        if binary:  # as trimesh reads it, without importing trimesh (0.27 s of a slice's start-up)
            vertices, faces = read_binary_stl(data)
        elif kind == "stl":  # ASCII: trimesh's STL reader without a Trimesh object (no caches, no hashing)
            import trimesh  # soft dependency: only meshes other than binary STL need it

            loaded = trimesh.exchange.stl.load_stl(io.BytesIO(data))
            vertices, faces = loaded.get("vertices", np.zeros((0, 3))), loaded.get("faces", np.zeros((0, 3)))
        else:
            import trimesh

            scene = trimesh.load_scene(io.BytesIO(data), file_type=kind, process=False)
            mesh = scene.to_mesh()
            vertices, faces = mesh.vertices, mesh.faces
            file_units = _UNIT_NAMES.get(str(scene.metadata.get("units", "")).lower()) if kind == "3mf" else None
    except MemoryError:
        raise
    except Exception as exc:  # trimesh's parsers raise anything on a broken file
        raise SurfaceError(f"cannot read {path} as {kind.upper()}: {reason(exc)}") from None
    vertices, faces = np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)
    if faces.size and (vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3
                       or faces.min() < 0 or faces.max() >= len(vertices)):
        raise SurfaceError(f"{path}: its faces do not index its {len(vertices)} vertices as triangles")
    tri = _triangles(vertices, faces)
    if tri.shape[0] == 0:
        raise SurfaceError(f"{path} holds no triangles: an empty mesh, or not really {kind.upper()}")
    if not np.isfinite(tri).all():
        bad = ~np.isfinite(tri).all(axis=(1, 2))
        raise SurfaceError(f"{path}: {int(bad.sum())} of {len(tri)} triangles have NaN or infinite vertex "
                           f"coordinates (first: triangle {int(np.argmax(bad))})")
    scale = UNITS_MM[units or file_units or "mm"]
    far = float(np.abs(tri).max()) * scale  # before scaling: a product beyond float's range would warn
    if far > MAX_COORDINATE_MM:
        raise SurfaceError(f"{path}: a vertex coordinate of {far:.6g} mm, beyond any part in any unit (every "
                           f"coordinate must be within +/-{MAX_COORDINATE_MM:g} mm)")
    if scale != 1.0:
        tri *= scale
    check_mesh(tri, path, scale, params)
    return tri


def _unit_hint(size_mm: np.ndarray, scale: float) -> str:
    """The ``--units`` that would make a part of this size (read at ``scale`` mm per unit) 1 .. MAX_PART_MM mm."""
    fits = []
    for name, mm in UNITS_MM.items():
        s = size_mm / scale * mm
        if mm != scale and 1.0 <= s.max() <= MAX_PART_MM:
            fits.append(f"--units {name} makes it {s[0]:.4g} x {s[1]:.4g} x {s[2]:.4g} mm")
    return "; ".join(fits) if fits else "no unit makes it printer-sized: is it scaled?"


def _triangles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(n, 3, 3) vertices of the faces; a view when the faces are 0, 1, 2, ... (every STL)."""
    if faces.size == len(vertices) and np.array_equal(faces.ravel(), np.arange(faces.size)):
        return vertices.reshape(-1, 3, 3)
    return vertices[faces]


def _any_area(tri: np.ndarray, chunk: int = 65536, *, seen_from_above: bool = False) -> bool:
    """Whether any triangle has a nonzero cross product of its edges (chunks: usually the first decides);
    ``seen_from_above``: its z component only, an area in plan view (a vertical triangle has none)."""
    for k in range(0, len(tri), chunk):
        t = tri[k:k + chunk]
        c = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        if np.any((c[:, 2] if seen_from_above else c) != 0):
            return True
    return False


def check_mesh(tri: np.ndarray, name: str, scale: float = 1.0, params: MeshParams | None = None) -> None:
    """SurfaceError for all-degenerate or oversized meshes; SurfaceWarning for open edges.

    ``scale``: the mm per file unit the triangles were read at, for the message on an oversized part;
    ``params``: the Z-map's, whose grid is checked (:func:`check_grid_size`) before the open edges are counted.
    """
    if not _any_area(tri):
        raise SurfaceError(f"{name}: all {len(tri)} triangles are degenerate (zero area): no surface")
    lo, hi = _bounds(tri)
    size = hi - lo
    if size.max() > MAX_PART_MM:
        raise SurfaceError(f"{name}: the part measures {size[0]:.6g} x {size[1]:.6g} x {size[2]:.6g} mm, larger "
                           f"than any printer ({MAX_PART_MM:g} mm): the file is probably in other units: "
                           f"{_unit_hint(size, scale)}")
    if params is not None:
        check_mesh_grid(tri, params)
    n_open = open_edge_count(tri)
    if n_open:
        warnings.warn(f"{name}: the mesh has {n_open} open edges (not watertight); its top envelope is still "
                      f"taken where triangles cover the grid", SurfaceWarning, stacklevel=3)


def check_mesh_grid(tri: np.ndarray, params: MeshParams, scale: float = 1.0) -> None:
    """:func:`check_grid_size` of the Z-map grid of the triangles (in file units, ``scale`` mm each: any float
    array, a view of a binary STL's records too) rotated by ``params``. Nothing where there is no triangle, a
    coordinate is not finite or the part is larger than ``MAX_PART_MM``: :func:`read_mesh` and :func:`check_mesh`
    refuse those, naming the units that fit."""
    if len(tri) == 0:
        return
    rlo, rhi = _rotated_bounds(tri, params.rotate_x_deg, params.rotate_y_deg)
    rlo, rhi = rlo * scale, rhi * scale
    if np.isfinite(rlo).all() and np.isfinite(rhi).all() and np.max(rhi - rlo) <= MAX_PART_MM:
        h = params.spacing_mm
        check_grid_size(len(grid_nodes(rlo[1], rhi[1], h)), len(grid_nodes(rlo[0], rhi[0], h)), h)


def open_edge_count(tri: np.ndarray) -> int:
    """Number of edges used by exactly one triangle, vertices matched by their exact coordinates.

    Edges are matched through a 64-bit hash of their end points' coordinate bits (two edges are taken as
    one only on a hash collision, about 1e-7 for 3 M edges: this count feeds a warning, nothing else).
    """
    bits = np.ascontiguousarray(tri + 0.0).view(np.uint64)  # + 0.0: -0.0 and 0.0 are one coordinate
    v = (bits[..., 0] * np.uint64(0x9E3779B97F4A7C15)) ^ (bits[..., 1] * np.uint64(0xC2B2AE3D27D4EB4F)) ^ (
        bits[..., 2] * np.uint64(0x165667B19E3779F9))  # (n, 3) vertex hashes
    a, b = v.ravel(), v[:, [1, 2, 0]].ravel()
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    edges = np.sort(((lo * np.uint64(0xD6E8FEB86659FD93)) ^ hi)[a != b])
    single = np.ones(edges.size, dtype=bool)
    single[1:] &= edges[1:] != edges[:-1]
    single[:-1] &= edges[:-1] != edges[1:]
    return int(single.sum())


def _rotation(rotate_x_deg: float, rotate_y_deg: float) -> np.ndarray:
    """(3, 3) rotation about the X axis, then the Y axis (degrees, right-handed)."""
    ax, ay = math.radians(rotate_x_deg), math.radians(rotate_y_deg)
    rx = np.array([[1, 0, 0], [0, math.cos(ax), -math.sin(ax)], [0, math.sin(ax), math.cos(ax)]])
    ry = np.array([[math.cos(ay), 0, math.sin(ay)], [0, 1, 0], [-math.sin(ay), 0, math.cos(ay)]])
    return ry @ rx


def rotate(tri: np.ndarray, rotate_x_deg: float, rotate_y_deg: float) -> np.ndarray:
    """Triangles rotated about the X axis, then the Y axis (degrees, right-handed); unchanged at 0, 0."""
    if rotate_x_deg == 0 and rotate_y_deg == 0:
        return tri
    return tri @ _rotation(rotate_x_deg, rotate_y_deg).T


def _rotated_bounds(tri: np.ndarray, rotate_x_deg: float, rotate_y_deg: float, chunk: int = 65536):
    """:func:`_bounds` of the rotated triangles, rotated a chunk at a time (no rotated copy of a large mesh)."""
    if rotate_x_deg == 0 and rotate_y_deg == 0:
        return _bounds(tri)
    r = _rotation(rotate_x_deg, rotate_y_deg).T
    parts = [_bounds(tri[k:k + chunk] @ r) for k in range(0, len(tri), chunk)]
    return np.min([p[0] for p in parts], axis=0), np.max([p[1] for p in parts], axis=0)


def grid_nodes(lo: float, hi: float, h: float) -> np.ndarray:
    """Node coordinates lo + j*h covering [lo, hi] (no node beyond it); the last is put on hi within rounding."""
    n = int(math.floor((hi - lo) / h + EDGE_SLACK_CELLS)) + 1
    return np.minimum(lo + h * np.arange(n), hi)


def top_envelope(tri: np.ndarray, xs: np.ndarray, ys: np.ndarray, spacing_mm: float) -> np.ndarray:
    """(ny, nx) highest z of the triangles over the nodes (xs[j], ys[i]); NaN where no closed triangle holds one."""
    from ._envelope import top_envelope_kernel

    z = top_envelope_kernel(np.ascontiguousarray(tri, dtype=np.float64), np.ascontiguousarray(xs),
                            np.ascontiguousarray(ys), float(spacing_mm))
    z[np.isneginf(z)] = np.nan
    return z


def _has_area(z: np.ndarray) -> bool:
    if z.shape[0] < 2 or z.shape[1] < 2:
        return False
    f = np.isfinite(z)
    return bool((f[:-1, :-1] & f[1:, :-1] & f[:-1, 1:] & f[1:, 1:]).any())


def _bounds(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((x, y, z) minimum, maximum) over all vertices, mm."""
    return tri.min(axis=(0, 1)), tri.max(axis=(0, 1))


def _envelope_grid(tri: np.ndarray, lo: np.ndarray, hi: np.ndarray, h: float) -> np.ndarray:
    """The top envelope on the grid anchored at the bounding box's (x_min, y_min) = ``lo[:2]``."""
    xs, ys = grid_nodes(lo[0], hi[0], h), grid_nodes(lo[1], hi[1], h)
    check_grid_size(len(ys), len(xs), h)
    return top_envelope(tri, xs, ys, h)


def _working_spacing(tri: np.ndarray, lo: np.ndarray, hi: np.ndarray, h: float) -> float | None:
    """The largest h / 2^k (k <= 20) at which the top envelope has a cell of material, or None (at once where the
    part is flat in plan view: every triangle vertical, or no extent in x or y)."""
    if np.min(hi[:2] - lo[:2]) <= 0 or not _any_area(tri, seen_from_above=True):
        return None
    for k in range(1, 21):
        s = h / 2**k
        if (math.floor((hi[0] - lo[0]) / s) + 1) * (math.floor((hi[1] - lo[1]) / s) + 1) > MAX_GRID_NODES:
            return None
        try:
            z = _envelope_grid(tri, lo, hi, s)
        except InputError:  # a grid the free memory cannot hold: finer ones give no hint
            return None
        if _has_area(z):
            return s
    return None


def mesh_zmap(tri, params: MeshParams | None = None, placement: Placement | None = None, *,
              name="mesh") -> ZMap:
    """The Z-map of the top envelope of triangles (mm), placed as a slicer would (module docstring).

    Parameters
    ----------
    tri : (n, 3, 3) float, mm
        Triangle vertices, finite.
    params, placement : MeshParams, Placement
        Spacing, rotation, z handling; where node (0, 0) goes.
    name : str
        The mesh's name for messages.
    """
    params, placement = params or MeshParams(), placement or Placement()
    tri = rotate(np.ascontiguousarray(tri, dtype=np.float64), params.rotate_x_deg, params.rotate_y_deg)
    h = params.spacing_mm
    lo, hi = _bounds(tri)
    z = _envelope_grid(tri, lo, hi, h)
    if not _has_area(z):
        size = hi - lo
        s = _working_spacing(tri, lo, hi, h)
        hint = (f"a spacing of {_round_down(s)} mm would work" if s is not None
                else "no finer spacing gives it one (is every triangle vertical?)")
        raise SurfaceError(f"{name}: its top has no area at spacing {h:g} mm (no grid cell with four material "
                           f"corners; the part measures {size[0]:.4g} x {size[1]:.4g} x {size[2]:.4g} mm): {hint}; "
                           f"a file in inches or metres needs --units inch or --units m")
    if not params.keep_z:
        z -= lo[2]
    return ZMap(z, h, placement.origin(lo[:2], hi[:2] - lo[:2]))


def load_mesh(path, params: MeshParams | None = None, placement: Placement | None = None) -> ZMap:
    """Read a mesh file (``MESH_SUFFIXES``) and return the Z-map of its top envelope (see :func:`mesh_zmap`)."""
    params = params or MeshParams()
    tri = read_mesh(path, units=params.units, params=params)
    return mesh_zmap(tri, params, placement, name=os.fspath(path))


def footprint_rings(tri, params: MeshParams, zmap: ZMap) -> list[np.ndarray]:
    """The outline of the mesh seen from above, in the Z-map's frame: (n, 2) XY rings (mm), exterior and holes."""
    import trimesh
    from trimesh.path.polygons import projected

    tri = rotate(np.asarray(tri, dtype=np.float64), params.rotate_x_deg, params.rotate_y_deg)
    mesh = trimesh.Trimesh(tri.reshape(-1, 3), np.arange(tri.shape[0] * 3).reshape(-1, 3), process=True)
    poly = projected(mesh, normal=(0.0, 0.0, 1.0))
    if poly is None:
        return []
    shift = np.asarray(zmap.origin_mm) - _bounds(tri)[0][:2]
    polys = getattr(poly, "geoms", [poly])
    return [np.asarray(r.coords)[:, :2] + shift for p in polys for r in (p.exterior, *p.interiors)]
