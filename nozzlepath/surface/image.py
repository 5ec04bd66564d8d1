"""Height images (PNG, TIFF, GeoTIFF) as Z-maps: one node per pixel, grey level or stored value as height.

Grey images (8- or 16-bit, 1-bit) map black .. white to ``base_mm`` .. ``base_mm + height_mm`` (``invert``:
white .. black, the lithophane convention). Height images (float TIFF, any GeoTIFF) hold heights: the
lowest pixel goes to ``base_mm`` and the rest keeps its height above it, times ``z_scale`` (or, with
``height_mm``, the range is stretched to it). A transparent pixel (alpha 0) or a GeoTIFF's nodata is NaN;
colour is read as its luminance (Rec. 709, a SurfaceWarning). The image is seen from above: its top row
is the Z-map's last (largest y). Pixel pitch: ``pixel_mm``, or ``size_mm`` for the whole image, or a
GeoTIFF's ModelPixelScale (its units, usually metres, taken as mm: a 1:1000 model), else 0.1 mm. Node
(0, 0) is the centre of the bottom-left pixel, at (pitch/2, pitch/2): the image covers 0 .. W x 0 .. H.
"""

from __future__ import annotations

import io
import os
import warnings
from dataclasses import dataclass

import numpy as np

from ..checks import parse_pair
from ..errors import ParameterError, SurfaceError, SurfaceWarning, reason
from ..fileio import read_input
from ..limits import EXTENT_MM, LENGTH_MM, POSITION_MM, SCALE_FACTOR
from ..memory import IMAGE_BYTES_PER_PIXEL, require_memory
from .mesh import MAX_GRID_NODES, Placement, check_grid_size
from .zmap import DEFAULT_SPACING_MM, ZMap, validate_spacing

IMAGE_SUFFIXES = (".png", ".tif", ".tiff")
LUMA_REC709 = (0.2125, 0.7154, 0.0721)  # as skimage.color.rgb2gray
GEO_DEGREES_BELOW = 0.01  # a GeoTIFF pixel this small is in degrees, not metres (30 m = 0.00028 deg)
SIZE_MATCH_REL = 1e-6  # --size's x and y pitches may differ by this (relative): the grid is square


@dataclass(frozen=True)
class ImageParams:
    """How an image becomes a Z-map (module docstring); lengths in mm.

    ``size_mm`` (W, H of the whole image) and ``pixel_mm`` are exclusive; None = the file's own or 0.1 mm.
    ``height_mm`` None: 2 mm for grey images, the stored heights for height images. ``base_mm``: the
    height of black (or of the lowest pixel). ``z_scale`` multiplies the relief above the base.
    """

    size_mm: tuple[float, float] | None = None
    pixel_mm: float | None = None
    height_mm: float | None = None
    base_mm: float = 1.0
    invert: bool = False
    z_scale: float = 1.0

    def __post_init__(self):
        if self.size_mm is not None and self.pixel_mm is not None:
            raise ParameterError("give the image's size or its pixel pitch, not both")
        if self.size_mm is not None:
            object.__setattr__(self, "size_mm", parse_pair(self.size_mm, "size_mm", low=EXTENT_MM.low, low_open=True,
                                                           high=EXTENT_MM.high))
        if self.pixel_mm is not None:
            object.__setattr__(self, "pixel_mm", validate_spacing(self.pixel_mm, "pixel_mm"))
        if self.height_mm is not None:
            object.__setattr__(self, "height_mm", LENGTH_MM.check("height_mm", self.height_mm))
        object.__setattr__(self, "base_mm", POSITION_MM.check("base_mm", self.base_mm))
        object.__setattr__(self, "z_scale", SCALE_FACTOR.check("z_scale", self.z_scale))
        if not isinstance(self.invert, bool):
            raise ParameterError(f"invert must be True or False, got {self.invert!r}")


@dataclass(frozen=True)
class RawImage:
    """An image as read: values (ny, nx) float64 (grey in 0..1, or heights), NaN where transparent or nodata.

    ``heights``: the values are heights (float TIFF, GeoTIFF), not grey levels; ``pixel_mm``: the file's
    own square pitch (GeoTIFF) or None.
    """

    values: np.ndarray
    heights: bool
    pixel_mm: float | None = None


def _png_depth(data: bytes) -> tuple[int, int]:
    """(bit depth, colour type) from a PNG's IHDR."""
    return data[24], data[25]


