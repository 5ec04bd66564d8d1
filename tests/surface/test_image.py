"""Height images -> Z-maps: every bit depth, alpha, colour, float and GeoTIFF, pitch and placement, bad images."""

import struct
import warnings
import zlib

import imageio.v3 as iio
import numpy as np
import pytest
import tifffile
from hypothesis import given, settings
from hypothesis import strategies as st

from nozzlepath import ParameterError, SurfaceError, ZMap, load_surface
from nozzlepath.errors import SurfaceWarning


def png16(path, a, color_type):
    """A PNG written byte by byte (Pillow cannot write 16-bit colour or grey + alpha)."""
    a = np.ascontiguousarray(a, dtype=">u2")
    h, w = a.shape[:2]
    rows = a.reshape(h, -1).view(np.uint8).reshape(h, -1)
    raw = b"".join(b"\x00" + r.tobytes() for r in rows)

    def chunk(tag, payload):
        return struct.pack(">I", len(payload)) + tag + payload + struct.pack(">I", zlib.crc32(tag + payload))

    ihdr = struct.pack(">IIBBBBB", w, h, 16, color_type, 0, 0, 0)
    body = chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + body)


@pytest.fixture
def grey8():
    return np.random.default_rng(1).integers(0, 256, (6, 9), dtype=np.uint8)


def expected(t, base=1.0, height=2.0):
    """Heights of grey levels t in 0..1 with the image's top row at the largest y."""
    return (base + height * t)[::-1]


def test_grey_8_bit_png_defaults(tmp_path, grey8):
    iio.imwrite(tmp_path / "g.png", grey8)
    z = load_surface(tmp_path / "g.png")
    assert z.shape == (6, 9) and z.spacing_mm == 0.1 and z.origin_mm == (0.05, 0.05)
    np.testing.assert_allclose(z.z, expected(grey8 / 255), atol=1e-12)


def test_size_pixel_base_height_invert(tmp_path, grey8):
    iio.imwrite(tmp_path / "g.png", grey8)
    z = load_surface(tmp_path / "g.png", size_mm=(45, 30), height_mm=4, base_mm=1.2, invert=True)
    assert z.spacing_mm == 5.0 and z.origin_mm == (2.5, 2.5)
    np.testing.assert_allclose(z.z, expected(1 - grey8 / 255, 1.2, 4), atol=1e-12)
    z = load_surface(tmp_path / "g.png", pixel_mm=0.25, center=True)
    assert z.spacing_mm == 0.25 and z.origin_mm == (-1.0, -0.625)
    assert load_surface(tmp_path / "g.png", origin_mm=(10, 20)).origin_mm == (10.0, 20.0)
    with pytest.raises(SurfaceError, match=r"--size 45,40 gives 5 x 6.66667 mm pixels .* --size 45,30 or --pixel 5"):
        load_surface(tmp_path / "g.png", size_mm=(45, 40))
    with pytest.raises(ParameterError, match="not both"):
        load_surface(tmp_path / "g.png", size_mm=(45, 30), pixel_mm=5)


def test_grey_16_bit_png(tmp_path):
    g = np.random.default_rng(2).integers(0, 65536, (5, 7), dtype=np.uint16)
    iio.imwrite(tmp_path / "g.png", g)
    z = load_surface(tmp_path / "g.png", height_mm=3)
    np.testing.assert_allclose(z.z, expected(g / 65535, 1.0, 3.0), atol=1e-12)


def test_one_bit_png(tmp_path):
    from PIL import Image

    b = np.array([[0, 255, 0], [255, 255, 0]], np.uint8)
    Image.fromarray(b).convert("1").save(tmp_path / "b.png")
    np.testing.assert_array_equal(load_surface(tmp_path / "b.png").z, expected(b / 255))


def test_colour_is_luminance_with_a_warning(tmp_path):
    rgb = np.random.default_rng(3).integers(0, 256, (4, 5, 3), dtype=np.uint8)
    iio.imwrite(tmp_path / "c.png", rgb)
    with pytest.warns(SurfaceWarning, match="colour image; its luminance"):
        z = load_surface(tmp_path / "c.png")
    y = (0.2125 * rgb[..., 0] + 0.7154 * rgb[..., 1] + 0.0721 * rgb[..., 2]) / 255
    np.testing.assert_allclose(z.z, expected(y), atol=1e-12)
    grey_as_rgb = np.repeat(rgb[..., :1], 3, axis=2)
    iio.imwrite(tmp_path / "g.png", grey_as_rgb)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_allclose(load_surface(tmp_path / "g.png").z, expected(rgb[..., 0] / 255), atol=1e-12)


@pytest.mark.parametrize("channels", [2, 4])
def test_alpha_zero_is_nan(tmp_path, grey8, channels):
    alpha = np.full(grey8.shape, 255, np.uint8)
    alpha[1:3, 2:5] = 0
    alpha[4, 4] = 1  # barely opaque is still material
    img = np.stack([grey8] * (channels - 1) + [alpha], axis=-1)
    iio.imwrite(tmp_path / "a.png", img)
    z = load_surface(tmp_path / "a.png")
    want = expected(grey8 / 255)
    want[::-1][alpha == 0] = np.nan
    np.testing.assert_allclose(z.z, want, atol=1e-12)
    assert np.isnan(z.z).sum() == 6


