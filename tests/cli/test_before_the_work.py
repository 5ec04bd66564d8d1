"""Refusals made before the work: a profile's start or end code that nozzlepath cannot read, and a design that
cannot fit the bed, are refused before any planning or slicing (the planner is replaced by one that fails the
test if it runs), naming the profile file, its key and line, or the sizes. And out of memory is a message."""

from __future__ import annotations

import os

import numpy as np
import pytest

import nozzlepath.paths.part.slice
import nozzlepath.paths.top.planner
from nozzlepath.cli import main
from nozzlepath.errors import ParameterError
from nozzlepath.gcode.printer import builtin_names, builtin_printer, load_printer

PROFILE = 'name = "p"\nflavour = "marlin2"\nbed_size_mm = [200.0, 200.0]\nmax_z_mm = 50.0\n'


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    y, x = np.mgrid[0:21, 0:21] * 0.4
    np.save("s.npy", 1.0 + 0.5 * np.exp(-((x - 4) ** 2 + (y - 4) ** 2) / 8))
    np.save("wide.npy", np.ones((3, 3)))  # 3 x 3 nodes: 300 mm square at --spacing 150
    np.save("tall.npy", np.full((21, 21), 60.0))

    def never(*args, **kwargs):
        raise AssertionError("the work started before the refusal")

    monkeypatch.setattr(nozzlepath.paths.part.slice, "slice_part", never)
    monkeypatch.setattr(nozzlepath.paths.top.planner, "plan", never)
    return tmp_path