def _png_frames(data: bytes) -> int:
    """The frames of a PNG: its acTL chunk's count (an animated PNG), else 1; chunks read up to the first IDAT."""
    at = 8
    while at + 12 <= len(data):
        length, kind = int.from_bytes(data[at:at + 4], "big"), data[at + 4:at + 8]
        if kind == b"acTL" and length >= 8:
            return int.from_bytes(data[at + 8:at + 12], "big")
        if kind == b"IDAT":
            return 1
        at += 12 + length
    return 1


def _check_pixels(ny: int, nx: int, name: str) -> None:
    """SurfaceError before decoding an image whose grid would exceed ``MAX_GRID_NODES``; InputError when reading
    it (:data:`~nozzlepath.memory.IMAGE_BYTES_PER_PIXEL`) would need more than the free memory."""
    if ny * nx > MAX_GRID_NODES:
        raise SurfaceError(f"{name}: {nx} x {ny} = {nx * ny:,} pixels, over the limit of {MAX_GRID_NODES:,} grid "
                           f"nodes; downscale the image")
    require_memory(ny * nx * IMAGE_BYTES_PER_PIXEL, f"reading {name} ({nx} x {ny} pixels)",
                   f"downscale the image (e.g. to {max(2, nx // 2)} x {max(2, ny // 2)} pixels: a quarter)")


def _from_channels(arr: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray | None]:
    """(grey or value array, alpha or None) of an (ny, nx[, c]) image; colour becomes luminance with a warning."""
    if arr.ndim == 2:
        return arr, None
    if arr.ndim != 3 or arr.shape[2] not in (2, 3, 4):
        raise SurfaceError(f"{name}: an image must be grey, grey + alpha, RGB or RGBA, got array shape {arr.shape}")
    c = arr.shape[2]
    alpha = arr[..., c - 1] if c in (2, 4) else None
    colour = arr[..., :3] if c >= 3 else arr[..., :1]
    if colour.shape[2] == 3 and not (np.array_equal(colour[..., 0], colour[..., 1])
                                     and np.array_equal(colour[..., 1], colour[..., 2])):
        warnings.warn(f"{name}: a colour image; its luminance (Rec. 709: 0.2125 R + 0.7154 G + 0.0721 B) is the "
                      f"height", SurfaceWarning, stacklevel=4)
        return colour.astype(np.float64) @ np.array(LUMA_REC709), alpha
    return colour[..., 0], alpha


def _grey_unit(v: np.ndarray, dtype) -> np.ndarray:
    """Grey levels of an unsigned integer (or bool) image scaled to 0 .. 1."""
    if dtype == np.bool_:
        return v.astype(np.float64)
    return v.astype(np.float64) / np.iinfo(dtype).max


def read_image(path) -> RawImage:
    """Read a PNG or TIFF height image (see the module docstring) into a :class:`RawImage`."""
    import imageio.v3 as iio  # soft dependencies: only images need them
    import tifffile

    path = os.fspath(path)
    suffix = os.path.splitext(path)[1].lower()
    data = read_input(path, "image file", SurfaceError)
    pixel_mm, nodata, geo, notes = None, None, False, []
    try:
        if suffix == ".png":
            if not data.startswith(b"\x89PNG\r\n\x1a\n"):
                raise SurfaceError(f"{path} is not a PNG image (no PNG signature)")
            depth, colour_type = _png_depth(data)
            frames = _png_frames(data)
            if frames != 1:
                raise SurfaceError(f"{path}: an animated PNG of {frames} frames; a height image is one frame: save "
                                   f"the frame to use as a plain PNG")
            _check_pixels(int.from_bytes(data[20:24], "big"), int.from_bytes(data[16:20], "big"), path)
            if depth == 16 and colour_type != 0:
                notes.append(f"{path}: a 16-bit colour or grey + alpha PNG is read at 8 bits per channel "
                             f"(Pillow); save 16-bit heights as grey PNG or TIFF")
            arr = iio.imread(data, extension=".png", index=0)
        elif suffix in (".tif", ".tiff"):
            if data[:4] not in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"):
                raise SurfaceError(f"{path} is not a TIFF image (no TIFF signature)")
            with tifffile.TiffFile(io.BytesIO(data)) as tif:
                page = tif.pages[0]
                _check_pixels(page.imagelength, page.imagewidth, path)
                arr = page.asarray()
                scale = page.tags.get("ModelPixelScaleTag")
                nd = page.tags.get("GDAL_NODATA")
                geo = scale is not None or page.tags.get("GeoKeyDirectoryTag") is not None
                if scale is not None:
                    sx, sy = float(scale.value[0]), float(scale.value[1])
                    if not (sx > 0 and abs(sx - sy) <= SIZE_MATCH_REL * sx):
                        raise SurfaceError(f"{path}: GeoTIFF pixels are {sx:g} x {sy:g}, not square; give --pixel")
                    pixel_mm = sx
                    if sx < GEO_DEGREES_BELOW:
                        notes.append(f"{path}: GeoTIFF pixels of {sx:g} units are probably degrees (a geographic "
                                     f"CRS), read as {sx:g} mm; give --pixel or --size")
                if nd is not None:
                    nodata = float(str(nd.value).strip("\x00 "))
        else:
            raise SurfaceError(f"an image file must be {', '.join(IMAGE_SUFFIXES)}, got {path}")
    except (SurfaceError, MemoryError):
        raise
    except Exception as exc:  # the image libraries raise anything on a broken file (a short PNG: IndexError)
        raise SurfaceError(f"cannot read {path} as an image: {reason(exc)}") from None
    for note in notes:  # outside the try: a warning turned into an error stays a warning's error
        warnings.warn(note, SurfaceWarning, stacklevel=2)
    arr = np.asarray(arr)
    grey, alpha = _from_channels(arr, path)
    kind = arr.dtype
    heights = geo or np.issubdtype(kind, np.floating) or np.issubdtype(kind, np.signedinteger)
    if not heights and not (np.issubdtype(kind, np.unsignedinteger) or kind == np.bool_):
        raise SurfaceError(f"{path}: pixels of type {kind} are neither grey levels nor heights")
    values = grey.astype(np.float64) if heights else _grey_unit(grey, kind)
    if nodata is not None:
        values[grey == nodata] = np.nan
    if alpha is not None:
        values[alpha == 0] = np.nan
    if np.isinf(values).any():
        raise SurfaceError(f"{path}: the image holds infinite values; use NaN (or nodata) for 'no material'")
    if not np.isfinite(values).any():
        raise SurfaceError(f"{path}: every pixel is transparent or nodata: no material")
    return RawImage(values, bool(heights), pixel_mm)


