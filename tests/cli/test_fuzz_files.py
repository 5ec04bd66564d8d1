"""Fuzz every input format with hostile files (hypothesis), in-process, under an address-space limit.

Each case mutates a valid seed file of one format (STL binary and ASCII, OBJ, PLY, 3MF, PNG, TIFF, .npy, .npz,
G-code, printer TOML): truncation, overwritten bytes, a header's count or size replaced by any 32-bit number, a
number of the text replaced by a hostile one (NaN, 1e308, 400 digits ...). The contract (README, Conventions):
the call exits 0, or 2 with a message on stderr that names the file, no traceback, a short message and no
output file; and it stays within 1 GiB more address space than the process maps (RLIMIT_AS, lowered around
each call and put back): a file that needs more is refused by an estimate, naming it, before the work.
"""

from __future__ import annotations

import contextlib
import io
import os
import resource
import struct
import tempfile
import zipfile

import numpy as np
import pytest
import tifffile
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from nozzlepath.cli import main
from nozzlepath.surface.stl import stl_bytes

HOSTILE_NUMBERS = ["nan", "-nan", "inf", "-inf", "1e308", "-1e308", "1e-308", "5e-324", "0", "-0", "-1", "1e400",
                   "1" * 400, "0x10", "", "1e7", "-1e7", "4294967295", "99999999999999999999"]
ROOM_BYTES = 1 << 30
FILES = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

_TETRA = np.array([[[0, 0, 0], [0, 4, 0], [4, 0, 0]], [[0, 0, 0], [4, 0, 0], [0, 0, 4]],
                   [[4, 0, 0], [0, 4, 0], [0, 0, 4]], [[0, 0, 0], [0, 0, 4], [0, 4, 0]]], float)


def _ascii_stl() -> bytes:
    lines = ["solid t"]
    for t in _TETRA:
        lines += ["facet normal 0 0 0", "outer loop", *(f"vertex {x:g} {y:g} {z:g}" for x, y, z in t), "endloop",
                  "endfacet"]
    return ("\n".join(lines + ["endsolid t"]) + "\n").encode()


def _obj() -> bytes:
    v = "".join(f"v {x:g} {y:g} {z:g}\n" for x, y, z in _TETRA.reshape(-1, 3))
    return (v + "".join(f"f {3 * k + 1} {3 * k + 2} {3 * k + 3}\n" for k in range(4))).encode()


def _ply() -> bytes:
    v = "".join(f"{x:g} {y:g} {z:g}\n" for x, y, z in _TETRA.reshape(-1, 3))
    return (f"ply\nformat ascii 1.0\nelement vertex 12\nproperty float x\nproperty float y\nproperty float z\n"
            f"element face 4\nproperty list uchar int vertex_indices\nend_header\n{v}"
            + "".join(f"3 {3 * k} {3 * k + 1} {3 * k + 2}\n" for k in range(4))).encode()


def _model_xml() -> bytes:
    v = "".join(f'<vertex x="{x:g}" y="{y:g}" z="{z:g}"/>' for x, y, z in _TETRA.reshape(-1, 3))
    t = "".join(f'<triangle v1="{3 * k}" v2="{3 * k + 1}" v3="{3 * k + 2}"/>' for k in range(4))
    return ('<?xml version="1.0" encoding="UTF-8"?><model unit="millimeter" xmlns="http://schemas.microsoft.com/'
            f'3dmanufacturing/core/2015/02"><resources><object id="1" type="model"><mesh><vertices>{v}</vertices>'
            f'<triangles>{t}</triangles></mesh></object></resources><build><item objectid="1"/></build></model>'
            ).encode()


def _zip(members: dict) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return buf.getvalue()


def _three_mf(model: bytes) -> bytes:
    types = ('<?xml version="1.0" encoding="UTF-8"?><Types xmlns="http://schemas.openxmlformats.org/package/2006/'
             'content-types"><Default Extension="rels" ContentType="application/vnd.openxmlformats-package.'
             'relationships+xml"/><Default Extension="model" ContentType="application/vnd.ms-package.'
             '3dmanufacturing-3dmodel+xml"/></Types>')
    rels = ('<?xml version="1.0" encoding="UTF-8"?><Relationships xmlns="http://schemas.openxmlformats.org/package/'
            '2006/relationships"><Relationship Target="/3D/3dmodel.model" Id="rel0" Type="http://schemas.microsoft.'
            'com/3dmanufacturing/2013/01/3dmodel"/></Relationships>')
    return _zip({"[Content_Types].xml": types, "_rels/.rels": rels, "3D/3dmodel.model": model})


def _png() -> bytes:
    buf = io.BytesIO()
    Image.fromarray((np.arange(48).reshape(6, 8) * 5).astype(np.uint8)).save(buf, format="png")
    return buf.getvalue()


def _tiff() -> bytes:
    buf = io.BytesIO()
    tifffile.imwrite(buf, np.linspace(0, 3, 48, dtype=np.float32).reshape(6, 8))
    return buf.getvalue()


def _npy(array) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array)
    return buf.getvalue()


_SURFACE = 1.0 + np.linspace(0, 1, 64).reshape(8, 8)
GCODE = b"G21\nG90\nM82\nG92 E0\nG1 X0.5 Y0.5 Z2.2 F1200\nG1 X3 Y3 E0.4\nG1 X3.5 Y0.5 E0.8 ;WIDTH:0.45\n"
PROFILE = (b'name = "p"\nflavour = "marlin2"\nbed_size_mm = [200.0, 200.0]\nmax_z_mm = 50.0\nretract_mm = 0.8\n'
           b'z_hop_mm = 0.4\naccel_mm_s2 = 1000.0\nstart_gcode = "G28\\nG1 Z5 F600\\n"\n')

