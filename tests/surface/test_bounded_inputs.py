"""Sizes bounded before the work: a mesh's parse memory (from its triangle count or bytes), a 3MF's inflated
members (read or not), the grid's nodes and memory before the open-edge count, an animated PNG's frames, a
height image's pixels; and a library's empty exception still makes a message. No test writes a large file: the
limits are lowered (``NOZZLEPATH_MAX_INPUT_MB``, the free memory) instead."""

from __future__ import annotations

import io
import os
import zipfile

import numpy as np
import pytest
from PIL import Image

import nozzlepath.memory
import nozzlepath.surface.mesh
from nozzlepath.cli import main
from nozzlepath.errors import InputError, SurfaceError
from nozzlepath.memory import MESH_BYTES_PER_FILE_BYTE, MESH_BYTES_PER_STL_TRIANGLE
from nozzlepath.surface.load import load_surface
from nozzlepath.surface.mesh import read_mesh
from nozzlepath.surface.stl import stl_bytes

_MODEL = """<?xml version="1.0" encoding="UTF-8"?>
<model unit="millimeter" xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">
<resources><object id="1" type="model"><mesh><vertices>
<vertex x="0" y="0" z="0"/><vertex x="10" y="0" z="0"/><vertex x="0" y="10" z="0"/><vertex x="0" y="0" z="10"/>
</vertices><triangles><triangle v1="0" v2="2" v3="1"/><triangle v1="0" v2="1" v3="3"/>
<triangle v1="1" v2="2" v3="3"/><triangle v1="0" v2="3" v3="2"/></triangles></mesh></object></resources>
<build><item objectid="1"/></build></model>"""
_TYPES = ('<?xml version="1.0" encoding="UTF-8"?><Types xmlns="http://schemas.openxmlformats.org/package/2006/'
          'content-types"><Default Extension="rels" ContentType="application/vnd.openxmlformats-package.'
          'relationships+xml"/><Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-'
          '3dmodel+xml"/></Types>')
_RELS = ('<?xml version="1.0" encoding="UTF-8"?><Relationships xmlns="http://schemas.openxmlformats.org/package/2006/'
         'relationships"><Relationship Target="/3D/3dmodel.model" Id="rel0" Type="http://schemas.microsoft.com/'
         '3dmanufacturing/2013/01/3dmodel"/></Relationships>')


