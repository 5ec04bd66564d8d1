"""The design surface: a Z-map of heights on a square grid, read from .npy/.npz and validated.

Grid convention: row index i = y, column index j = x; node (i, j) sits at
(x0 + j*h, y0 + i*h) mm. NaN marks "no material": neither printed nor an obstacle.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from ..checks import number
from ..errors import SurfaceError

DEFAULT_SPACING_MM = 0.1
# A nanometre to a metre: outside that a Z-map is a mistake, and areas would overflow or vanish.
MIN_SPACING_MM, MAX_SPACING_MM = 1e-6, 1000.0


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


def validate_spacing(spacing_mm) -> float:
    """Grid spacing as a float, or SurfaceError if it is not within [MIN_SPACING_MM, MAX_SPACING_MM]."""
    return number("grid spacing (mm)", spacing_mm, low=MIN_SPACING_MM, high=MAX_SPACING_MM, error=SurfaceError)


def _validate_origin(origin) -> tuple[float, float]:
    try:
        x0, y0 = (float(v) for v in np.asarray(origin, dtype=float).ravel())
    except (TypeError, ValueError):
        raise SurfaceError(f"origin must be two numbers (x0, y0) in mm, got {origin!r}") from None
    if not (math.isfinite(x0) and math.isfinite(y0)):
        raise SurfaceError(f"origin must be finite, got {origin!r}")
    return x0, y0


def validate_heights(z) -> np.ndarray:
    """Heights as a fresh C-contiguous float64 array, or SurfaceError naming the problem."""
    arr = np.asarray(z)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise SurfaceError(f"Z-map must hold numbers, got dtype {arr.dtype}")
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
    return arr


def load_zmap(path, spacing_mm: float | None = None) -> ZMap:
    """Read a Z-map from ``.npy`` (spacing from ``spacing_mm``, default 0.1 mm) or ``.npz``.

    An ``.npz`` holds keys ``z``, ``spacing`` (mm) and optionally ``origin`` (x0, y0 mm);
    a ``spacing_mm`` given here overrides the file's.
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise SurfaceError(f"surface file not found: {path}")
    ext = os.path.splitext(path)[1].lower()
    try:
        if ext == ".npy":
            z = np.load(path, allow_pickle=False)
            return ZMap(z, DEFAULT_SPACING_MM if spacing_mm is None else spacing_mm)
        if ext == ".npz":
            with np.load(path, allow_pickle=False) as data:
                if "z" not in data:
                    raise SurfaceError(f"{path}: .npz must hold key 'z' (found {sorted(data.files)})")
                if "spacing" not in data and spacing_mm is None:
                    raise SurfaceError(f"{path}: .npz must hold key 'spacing' (mm) or pass a spacing")
                h = spacing_mm if spacing_mm is not None else np.asarray(data["spacing"]).item()
                origin = data["origin"] if "origin" in data else (0.0, 0.0)
                return ZMap(data["z"], h, origin)
    except SurfaceError:
        raise
    except (OSError, ValueError, EOFError) as exc:
        raise SurfaceError(f"cannot read surface file {path}: {exc}") from None
    raise SurfaceError(f"surface file must be .npy or .npz, got {path}")
