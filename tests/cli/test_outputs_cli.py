"""Every verb and the tuner: no output over an input of the same call (exit 2, the input unchanged), and the
outputs of a call written as a set (a failure on one leaves none, exit 2 with a message)."""

import errno
import json
import os

import numpy as np
import pytest

from nozzlepath import fileio
from nozzlepath.cli import main
from optim.tune import main as tune_main


@pytest.fixture
def work(tmp_path, shared, monkeypatch):
    monkeypatch.chdir(tmp_path)
    np.save("a.npy", shared("dome")[::8, ::8])
    (tmp_path / "n.json").write_text(json.dumps({"half_angle": 40}))
    (tmp_path / "nz.gcode").write_text(json.dumps({"half_angle": 40}))  # a JSON nozzle under a .gcode name
    (tmp_path / "h.gcode").write_text("; my header\n")
    assert main(["plan", "a.npy", "--spacing", "0.8", "-o", "g.gcode", "--quiet", "--toolhead", "none"]) == 0
    (tmp_path / "g.json").write_bytes((tmp_path / "g.gcode").read_bytes())  # G-code under a .json name
    return tmp_path


CASES = [
    (main, ["ito", "a.npy", "-o", "a.npy"]),
    (main, ["ito", "a.npy", "-o", "./a.npy"]),
    (main, ["ito", "a.npy", "-o", "{abs}/a.npy"]),
    (main, ["check", "a.npy", "--nozzle", "n.json", "--json", "n.json"]),
    (main, ["plan", "a.npy", "-o", "x.gcode", "--nozzle", "n.json", "--json", "n.json", "--quiet"]),
    (main, ["plan", "a.npy", "--header", "h.gcode", "-o", "h.gcode", "--quiet"]),
    (main, ["plan", "a.npy", "--footer", "h.gcode", "-o", "./h.gcode", "--quiet"]),
    (main, ["simulate", "g.gcode", "--surface", "a.npy", "--heightmap", "a.npy", "--quiet"]),
    (main, ["simulate", "g.json", "--surface", "a.npy", "--json", "g.json", "--quiet"]),
    (tune_main, ["a.npy", "--nozzle", "n.json", "--json", "n.json", "--quiet"]),
    (tune_main, ["a.npy", "--nozzle", "nz.gcode", "--plan", "nz.gcode", "--json", "x.json", "--quiet"]),
]


@pytest.mark.parametrize("entry, argv", CASES, ids=[" ".join(a) for _, a in CASES])
def test_no_output_over_an_input(work, capsys, entry, argv):
    before = {name: (work / name).read_bytes() for name in os.listdir(work)}
    argv = [a.format(abs=work) for a in argv] + ["--spacing", "0.8"]
    assert entry(argv) == 2
    err = capsys.readouterr().err
    assert "is an input of this call" in err and "Traceback" not in err
    assert {name: (work / name).read_bytes() for name in os.listdir(work)} == before


def test_plan_outputs_as_a_set_on_a_full_disk(work, capsys, monkeypatch):
    real_write, calls = os.write, []

    def full_disk(fd, data):
        calls.append(fd)
        if len(calls) > 1:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(fd, data)

    monkeypatch.setattr(fileio.os, "write", full_disk)
    before = sorted(os.listdir(work))
    assert main(["plan", "a.npy", "--spacing", "0.8", "-o", "p.gcode", "--json", "p.json", "--quiet",
                 "--toolhead", "none"]) == 2
    err = capsys.readouterr().err
    assert "cannot write --json p.json: No space left on device; no output was written" in err
    assert sorted(os.listdir(work)) == before  # neither file, no temporary


@pytest.mark.parametrize("argv, named", [
    (["plan", "a.npy", "-o", "p.gcode", "--filament-diameter=1e-308", "--quiet"], "--filament-diameter: filament"),
    (["plan", "a.npy", "-o", "p.gcode", "--aperture=1e-308", "--quiet"], "--aperture: aperture"),
    (["plan", "a.npy", "-o", "p.gcode", "--offset=", "--quiet"], "--offset must be two numbers"),
    (["simulate", "g.gcode", "--surface", "a.npy", "--bead-width=1e308", "--json", "p.json"],
     "--bead-width: bead_width_mm must be"),
])
def test_options_that_crashed_are_refused(work, capsys, argv, named):
    before = sorted(os.listdir(work))
    assert main([*argv, "--spacing", "0.8"]) == 2
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err
    assert sorted(os.listdir(work)) == before