def three_mf(path, padding_member=None, padding_mib=0):
    """A tetrahedron 3MF; ``padding_member`` (e.g. a thumbnail) inflates to ``padding_mib`` MiB of zeros."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("[Content_Types].xml", _TYPES)
        zf.writestr("_rels/.rels", _RELS)
        if padding_member == "3D/3dmodel.model":  # the model itself: whitespace inside the XML
            with zf.open(padding_member, "w") as fh:
                fh.write(_MODEL.replace("</model>", "").encode())
                fh.write(b" " * (padding_mib << 20))
                fh.write(b"</model>")
        else:
            zf.writestr("3D/3dmodel.model", _MODEL)
            if padding_member:
                zf.writestr(padding_member, b"\0" * (padding_mib << 20))
    return path


def tetra_stl(path, copies=1):
    t = np.array([[[0, 0, 0], [0, 10, 0], [10, 0, 0]], [[0, 0, 0], [10, 0, 0], [0, 0, 10]],
                  [[10, 0, 0], [0, 10, 0], [0, 0, 10]], [[0, 0, 0], [0, 0, 10], [0, 10, 0]]], float)
    path.write_bytes(stl_bytes(np.concatenate([t] * copies)))
    return path


@pytest.mark.parametrize("member", ["3D/3dmodel.model", "Metadata/thumbnail.png"])
def test_a_3mf_whose_members_inflate_beyond_the_limit_is_refused_from_its_directory(tmp_path, monkeypatch, member):
    path = three_mf(tmp_path / "bomb.3mf", member, 3)
    assert path.stat().st_size < 100_000
    monkeypatch.setenv("NOZZLEPATH_MAX_INPUT_MB", "2")

    def never(*args, **kwargs):
        raise AssertionError("the 3MF was parsed before its sizes were checked")

    import trimesh

    monkeypatch.setattr(trimesh, "load_scene", never)
    with pytest.raises(SurfaceError, match=rf"bomb.3mf: its zip members inflate to 3[.0-9]* MiB \(the largest, "
                                           rf"'{member}', to 3[.0-9]* MiB\), more than the limit of 2 MiB .*"
                                           "NOZZLEPATH_MAX_INPUT_MB"):
        read_mesh(path)


def test_a_3mf_within_the_limit_is_read(tmp_path, monkeypatch):
    path = three_mf(tmp_path / "ok.3mf", "Metadata/thumbnail.png", 1)
    monkeypatch.setenv("NOZZLEPATH_MAX_INPUT_MB", "2")
    assert read_mesh(path).shape == (4, 3, 3)


def test_a_3mf_whose_directory_lies_about_a_size_is_refused(tmp_path):
    good = three_mf(tmp_path / "good.3mf").read_bytes()
    # The model's uncompressed size in the central directory shrunk: zipfile reads no further and the CRC fails.
    raw = bytearray(good)
    cd = raw.find(b"PK\x01\x02")
    while raw[cd + 46:cd + 46 + 16] != b"3D/3dmodel.model":
        cd = raw.find(b"PK\x01\x02", cd + 4)
    raw[cd + 24:cd + 28] = (100).to_bytes(4, "little")
    bad = tmp_path / "bad.3mf"
    bad.write_bytes(bytes(raw))
    with pytest.raises(SurfaceError, match="bad.3mf"):
        read_mesh(bad)


@pytest.mark.parametrize("kind", ["binary", "ascii"])
def test_a_mesh_larger_than_the_free_memory_is_refused_before_parsing(tmp_path, monkeypatch, kind):
    path = tetra_stl(tmp_path / "m.stl", copies=250)  # 1000 triangles
    if kind == "ascii":
        import trimesh

        mesh = trimesh.Trimesh(read_mesh(path).reshape(-1, 3), np.arange(3000).reshape(-1, 3), process=False)
        path.write_bytes(trimesh.exchange.stl.export_stl_ascii(mesh).encode())
        need = path.stat().st_size * MESH_BYTES_PER_FILE_BYTE["stl_ascii"]
    else:
        need = 1000 * MESH_BYTES_PER_STL_TRIANGLE
    import trimesh

    def never(*args, **kwargs):
        raise AssertionError("parsed before the memory check")

    monkeypatch.setattr(nozzlepath.memory, "free_memory_bytes", lambda: need - 1)
    monkeypatch.setattr(trimesh.exchange.stl, "load_stl", never)
    with pytest.raises(InputError, match=r"reading .*m.stl .*needs about .* GiB, more than .* this machine has free"):
        read_mesh(path)
    monkeypatch.undo()
    monkeypatch.setattr(nozzlepath.memory, "free_memory_bytes", lambda: need + 10**7)
    assert read_mesh(path).shape == (1000, 3, 3)


@pytest.mark.parametrize("spacing, words", [("0.001", "over the limit of 50,000,000"),
                                            ("0.01", "needs about")])
def test_the_grid_is_checked_before_the_open_edge_count(tmp_path, monkeypatch, capsys, spacing, words):
    path = tetra_stl(tmp_path / "t.stl")

    def never(*args, **kwargs):
        raise AssertionError("the open edges were counted before the grid was checked")

    monkeypatch.setattr(nozzlepath.surface.mesh, "open_edge_count", never)
    # 1001 x 1001 nodes at 0.01 mm: refused by the free memory, set a byte short of the grid's estimate
    monkeypatch.setattr(nozzlepath.memory, "free_memory_bytes",
                        lambda: 1001 * 1001 * nozzlepath.memory.GRID_BYTES_PER_NODE - 1)
    assert main(["zmap", str(path), "--spacing", spacing, "-o", str(tmp_path / "o.npz")]) == 2
    err = capsys.readouterr().err
    assert words in err and "spacing of at least" in err and "Traceback" not in err, err
    assert not (tmp_path / "o.npz").exists()


def test_the_grid_of_a_rotated_mesh_is_its_rotated_box(tmp_path, monkeypatch):
    path = tetra_stl(tmp_path / "t.stl")
    # Rotated 90 degrees about X the 10 mm tetrahedron still spans 10 x 10 mm: 101 x 101 nodes at 0.1 mm.
    monkeypatch.setattr(nozzlepath.memory, "free_memory_bytes", lambda: 101 * 101 * 32 + 10**6)
    assert load_surface(path, rotate_x_deg=90.0).shape == (101, 101)
    monkeypatch.setattr(nozzlepath.memory, "free_memory_bytes", lambda: 101 * 101 * 32 - 1)
    with pytest.raises(InputError, match="a 101 x 101 grid at 0.1 mm needs about"):
        load_surface(path, rotate_x_deg=90.0)


def _apng(path, frames, size=64):
    images = [Image.new("L", (size, size), 10 * k) for k in range(frames)]
    images[0].save(path, save_all=True, append_images=images[1:])
    return path


def test_an_animated_png_is_refused_from_its_header(tmp_path, monkeypatch):
    path = _apng(tmp_path / "anim.png", 30)
    import imageio.v3 as iio

    def never(*args, **kwargs):
        raise AssertionError("the frames were decoded")

    monkeypatch.setattr(iio, "imread", never)
    with pytest.raises(SurfaceError, match="anim.png: an animated PNG of 30 frames"):
        load_surface(path)


def test_a_png_of_one_frame_is_read(tmp_path):
    assert load_surface(_apng(tmp_path / "one.png", 1)).shape == (64, 64)


def test_an_image_larger_than_the_free_memory_is_refused_before_decoding(tmp_path, monkeypatch, capsys):
    path = tmp_path / "g.png"
    Image.new("L", (300, 200), 7).save(path)
    monkeypatch.setattr(nozzlepath.memory, "free_memory_bytes",
                        lambda: 300 * 200 * nozzlepath.memory.IMAGE_BYTES_PER_PIXEL - 1)
    assert main(["zmap", str(path), "-o", str(tmp_path / "o.npz")]) == 2
    err = capsys.readouterr().err
    assert "reading " in err and "g.png (300 x 200 pixels) needs about" in err and "150 x 100" in err, err


def test_an_exception_without_a_message_still_names_what_failed(tmp_path, monkeypatch):
    path = tmp_path / "g.png"
    Image.new("L", (30, 20), 7).save(path)
    import imageio.v3 as iio

    def silent(*args, **kwargs):
        raise IndexError

    monkeypatch.setattr(iio, "imread", silent)
    with pytest.raises(SurfaceError, match=r"cannot read .*g.png as an image: IndexError$"):
        load_surface(path)


def test_memory_error_while_decoding_is_the_clis_out_of_memory_message(tmp_path, monkeypatch, capsys):
    path = tmp_path / "g.png"
    Image.new("L", (30, 20), 7).save(path)
    import imageio.v3 as iio

    def exhausted(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(iio, "imread", exhausted)
    assert main(["zmap", str(path), "-o", str(tmp_path / "o.npz")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("nozzlepath: error: out of memory") and "Traceback" not in err
    assert sorted(os.listdir(tmp_path)) == ["g.png"]


def test_the_address_space_limit_counts_as_free_memory(monkeypatch):
    import resource

    monkeypatch.setattr(nozzlepath.memory, "free_memory_bytes", lambda: None)
    monkeypatch.setattr(resource, "getrlimit", lambda which: (10**6, 10**6))
    assert nozzlepath.memory.address_space_left_bytes() == 0  # this process maps more than 1 MB already
    with pytest.raises(InputError, match=r"left under this process's address-space limit \(ulimit -v\); try less"):
        nozzlepath.memory.require_memory(1, "one byte", "try less")
    monkeypatch.setattr(resource, "getrlimit", lambda which: (resource.RLIM_INFINITY,) * 2)
    assert nozzlepath.memory.address_space_left_bytes() is None


@pytest.mark.parametrize("units", [None, "m"])
def test_a_mesh_with_a_coordinate_beyond_any_part_is_refused_without_a_warning(tmp_path, units):
    path = tmp_path / "far.obj"
    path.write_bytes(b"v 1e308 0 0\nv 0 4 0\nv 4 0 0\nv 0 0 4\nf 1 2 3\nf 2 3 4\n")
    with pytest.raises(SurfaceError, match=r"far.obj: a vertex coordinate of 1e\+308 mm|far.obj: a vertex coordinate "
                                           r"of inf mm"):
        read_mesh(path, units=units)
    path.write_bytes(b"v 1e6 0 0\nv 0 4 0\nv 4 0 0\nv 0 0 4\nf 1 2 3\nf 2 3 4\n")  # 1 km: a unit slip, its hint
    with pytest.raises(SurfaceError, match="larger than any printer"):
        read_mesh(path)


def test_a_npy_header_with_a_nul_byte_is_a_surface_error(tmp_path):
    buf = io.BytesIO()
    np.save(buf, np.ones((4, 4)))
    raw = bytearray(buf.getvalue())
    raw[raw.index(b"{")] = 0  # a NUL for the header's brace: numpy's parser raises SyntaxError (TokenError)
    path = tmp_path / "nul.npy"
    path.write_bytes(bytes(raw))
    with pytest.raises(SurfaceError, match=r"cannot read .*nul.npy: not a .npy array"):
        load_surface(path)


def _counting_envelopes(monkeypatch):
    calls = []
    real = nozzlepath.surface.mesh.top_envelope

    def counted(tri, xs, ys, spacing_mm):
        calls.append(len(xs) * len(ys))
        return real(tri, xs, ys, spacing_mm)

    monkeypatch.setattr(nozzlepath.surface.mesh, "top_envelope", counted)
    return calls


@pytest.mark.filterwarnings("ignore::nozzlepath.errors.SurfaceWarning")  # open edges
def test_a_vertical_mesh_is_refused_without_searching_finer_grids(tmp_path, monkeypatch):
    # Two vertical triangles (a 10 x 10 mm wall in the XZ plane): 50 s of finer and finer envelopes before.
    wall = np.array([[[0, 0, 0], [10, 0, 0], [10, 0, 10]], [[0, 0, 0], [10, 0, 10], [0, 0, 10]]], float)
    path = tmp_path / "wall.stl"
    path.write_bytes(stl_bytes(wall))
    calls = _counting_envelopes(monkeypatch)
    with pytest.raises(SurfaceError, match="no finer spacing gives it one"):
        load_surface(path)
    assert calls == [101]  # the one grid asked for, 101 x 1 nodes


@pytest.mark.filterwarnings("ignore::nozzlepath.errors.SurfaceWarning")
def test_the_finer_spacing_hint_stops_at_the_free_memory(tmp_path, monkeypatch):
    # A sliver 1e-4 mm wide: a finer grid would have area, but none of them fits the free memory set here.
    sliver = np.array([[[0, 0, 1], [10, 0, 1], [10, 1e-4, 1]]], float)
    path = tmp_path / "sliver.stl"
    path.write_bytes(stl_bytes(sliver))
    with pytest.raises(SurfaceError, match="would work"):
        load_surface(path)
    calls = _counting_envelopes(monkeypatch)
    monkeypatch.setattr(nozzlepath.memory, "free_memory_bytes",
                        lambda: 201 * 1 * nozzlepath.memory.GRID_BYTES_PER_NODE + 1)
    with pytest.raises(SurfaceError, match="no finer spacing gives it one"):
        load_surface(path, spacing_mm=0.1)
    assert calls == [101, 201]


@pytest.mark.parametrize("rotate", [0.0, 90.0])
def test_a_binary_stl_grid_is_checked_from_its_records_before_parsing(tmp_path, monkeypatch, capsys, rotate):
    import trimesh

    path = tetra_stl(tmp_path / "t.stl")

    def never(*args, **kwargs):
        raise AssertionError("parsed before the grid was checked")

    monkeypatch.setattr(trimesh.exchange.stl, "load_stl", never)
    monkeypatch.setattr(nozzlepath.surface.mesh, "read_binary_stl", never)  # binary STL: read without trimesh
    argv = ["zmap", str(path), "--spacing", "0.001", "--rotate-x", str(rotate), "-o", str(tmp_path / "o.npz")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "the grid would be 10001 x 10001 = 100,020,001 nodes at 0.001 mm" in err, err
    # In micrometres the part is 0.01 mm wide: 11 x 11 nodes pass the check and the reader runs (here: refuses)
    assert main(argv[:4] + ["--units", "um"] + argv[4:]) == 2
    assert "parsed before the grid was checked" in capsys.readouterr().err
