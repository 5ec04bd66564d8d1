"""Z-map files: headers and zip directories read before any data, a documented size bound, numeric dtypes and
heights in range only; every refusal a SurfaceError (CLI exit 2) naming the problem."""

import io
import zipfile

import numpy as np
import pytest

from nozzlepath.cli import main
from nozzlepath.errors import SurfaceError
from nozzlepath.surface.zmap import MAX_ABS_HEIGHT_MM, ZMap, load_zmap


def _npy_header(shape, dtype="<f8") -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": dtype, "fortran_order": False, "shape": shape})
    return buf.getvalue()


def test_npy_header_claiming_a_huge_shape_is_refused_before_loading(tmp_path):
    path = tmp_path / "huge.npy"
    path.write_bytes(_npy_header((10**10, 10**5)) + b"\0" * 64)
    with pytest.raises(SurfaceError, match=r"too large .*NOZZLEPATH_MAX_INPUT_MB"):
        load_zmap(path)


def test_limit_is_raised_by_the_environment(tmp_path, monkeypatch):
    path = tmp_path / "z.npy"
    np.save(path, np.zeros((200, 200)))  # 0.31 MiB as float64
    monkeypatch.setenv("NOZZLEPATH_MAX_INPUT_MB", "0.1")
    with pytest.raises(SurfaceError, match="more than the limit of 0.1 MiB"):
        load_zmap(path)
    monkeypatch.setenv("NOZZLEPATH_MAX_INPUT_MB", "1")
    assert load_zmap(path).shape == (200, 200)


def test_truncated_npy(tmp_path):
    path = tmp_path / "t.npy"
    np.save(path, np.zeros((50, 50)))
    path.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(SurfaceError, match="truncated"):
        load_zmap(path)


def test_npz_member_size_taken_from_the_zip_directory(tmp_path):
    # A small file whose member inflates to 800 MB: refused from the directory, nothing decompressed.
    path = tmp_path / "bomb.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        with zf.open("z.npy", "w", force_zip64=True) as member:
            member.write(_npy_header((10000, 10000)))
            block = b"\0" * (1 << 20)
            for _ in range(763):
                member.write(block)
        zf.writestr("spacing.npy", _npy_header(()) + np.float64(0.1).tobytes())
    assert path.stat().st_size < 2 << 20
    with pytest.raises(SurfaceError, match=r"member 'z' .*too large"):
        load_zmap(path)


def test_npz_lying_directory_is_read_no_further_than_it_says(tmp_path):
    good = tmp_path / "good.npz"
    np.savez(good, z=np.zeros((20, 20)), spacing=0.1)
    raw = bytearray(good.read_bytes())
    # Shrink the member's uncompressed size in the central directory: reading stops there, the header check fails.
    cd = raw.rfind(b"PK\x01\x02z.npy"[:4])
    while cd >= 0 and raw[cd + 46:cd + 51] != b"z.npy":
        cd = raw.rfind(b"PK\x01\x02", 0, cd)
    raw[cd + 24:cd + 28] = (200).to_bytes(4, "little")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(bytes(raw))
    with pytest.raises(SurfaceError):
        load_zmap(bad)


def test_truncated_npz(tmp_path):
    path = tmp_path / "t.npz"
    np.savez_compressed(path, z=np.random.default_rng(0).random((100, 100)), spacing=0.1)
    path.write_bytes(path.read_bytes()[:-300])
    with pytest.raises(SurfaceError, match="cannot read surface file"):
        load_zmap(path)


@pytest.mark.parametrize("dtype", ["m8[s]", "M8[s]", "c16", "longdouble", "bool", "U3", "O"])
def test_non_numeric_dtypes_refused(tmp_path, dtype):
    arr = np.ones((4, 4)).astype(dtype) if dtype not in ("U3", "O") else np.full((4, 4), "1", dtype=dtype)
    if np.dtype(dtype) == np.float64:  # a platform whose long double is a double has nothing to refuse
        pytest.skip("long double is float64 here")
    with pytest.raises(SurfaceError, match="integers or floats of at most 64 bits"):
        ZMap(arr)
    if dtype != "O":
        path = tmp_path / "z.npy"
        np.save(path, arr)
        with pytest.raises(SurfaceError, match="integers or floats of at most 64 bits"):
            load_zmap(path)


@pytest.mark.parametrize("dtype", ["i2", "u1", "f2", "f4", "f8", ">f8"])
def test_numeric_dtypes_read(tmp_path, dtype):
    path = tmp_path / "z.npy"
    np.save(path, np.arange(12).reshape(3, 4).astype(dtype))
    assert np.array_equal(load_zmap(path).z, np.arange(12).reshape(3, 4))
    np.save(path, np.asfortranarray(np.arange(12).reshape(3, 4).astype(dtype)))
    assert np.array_equal(load_zmap(path).z, np.arange(12).reshape(3, 4))


def test_heights_out_of_range_refused_naming_the_range():
    z = np.zeros((5, 5))
    z[2, 3] = -1e300
    with pytest.raises(SurfaceError, match=r"within \[-100000, 100000\] mm, got -1e\+300 at row 2, column 3"):
        ZMap(z)
    z[2, 3] = MAX_ABS_HEIGHT_MM
    assert ZMap(z).z[2, 3] == MAX_ABS_HEIGHT_MM


def test_all_minus_1e300_refused_by_plan(tmp_path, capsys):
    path = tmp_path / "z.npy"
    np.save(path, np.full((50, 50), -1e300))
    assert main(["plan", str(path), "-o", str(tmp_path / "g.gcode"), "--quiet"]) == 2
    assert "within [-100000, 100000] mm" in capsys.readouterr().err
    assert not (tmp_path / "g.gcode").exists()


def test_device_as_surface_refused(tmp_path):
    link = tmp_path / "zero.npy"
    link.symlink_to("/dev/zero")
    with pytest.raises(SurfaceError, match="not a regular file"):
        load_zmap(link)