# suffix -> (seed bytes, offsets of header integers a mutation may replace: (offset, struct format))
SEEDS = {
    ".stl": (stl_bytes(_TETRA), [(80, "<I")]),
    "ascii.stl": (_ascii_stl(), []),
    ".obj": (_obj(), []),
    ".ply": (_ply(), []),
    ".3mf": (_three_mf(_model_xml()), []),
    ".png": (_png(), [(16, ">I"), (20, ">I")]),
    ".tif": (_tiff(), []),
    ".npy": (_npy(_SURFACE), []),
    ".npz": (_zip({"z.npy": _npy(_SURFACE), "spacing.npy": _npy(np.float64(0.5))}), []),
    ".gcode": (GCODE, []),
    ".toml": (PROFILE, []),
}
TEXT = {"ascii.stl", ".obj", ".ply", ".gcode", ".toml"}


@st.composite
def hostile(draw, suffix):
    """A mutation of the seed file of ``suffix``."""
    data, ints = SEEDS[suffix]
    data = bytearray(data)
    kinds = ["truncate", "overwrite", "number"] + (["header"] if ints else [])
    kind = draw(st.sampled_from(kinds))
    if kind == "truncate":
        return bytes(data[:draw(st.integers(0, len(data) - 1))])
    if kind == "overwrite":
        for _ in range(draw(st.integers(1, 8))):
            data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
        return bytes(data)
    if kind == "header":
        offset, fmt = draw(st.sampled_from(ints))
        data[offset:offset + 4] = struct.pack(fmt, draw(st.integers(0, 2**32 - 1)))
        return bytes(data)
    text = _model_xml() if suffix == ".3mf" else bytes(data)  # a 3MF: a number of its model
    tokens = text.replace(b'"', b" ").replace(b"=", b" ").split()
    numbers = [t for t in tokens if t.replace(b".", b"").replace(b"-", b"").isdigit()]
    if not numbers:
        return bytes(data)
    old = draw(st.sampled_from(numbers))
    new = draw(st.sampled_from(HOSTILE_NUMBERS)).encode()
    text = text.replace(old, new, 1) if draw(st.booleans()) else text.replace(old, new)
    return _three_mf(text) if suffix == ".3mf" else text


@contextlib.contextmanager
def _address_space_room(room: int):
    """RLIMIT_AS lowered to ``room`` bytes beyond what this process maps, put back after."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    with open("/proc/self/statm") as fh:
        mapped = int(fh.read().split()[0]) * resource.getpagesize()
    resource.setrlimit(resource.RLIMIT_AS, (mapped + room, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def _run(argv, out):
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err), _address_space_room(ROOM_BYTES):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    return code, err.getvalue(), sorted(os.listdir(out))


def _holds(code, err, written, name):
    # 0 done, 2 refused; simulate's 5: a file whose beads miss most of the part, said in a warning naming the file
    assert code in (0, 2, 5), (code, err)
    if code == 5:
        assert "do not line up" in err, err
    assert "Traceback" not in err and len(err) < 2000, err
    if code == 2:
        assert written == [], (written, err)
        assert name in err, (name, err)


@pytest.fixture(scope="module")
def surface(tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz_files") / "s.npy"
    np.save(path, _SURFACE)
    return path


@pytest.fixture(autouse=True)
def _kernels_loaded(surface):
    """Every kernel the calls use, loaded before the first limited call (a first load maps its code)."""
    with tempfile.TemporaryDirectory() as out:
        stl = os.path.join(out, "t.stl")
        with open(stl, "wb") as fh:
            fh.write(SEEDS[".stl"][0])
        assert main(["zmap", stl, "--spacing", "0.5", "-o", os.path.join(out, "o.npz")]) == 0
        gcode = os.path.join(out, "g.gcode")
        with open(gcode, "wb") as fh:
            fh.write(GCODE)
        assert main(["simulate", gcode, "--surface", str(surface), "--spacing", "0.5", "--quiet",
                     "--offset", "0,0"]) in (0, 5)  # the kernels loaded either way; the beads cover a corner


def _run_file(content: bytes, name: str, argv) -> None:
    """Write ``content`` as ``name`` in a fresh folder, run ``argv(path, out folder)`` and check the contract."""
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, name)
        with open(path, "wb") as fh:
            fh.write(content)
        out = os.path.join(folder, "out")
        os.mkdir(out)
        code, err, written = _run(argv(path, out), out)
    _holds(code, err, written, name)


@FILES
@given(data=st.data())
@pytest.mark.parametrize("suffix", [s for s in SEEDS if s not in (".gcode", ".toml")])
def test_a_hostile_surface_file_is_read_or_refused_naming_it(suffix, data):
    name = "in" + (suffix if suffix.startswith(".") else "." + suffix.split(".", 1)[1])
    _run_file(data.draw(hostile(suffix)), name,
              lambda path, out: ["zmap", path, "--spacing", "0.5", "-o", os.path.join(out, "o.npz")])


@FILES
@given(data=st.data())
def test_a_hostile_gcode_file_is_simulated_or_refused_naming_it(surface, data):
    _run_file(data.draw(hostile(".gcode")), "g.gcode",
              lambda path, out: ["simulate", path, "--surface", str(surface), "--spacing", "0.5", "--quiet", "--json",
                                 os.path.join(out, "r.json")])


@FILES
@given(data=st.data())
def test_a_hostile_printer_profile_is_used_or_refused_naming_it(surface, data):
    _run_file(data.draw(hostile(".toml")), "p.toml",
              lambda path, out: ["plan", str(surface), "--spacing", "0.5", "--printer", path, "--quiet",
                                 "--allow-unprintable", "-o", os.path.join(out, "o.gcode")])