def _pitch(raw: RawImage, params: ImageParams, name: str) -> float:
    ny, nx = raw.values.shape
    if params.pixel_mm is not None:
        return params.pixel_mm
    if params.size_mm is not None:
        px, py = params.size_mm[0] / nx, params.size_mm[1] / ny
        if abs(px - py) > SIZE_MATCH_REL * max(px, py):
            raise SurfaceError(f"{name}: --size {params.size_mm[0]:g},{params.size_mm[1]:g} gives {px:.6g} x "
                               f"{py:.6g} mm pixels for a {nx} x {ny} image; the grid is square: use --size "
                               f"{params.size_mm[0]:g},{px * ny:.6g} or --pixel {px:.6g}")
        return validate_spacing(px)
    return raw.pixel_mm if raw.pixel_mm is not None else DEFAULT_SPACING_MM


def image_heights(raw: RawImage, params: ImageParams) -> np.ndarray:
    """(ny, nx) heights (mm) of the image's pixels, rows as in the file (module docstring for the mapping)."""
    v = raw.values
    if raw.heights:
        lo, hi = float(np.nanmin(v)), float(np.nanmax(v))
        relief = (hi - v) if params.invert else (v - lo)
        if params.height_mm is not None:
            relief = relief * (params.height_mm / (hi - lo)) if hi > lo else np.zeros_like(v)
    else:
        t = 1.0 - v if params.invert else v
        relief = t * (2.0 if params.height_mm is None else params.height_mm)
    return params.base_mm + params.z_scale * relief


def image_zmap(raw: RawImage, params: ImageParams | None = None, placement: Placement | None = None, *,
               name="image") -> ZMap:
    """The Z-map of a read image: one node per pixel, the image's top row at the largest y."""
    params, placement = params or ImageParams(), placement or Placement()
    ny, nx = raw.values.shape
    if ny < 2 or nx < 2:
        raise SurfaceError(f"{name}: an image must be at least 2 x 2 pixels, got {nx} x {ny}")
    h = _pitch(raw, params, name)
    check_grid_size(ny, nx, h)
    z = image_heights(raw, params)[::-1]
    if np.isinf(z).any():  # a huge z scale or height overflowed
        raise ParameterError(f"{name}: heights overflow with z scale {params.z_scale:g}")
    own = (0.5 * h, 0.5 * h)
    return ZMap(z, h, placement.origin(own, ((nx - 1) * h, (ny - 1) * h)))


def load_image(path, params: ImageParams | None = None, placement: Placement | None = None) -> ZMap:
    """Read a height image (``IMAGE_SUFFIXES``) and return its Z-map (see the module docstring)."""
    return image_zmap(read_image(path), params, placement, name=os.fspath(path))
