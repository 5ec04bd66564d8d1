"""The design surface: a Z-map of heights on a square grid, read from .npy/.npz and validated.

Grid convention: row index i = y, column index j = x; node (i, j) sits at
(x0 + j*h, y0 + i*h) mm. NaN marks "no material": neither printed nor an obstacle.
"""

from __future__ import annotations

import math
import os
import zipfile
import zlib
from dataclasses import dataclass, field

import numpy as np

from ..checks import number
from ..errors import SurfaceError, reason
from ..fileio import max_input_bytes, open_input, too_large
from ..limits import POSITION_MM

DEFAULT_SPACING_MM = 0.1
# A nanometre to a metre: outside that a Z-map is a mistake, and areas would overflow or vanish.
MIN_SPACING_MM, MAX_SPACING_MM = 1e-6, 1000.0
#: Heights (mm) outside [-MAX_ABS_HEIGHT_MM, MAX_ABS_HEIGHT_MM] (100 m) are refused: no printer reaches them,
#: and far out the planner's sums lose every digit of the relief.
MAX_ABS_HEIGHT_MM = 1e5
# The small members of an .npz (spacing, origin) are at most this many bytes.
_SMALL_MEMBER_BYTES = 4096


@dataclass(frozen=True)
class ZMap:
    """A validated height map.

    Parameters
    ----------
    z : (ny, nx) float64, mm
        Heights; NaN = no material. Stored read-only.
    spacing_mm : float
        Grid spacing h (mm), > 0.
    origin_mm : (float, float)
        (x0, y0): position of node (0, 0) in mm.
    """

    z: np.ndarray
    spacing_mm: float = DEFAULT_SPACING_MM
    origin_mm: tuple[float, float] = (0.0, 0.0)
    mask: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        z = validate_heights(self.z)
        h = validate_spacing(self.spacing_mm)
        origin = _validate_origin(self.origin_mm)
        z.flags.writeable = False
        mask = np.isfinite(z)
        mask.flags.writeable = False
        object.__setattr__(self, "z", z)
        object.__setattr__(self, "spacing_mm", h)
        object.__setattr__(self, "origin_mm", origin)
        object.__setattr__(self, "mask", mask)

    @property
    def shape(self) -> tuple[int, int]:
        return self.z.shape

    @property
    def x_mm(self) -> np.ndarray:
        """(nx,) x coordinates of the columns, mm."""
        return self.origin_mm[0] + self.spacing_mm * np.arange(self.shape[1])

    @property
    def y_mm(self) -> np.ndarray:
        """(ny,) y coordinates of the rows, mm."""
        return self.origin_mm[1] + self.spacing_mm * np.arange(self.shape[0])

    @property
    def extent_mm(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the grid nodes, mm."""
        x, y = self.x_mm, self.y_mm
        return float(x[0]), float(x[-1]), float(y[0]), float(y[-1])

    @property
    def part_area_mm2(self) -> float:
        """Area of the part: number of material nodes times h^2."""
        return float(self.mask.sum()) * self.spacing_mm**2

    def to_grid(self, x_mm, y_mm):
        """Fractional (row, col) grid coordinates of points (mm)."""
        h = self.spacing_mm
        return (np.asarray(y_mm, float) - self.origin_mm[1]) / h, (np.asarray(x_mm, float) - self.origin_mm[0]) / h


def validate_spacing(spacing_mm, name: str = "spacing_mm") -> float:
    """Grid spacing as a float, or SurfaceError naming ``name`` if it is not within [MIN_SPACING_MM, MAX_SPACING_MM]."""
    return number(name, spacing_mm, low=MIN_SPACING_MM, high=MAX_SPACING_MM, error=SurfaceError)


def _validate_origin(origin) -> tuple[float, float]:
    try:
        x0, y0 = (float(v) for v in np.asarray(origin, dtype=float).ravel())
    except (TypeError, ValueError):
        raise SurfaceError(f"origin must be two numbers (x0, y0) in mm, got {origin!r}") from None
    return tuple(POSITION_MM.check("origin_mm", v, error=SurfaceError) for v in (x0, y0))


def _check_dtype(dtype, where="Z-map") -> None:
    """SurfaceError unless ``dtype`` is a plain integer or a float of at most 64 bits."""
    if not (dtype.kind in "iu" or (dtype.kind == "f" and dtype.itemsize <= 8)):
        raise SurfaceError(f"{where} must hold heights as integers or floats of at most 64 bits "
                           f"(float16/32/64), got dtype {dtype}")


def validate_heights(z) -> np.ndarray:
    """Heights as a fresh C-contiguous float64 array, or SurfaceError naming the problem.

    Accepted: integer or float (up to 64-bit) arrays, 2-D, at least 2 x 2, finite heights within
    +/- :data:`MAX_ABS_HEIGHT_MM` or NaN, not all NaN.
    """
    arr = np.asarray(z)
    _check_dtype(arr.dtype)
    if arr.ndim != 2:
        raise SurfaceError(f"Z-map must be a 2-D array (rows = y, columns = x), got {arr.ndim}-D shape {arr.shape}")
    if arr.shape[0] < 2 or arr.shape[1] < 2:
        raise SurfaceError(f"Z-map must be at least 2 x 2, got {arr.shape[0]} x {arr.shape[1]}")
    arr = np.array(arr, dtype=np.float64, order="C", copy=True)
    if np.isinf(arr).any():
        i, j = np.argwhere(np.isinf(arr))[0]
        raise SurfaceError(f"Z-map holds infinite heights (first at row {i}, column {j}); use NaN for 'no material'")
    if np.isnan(arr).all():
        raise SurfaceError("Z-map is all NaN: there is no material to print")
    with np.errstate(invalid="ignore"):
        out = np.abs(arr) > MAX_ABS_HEIGHT_MM
    if out.any():
        i, j = np.argwhere(out)[0]
        raise SurfaceError(f"Z-map heights must be within [-{MAX_ABS_HEIGHT_MM:g}, {MAX_ABS_HEIGHT_MM:g}] mm, got "
                           f"{arr[i, j]:.6g} at row {i}, column {j} (are the heights in mm?)")
    return arr


def _read_npy(fh, where: str, available: int, limit: int) -> np.ndarray:
    """An array from the .npy stream ``fh`` holding ``available`` bytes, its header checked before any data is read.

    The dtype must be numeric (:func:`_check_dtype`), the data (as float64) at most ``limit`` bytes, and the
    stream must hold all of it.
    """
    start = fh.tell()
    try:
        version = np.lib.format.read_magic(fh)
        reader = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape, fortran, dtype = reader(fh)
    except MemoryError:
        raise
    except Exception as exc:  # numpy's header parser: ValueError, and SyntaxError or TokenError on a NUL byte
        raise SurfaceError(f"cannot read {where}: not a .npy array ({reason(exc)[:200]})") from None
    _check_dtype(dtype, where)
    count = math.prod(shape)
    if count * 8 > limit:
        raise SurfaceError(too_large(f"{where}: the array", f"of shape {shape}", count * 8, limit))
    need = count * dtype.itemsize
    have = available - (fh.tell() - start)
    if need > have:
        raise SurfaceError(f"{where} is truncated: its header says shape {shape} ({need} bytes of data), "
                           f"it holds {max(have, 0)}")
    data = fh.read(need)
    if len(data) < need:
        raise SurfaceError(f"{where} is truncated: {len(data)} of {need} bytes of data")
    return np.frombuffer(data, dtype=dtype).reshape(shape, order="F" if fortran else "C")


def _npz_member(zf, name: str, where: str, limit: int, small=False):
    """Member ``name`` (``name.npy``) of the open .npz ``zf``, or None; sizes from the zip directory first."""
    try:
        info = zf.getinfo(f"{name}.npy")
    except KeyError:
        return None
    bound = _SMALL_MEMBER_BYTES if small else limit + 65536
    if info.file_size > bound:
        if small:
            raise SurfaceError(f"{where}: member {name!r} holds {info.file_size} bytes; a {name} is a number or two")
        raise SurfaceError(too_large(f"{where}: member {name!r}", "", info.file_size, limit))
    with zf.open(info) as fh:
        return _read_npy(fh, f"{where} member {name!r}", info.file_size, limit)


def load_zmap(path, spacing_mm: float | None = None) -> ZMap:
    """Read a Z-map from ``.npy`` (spacing from ``spacing_mm``, default 0.1 mm) or ``.npz``.

    An ``.npz`` holds keys ``z``, ``spacing`` (mm) and optionally ``origin`` (x0, y0 mm);
    a ``spacing_mm`` given here overrides the file's.
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise SurfaceError(f"surface file not found: {path}")
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".npy", ".npz"):
        raise SurfaceError(f"surface file must be .npy or .npz, got {path}")
    limit = max_input_bytes()
    with open_input(path, "surface file", SurfaceError) as fh:
        size = os.fstat(fh.fileno()).st_size
        try:
            if ext == ".npy":
                z = _read_npy(fh, f"surface file {path}", size, limit)
                return ZMap(z, DEFAULT_SPACING_MM if spacing_mm is None else spacing_mm)
            return _load_npz(fh, path, spacing_mm, limit)
        except (OSError, zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError) as exc:
            raise SurfaceError(f"cannot read surface file {path}: {str(exc)[:200]}") from None


def _load_npz(fh, path, spacing_mm, limit) -> ZMap:
    with zipfile.ZipFile(fh) as zf:
        names = [n[:-4] for n in zf.namelist() if n.endswith(".npy")]
        if "z" not in names:
            raise SurfaceError(f"{path}: .npz must hold key 'z' (found {sorted(names)[:20]})")
        if "spacing" not in names and spacing_mm is None:
            raise SurfaceError(f"{path}: .npz must hold key 'spacing' (mm) or pass a spacing")
        z = _npz_member(zf, "z", f"surface file {path}", limit)
        if spacing_mm is None:
            spacing = _npz_member(zf, "spacing", f"surface file {path}", limit, small=True)
            if spacing.size != 1:
                raise SurfaceError(f"{path}: 'spacing' must be one number (mm), got shape {spacing.shape}")
            spacing_mm = spacing.item()
        origin = _npz_member(zf, "origin", f"surface file {path}", limit, small=True)
        return ZMap(z, spacing_mm, (0.0, 0.0) if origin is None else origin)