@pytest.mark.parametrize("key, code, line, why", [
    ("start_gcode", "G28\\nG1 Z5\\nG1 X1e5 E2\\n", 3, "scientific notation"),
    ("start_gcode", "G28\\nG20\\n", 2, "G20"),
    ("end_gcode", "M104 S0\\nG1 X${bed_max_x_mm} Y\\n", 2, "Y has no number"),
])
@pytest.mark.parametrize("verb", ["plan", "slice"])
def test_a_profile_code_nozzlepath_cannot_read_is_refused_before_the_work(work, capsys, verb, key, code, line, why):
    with open("bad.toml", "w") as fh:
        fh.write(PROFILE + f'{key} = "{code}"\n')
    before = sorted(os.listdir(work))
    assert main([verb, "s.npy", "--spacing", "0.4", "-o", "o.gcode", "--printer", "bad.toml", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"--printer: bad.toml: {key}, line {line}: " in err and why in err, err
    assert sorted(os.listdir(work)) == before


def test_the_built_in_profiles_pass_the_code_check():
    assert [builtin_printer(name).name for name in builtin_names()] == list(builtin_names())


def test_the_code_check_is_part_of_reading_a_profile(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(PROFILE + 'end_gcode = "G2 X1 Y1"\n')
    with pytest.raises(ParameterError, match=r"p.toml: end_gcode, line 1: an arc needs a centre"):
        load_printer(path)


@pytest.mark.parametrize("argv, words", [
    (["wide.npy", "--spacing", "150"], ["does not fit", "300.000 x 300.000", "the bed X 0..200"]),
    (["s.npy", "--spacing", "0.4", "--offset", "195,0"], ["does not fit", "X 195.000..203.000"]),
    (["s.npy", "--spacing", "0.4", "--offset=-5,10"], ["does not fit", "X -5.000..3.000"]),
    (["tall.npy", "--spacing", "0.4"], ["does not fit", "Z up to 60.000", "Z up to 50 mm"]),
    (["s.npy", "--spacing", "0.4", "--z-offset", "49"], ["does not fit", "Z up to 50.500"]),
])
@pytest.mark.parametrize("verb", ["plan", "slice"])
def test_a_design_that_cannot_fit_the_bed_is_refused_before_the_work(work, capsys, verb, argv, words):
    with open("p.toml", "w") as fh:
        fh.write(PROFILE)
    before = sorted(os.listdir(work))
    assert main([verb, *argv, "-o", "o.gcode", "--printer", "p.toml", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert all(w in err for w in words), err
    assert sorted(os.listdir(work)) == before


def test_running_out_of_memory_is_a_message_exit_2_and_no_file(work, capsys, monkeypatch):
    import nozzlepath.cspace.nlsurface

    def exhausted(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(nozzlepath.cspace.nlsurface, "nl_surface", exhausted)
    before = sorted(os.listdir(work))
    assert main(["check", "s.npy", "--spacing", "0.4", "--json", "r.json"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("nozzlepath: error: out of memory") and "--spacing" in err and "Traceback" not in err
    assert sorted(os.listdir(work)) == before


@pytest.mark.parametrize("verb, out", [("check", ["--json", "r.json"]), ("ito", ["-o", "nl.npy"])])
def test_an_nl_surface_larger_than_the_free_memory_is_refused_before_the_work(work, capsys, monkeypatch, verb, out):
    import nozzlepath.cspace.nlsurface
    import nozzlepath.memory

    def never(*args, **kwargs):
        raise AssertionError("the work started before the refusal")

    monkeypatch.setattr(nozzlepath.cspace.nlsurface, "nl_surface", never)
    free = 21 * 21 * nozzlepath.memory.NL_SURFACE_BYTES_PER_NODE - 1  # a byte short of the estimate
    monkeypatch.setattr(nozzlepath.memory, "free_memory_bytes", lambda: free)
    before = sorted(os.listdir(work))
    assert main([verb, "s.npy", "--spacing", "0.4", *out]) == 2
    err = capsys.readouterr().err
    assert "the NL-surface of a 21 x 21 grid needs about" in err and "GiB this machine has free" in err, err
    assert sorted(os.listdir(work)) == before


def test_free_memory_is_read_from_the_system():
    import nozzlepath.memory

    free = nozzlepath.memory.free_memory_bytes()
    if os.path.exists("/proc/meminfo"):
        assert isinstance(free, int) and free > 0
    else:
        assert free is None
    nozzlepath.memory.require_memory(0, "nothing", "")  # no estimate exceeds what is free


@pytest.mark.parametrize("verb", ["plan", "slice"])
def test_plan_and_slice_refuse_an_nl_surface_larger_than_the_free_memory_before_the_work(work, capsys, monkeypatch,
                                                                                       verb):
    import nozzlepath.memory

    free = 21 * 21 * nozzlepath.memory.NL_SURFACE_BYTES_PER_NODE - 1
    monkeypatch.setattr(nozzlepath.memory, "free_memory_bytes", lambda: free)
    before = sorted(os.listdir(work))
    assert main([verb, "s.npy", "--spacing", "0.4", "-o", "o.gcode", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "the NL-surface of a 21 x 21 grid needs about" in err and "--spacing" in err, err
    assert sorted(os.listdir(work)) == before


def test_simulate_refuses_a_job_larger_than_the_free_memory_before_reading_the_gcode(work, capsys, monkeypatch):
    import nozzlepath.gcode.read
    import nozzlepath.memory

    with open("g.gcode", "w") as fh:
        fh.write("G90\nM82\nG1 X0 Y0 Z1.2 F600\n")
        fh.write("".join(f"G1 X{k % 2 * 8} Y{k * 0.4:.1f} E{k}\n" for k in range(20)))
    size = os.path.getsize("g.gcode")
    need = size * nozzlepath.memory.GCODE_BYTES_PER_FILE_BYTE + 21 * 21 * nozzlepath.memory.SIM_BYTES_PER_DESIGN_NODE

    def never(*args, **kwargs):
        raise AssertionError("the G-code was read before the memory check")

    monkeypatch.setattr(nozzlepath.gcode.read, "read_gcode", never)
    monkeypatch.setattr(nozzlepath.memory, "free_memory_bytes", lambda: need - 1)
    before = sorted(os.listdir(work))
    assert main(["simulate", "g.gcode", "--surface", "s.npy", "--spacing", "0.4", "--json", "r.json"]) == 2
    err = capsys.readouterr().err
    assert "simulating g.gcode" in err and "on a 21 x 21 grid needs about" in err and "--spacing" in err, err
    assert sorted(os.listdir(work)) == before


def test_simulate_counts_the_collision_grid_of_the_beads_box(work, capsys, monkeypatch):
    import re

    import nozzlepath.memory

    with open("g.gcode", "w") as fh:  # one bead 1000 mm long: a 2506 x 6 node collision grid at 0.4 mm
        fh.write("G90\nM82\nG1 X0 Y0 Z1.2 F600\nG1 X1000 Y0 E10\n")
    size = os.path.getsize("g.gcode")
    memory = nozzlepath.memory
    before_moves = size * memory.GCODE_BYTES_PER_FILE_BYTE + 21 * 21 * memory.SIM_BYTES_PER_DESIGN_NODE
    monkeypatch.setattr(nozzlepath.memory, "free_memory_bytes", lambda: before_moves + 10)
    assert main(["simulate", "g.gcode", "--surface", "s.npy", "--spacing", "0.4", "--json", "r.json"]) == 2
    err = capsys.readouterr().err
    assert re.search(r"with its beads' 1002\.\d x 2\.\d mm collision grid needs about", err), err
    assert not os.path.exists("r.json")


# A verb in a child process under an address-space limit (ulimit -v) set once its modules are loaded, a job
# beyond it: the estimate refuses it (exit 2, one message, no traceback, no file), no MemoryError on the way.
_LIMITED = """
import resource, sys
from nozzlepath.cli import main
import nozzlepath.cli.{module}, nozzlepath.surface.mesh, numpy, scipy.ndimage, trimesh
with open("/proc/self/statm") as fh:
    mapped = int(fh.read().split()[0]) * resource.getpagesize()
resource.setrlimit(resource.RLIMIT_AS, (mapped + (256 << 20), resource.RLIM_INFINITY))
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("module, argv", [
    ("zmap", ["zmap", "t.stl", "--spacing", "0.0015", "-o", "o.npz"]),  # 6667^2 nodes: 1.3 GiB
    ("check", ["check", "big.npy", "--json", "o.json"]),  # 2000^2 nodes: 0.56 GiB
    ("simulate", ["simulate", "g.gcode", "--surface", "big.npy", "--json", "o.json"]),  # 0.6 GiB
])
def test_a_verb_under_an_address_space_limit_refuses_cleanly(work, module, argv):
    import subprocess
    import sys

    from nozzlepath.surface.stl import stl_bytes

    tri = np.array([[[0, 0, 1], [10, 0, 1], [10, 10, 1]], [[0, 0, 1], [10, 10, 1], [0, 10, 1]]], float)
    with open("t.stl", "wb") as fh:
        fh.write(stl_bytes(tri))
    np.save("big.npy", np.ones((2000, 2000), np.float32))
    with open("g.gcode", "w") as fh:
        fh.write("G90\nM82\nG1 X0 Y0 Z1.2 F600\nG1 X100 Y100 E10\n")
    before = sorted(os.listdir(work))
    r = subprocess.run([sys.executable, "-c", _LIMITED.format(module=module), *argv], capture_output=True, text=True,
                       env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)), timeout=300)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and "MemoryError" not in r.stderr
    assert "left under this process's address-space limit (ulimit -v)" in r.stderr, r.stderr
    assert sorted(os.listdir(work)) == before