def test_16_bit_alpha_png_warns_it_is_read_at_8_bits(tmp_path):
    g = np.arange(12, dtype=np.uint16).reshape(3, 4) * 5000
    png16(tmp_path / "la.png", np.stack([g, np.full_like(g, 65535)], axis=-1), 4)
    with pytest.warns(SurfaceWarning, match="read at 8 bits"):
        z = load_surface(tmp_path / "la.png")
    np.testing.assert_allclose(z.z, expected((g >> 8) / 255), atol=1e-12)
    png16(tmp_path / "g.png", g, 0)  # 16-bit grey: all 16 bits
    np.testing.assert_allclose(load_surface(tmp_path / "g.png").z, expected(g / 65535), atol=1e-12)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_integer_tiff_is_grey(tmp_path, dtype):
    g = np.random.default_rng(4).integers(0, np.iinfo(dtype).max, (5, 6), dtype=dtype)
    tifffile.imwrite(tmp_path / "g.tif", g)
    np.testing.assert_allclose(load_surface(tmp_path / "g.tif").z, expected(g / np.iinfo(dtype).max), atol=1e-12)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_float_tiff_holds_heights(tmp_path, dtype):
    v = np.random.default_rng(5).uniform(10, 14, (5, 6)).astype(dtype)
    v[0, 0] = np.nan
    tifffile.imwrite(tmp_path / "h.tiff", v)
    z = load_surface(tmp_path / "h.tiff", base_mm=0.5)
    v64 = v.astype(np.float64)
    np.testing.assert_allclose(z.z, (0.5 + v64 - np.nanmin(v64))[::-1], atol=1e-12)
    assert np.isnan(z.z[-1, 0])
    z = load_surface(tmp_path / "h.tiff", height_mm=2.0, base_mm=0.0, z_scale=3.0)  # stretched, then scaled
    assert np.nanmin(z.z) == pytest.approx(0.0) and np.nanmax(z.z) == pytest.approx(6.0)


def test_geotiff_pixel_size_nodata_and_z_scale(tmp_path):
    dem = np.array([[100, 120, 140], [110, -9999, 150], [105, 125, 160]], np.int16)
    tifffile.imwrite(tmp_path / "dem.tif", dem,
                     extratags=[(33550, 12, 3, (0.5, 0.5, 0.0)), (42113, 2, None, "-9999")])
    z = load_surface(tmp_path / "dem.tif", z_scale=0.1, base_mm=2.0)
    assert z.spacing_mm == 0.5 and z.origin_mm == (0.25, 0.25)
    want = 2.0 + 0.1 * (dem.astype(float) - 100)
    want[1, 1] = np.nan
    np.testing.assert_allclose(z.z, want[::-1], atol=1e-12)
    assert load_surface(tmp_path / "dem.tif", pixel_mm=0.2).spacing_mm == 0.2
    tifffile.imwrite(tmp_path / "geo.tif", dem, extratags=[(33550, 12, 3, (0.00028, 0.00028, 0.0))])
    with pytest.warns(SurfaceWarning, match="probably degrees"):
        assert load_surface(tmp_path / "geo.tif").spacing_mm == 0.00028


@pytest.mark.parametrize("content, match", [
    (b"solid x\nendsolid x\n", "not a PNG image"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00", "cannot read .* as an image"),
])
def test_bad_png(tmp_path, content, match):
    (tmp_path / "x.png").write_bytes(content)
    with pytest.raises(SurfaceError, match=match):
        load_surface(tmp_path / "x.png")


def test_bad_images(tmp_path):
    tifffile.imwrite(tmp_path / "one.tif", np.zeros((1, 5), np.uint8))
    with pytest.raises(SurfaceError, match="at least 2 x 2 pixels"):
        load_surface(tmp_path / "one.tif")
    iio.imwrite(tmp_path / "clear.png", np.zeros((3, 3, 4), np.uint8))
    with pytest.raises(SurfaceError, match="every pixel is transparent"):
        load_surface(tmp_path / "clear.png")
    tifffile.imwrite(tmp_path / "inf.tif", np.array([[1, np.inf], [2, 3]], np.float32))
    with pytest.raises(SurfaceError, match="infinite"):
        load_surface(tmp_path / "inf.tif")
    (tmp_path / "stl.tif").write_bytes(b"solid x\nendsolid x\n")
    with pytest.raises(SurfaceError, match="not a TIFF image"):
        load_surface(tmp_path / "stl.tif")
    huge = b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + b"IHDR" + struct.pack(">IIBBBBB", 10000, 9000, 8, 0, 0, 0, 0)
    (tmp_path / "huge.png").write_bytes(huge + b"\x00" * 4)
    with pytest.raises(SurfaceError, match="10000 x 9000 = 90,000,000 pixels, over the limit of 50,000,000"):
        load_surface(tmp_path / "huge.png")  # refused from the header, before decoding
    iio.imwrite(tmp_path / "g.png", np.zeros((3, 3), np.uint8))
    with pytest.raises(ParameterError, match=r"rotate_x_deg \(--rotate-x\) does not apply .*: it is for meshes"):
        load_surface(tmp_path / "g.png", rotate_x_deg=90)
    with pytest.raises(ParameterError, match=r"spacing_mm \(--spacing\) does not apply"):
        load_surface(tmp_path / "g.png", spacing_mm=0.2)


@settings(max_examples=60, deadline=None)
@given(tiff=st.booleans(), cut=st.integers(8, 400), flip=st.integers(0, 400), byte=st.integers(0, 255))
def test_damaged_images_are_a_surface_error_never_a_crash(tmp_path_factory, tiff, cut, flip, byte):
    folder = tmp_path_factory.mktemp("img")
    g = np.arange(64, dtype=np.uint8).reshape(8, 8)
    path = folder / ("d.tif" if tiff else "d.png")
    tifffile.imwrite(path, g) if tiff else iio.imwrite(path, g)
    data = bytearray(path.read_bytes()[:cut])
    if flip < len(data):
        data[flip] = byte
    path.write_bytes(bytes(data))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SurfaceWarning)
        try:
            z = load_surface(path)
        except SurfaceError:
            return
    assert isinstance(z, ZMap)
