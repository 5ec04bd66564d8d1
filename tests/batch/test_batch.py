"""Batch slicing: the same files and table on every engine and worker count, resumable after Ctrl-C or SIGKILL
without redoing finished jobs or leaving partial files, failed jobs as rows, bad specs refused naming the key.

The parts are 41 x 41 Z-maps at 0.25 mm (10 x 10 mm) sliced with one shell and coarse layers: about a second a job.
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import nozzlepath.batch
from nozzlepath.batch import engines
from nozzlepath.batch.driver import TABLE
from nozzlepath.batch.spec import jobs, load_spec
from nozzlepath.batch.table import RESULT_COLUMNS
from nozzlepath.cli import main
from nozzlepath.errors import ParameterError

ROOT = Path(__file__).resolve().parents[2]
OPTIONS = """
[options]
spacing = 0.25
skin-layers = 1
first-layer-height = 0.3
perimeters = 1
bottom-layers = 1
support-layers = 1
infill-density = 10
"""
SPEC = """
parts = ["parts/*.npy"]
printers = ["ender3", "mk3s"]
[grid]
layer-height = [0.3, 0.25]
""" + OPTIONS


def _parts(folder: Path) -> None:
    x = np.linspace(-1, 1, 41)
    X, Y = np.meshgrid(x, x)
    (folder / "parts").mkdir()
    np.save(folder / "parts" / "bump.npy", 1 + 0.6 * np.exp(-3 * (X**2 + Y**2)))
    np.save(folder / "parts" / "wave.npy", 1 + 0.3 * np.cos(2 * X) * np.cos(1.5 * Y))


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    """(spec file, the serial run's folder, its table): 2 parts x 2 printers x 2 layer heights."""
    folder = tmp_path_factory.mktemp("batch")
    _parts(folder)
    spec = folder / "spec.toml"
    spec.write_text(SPEC)
    out = folder / "serial"
    rows = nozzlepath.batch.run(spec, out, engine="serial", progress=False)
    return spec, out, rows


def _files(out: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(out.iterdir()) if p.name != TABLE}


def _without_wall(rows):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def _table_without_wall(out: Path) -> list:
    lines = (out / TABLE).read_text().splitlines()
    col = lines[0].split(",").index("wall_s")
    return [",".join(c for k, c in enumerate(line.split(",")) if k != col) for line in lines]


def test_serial_batch_makes_every_job_with_its_row(batch):
    spec, out, rows = batch
    names = [r["job"] for r in rows]
    assert names == ["bump__ender3__layer-height=0.3", "bump__ender3__layer-height=0.25",
                     "bump__mk3s__layer-height=0.3", "bump__mk3s__layer-height=0.25",
                     "wave__ender3__layer-height=0.3", "wave__ender3__layer-height=0.25",
                     "wave__mk3s__layer-height=0.3", "wave__mk3s__layer-height=0.25"]
    assert sorted(_files(out)) == sorted(f"{n}.{ext}" for n in names for ext in ("gcode", "json"))
    for r in rows:
        assert r["status"] == "ok" and r["error"] == ""
        assert r["part"] in ("parts/bump.npy", "parts/wave.npy") and r["printer"] in ("ender3", "mk3s")
        assert r["print_time_s"] > 0 and r["filament_mm"] > 0 and 0 < r["top_rms_mm"] < 0.05
        assert 0 < r["conformal_share"] < 1 and r["collisions"] >= 0 and r["wall_s"] > 0
    # the table file reads back as the returned table
    header = (out / TABLE).read_text().splitlines()[0].split(",")
    assert header == ["job", "part", "printer", "layer-height", *RESULT_COLUMNS, "command"]
    assert rows[0]["layer-height"] == 0.3 and rows[1]["layer-height"] == 0.25
    # the grid value reached the slicer: layers of 0.3 mm from the first layer's 0.3 mm top, then of 0.25 mm
    tops = [json.loads((out / f"{r['job']}.json").read_text())["layer_tops_mm"] for r in rows[:2]]
    assert tops == [[0.3, 1.5], [0.3, 1.3]]


def test_one_job_is_its_rows_slice_command(batch, tmp_path, monkeypatch):
    """A job's files are those its row's command (`nozzlepath slice` with the same flags) writes."""
    spec, out, rows = batch
    row = rows[-1]
    argv = shlex.split(row["command"])
    assert argv[:3] == ["nozzlepath", "slice", "parts/wave.npy"]
    assert "--printer mk3s" in row["command"] and "--layer-height 0.25" in row["command"]
    work = tmp_path / "work"
    shutil.copytree(spec.parent / "parts", work / "parts")
    monkeypatch.chdir(work)
    assert main(argv[1:] + ["--quiet"]) == 0
    for ext in ("gcode", "json"):
        assert (out / f"{row['job']}.{ext}").read_bytes() == (work / f"{row['job']}.{ext}").read_bytes()


HEAD = """
[toolhead]
name = "test head"
part = [{kind = "tip", size = 0.8}, {kind = "cone", half_angle = 40, height = 1.5}]
"""


def test_a_toolhead_file_travels_with_its_job(batch, tmp_path, monkeypatch):
    """A file option (--toolhead FILE.toml) is sent as bytes with the part on processes too: the job's files are its
    command's, whose report names the head."""
    spec, _, _ = batch
    shutil.copytree(spec.parent / "parts", tmp_path / "parts")
    (tmp_path / "heads").mkdir()
    (tmp_path / "heads" / "head.toml").write_text(HEAD)
    one = tmp_path / "one.toml"
    one.write_text(SPEC.replace('"parts/*.npy"', '"parts/bump.npy"').replace('"ender3", "mk3s"', '"mk3s"')
                   .replace("[0.3, 0.25]", "[0.3]")
                   + 'toolhead = "heads/head.toml"\nallow-unprintable = true\n')  # the head's tip face is 0.8 mm
    (row,) = nozzlepath.batch.run(one, tmp_path / "out", engine="processes", workers=1, progress=False)
    assert row["status"] == "ok", row["error"]
    assert "--toolhead heads/head.toml" in row["command"]
    monkeypatch.chdir(tmp_path)
    assert main(shlex.split(row["command"])[1:] + ["--quiet"]) == 0
    for ext in ("gcode", "json"):
        made = (tmp_path / "out" / f"{row['job']}.{ext}").read_bytes()
        assert made == (tmp_path / f"{row['job']}.{ext}").read_bytes()
    assert json.loads((tmp_path / f"{row['job']}.json").read_text())["toolhead"]["name"] == "test head"


def test_two_processes_give_the_serial_bytes(batch, tmp_path):
    spec, ref, ref_rows = batch
    rows = nozzlepath.batch.run(spec, tmp_path / "out", engine="processes", workers=2, progress=False)
    assert _files(tmp_path / "out") == _files(ref)
    assert _without_wall(rows) == _without_wall(ref_rows)
    assert _table_without_wall(tmp_path / "out") == _table_without_wall(ref)


def test_ray_local_gives_the_serial_bytes(batch, tmp_path):
    pytest.importorskip("ray")
    spec, ref, ref_rows = batch
    rows = nozzlepath.batch.run(spec, tmp_path / "out", engine="ray", workers=2, progress=False)
    assert _files(tmp_path / "out") == _files(ref)
    assert _without_wall(rows) == _without_wall(ref_rows)
    assert _table_without_wall(tmp_path / "out") == _table_without_wall(ref)


def _no_temporaries(out: Path) -> None:
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []


def test_interrupted_batch_resumes_without_redoing_finished_jobs(batch, tmp_path, monkeypatch):
    spec, ref, ref_rows = batch
    calls = []

    def stop_at_the_fourth(job, *data):
        if len(calls) == 3:
            raise KeyboardInterrupt
        calls.append(job.name)
        return real(job, *data)

    real = engines.run_job
    monkeypatch.setattr(engines, "run_job", stop_at_the_fourth)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        nozzlepath.batch.run(spec, out, engine="serial", progress=False)
    first = list(calls)
    assert len(first) == 3
    assert sorted(_files(out)) == sorted(f"{n}.{ext}" for n in first for ext in ("gcode", "json"))
    _no_temporaries(out)
    inodes = {n: os.stat(out / n).st_ino for n in _files(out)}
    # without --resume the folder is refused
    with pytest.raises(ParameterError, match="resume"):
        nozzlepath.batch.run(spec, out, engine="serial", progress=False)
    calls.clear()
    monkeypatch.setattr(engines, "run_job", lambda job, *data: calls.append(job.name) or real(job, *data))
    rows = nozzlepath.batch.run(spec, out, engine="serial", progress=False, resume=True)
    assert sorted(calls) == sorted(r["job"] for r in ref_rows if r["job"] not in first)
    assert {n: os.stat(out / n).st_ino for n in inodes} == inodes  # the finished jobs' files were not rewritten
    assert _files(out) == _files(ref)
    assert _without_wall(rows) == _without_wall(ref_rows)
    _no_temporaries(out)
    calls.clear()
    nozzlepath.batch.run(spec, out, engine="serial", progress=False, resume=True)
    assert calls == []  # a finished batch resumes to nothing


def test_resume_runs_again_the_jobs_whose_options_changed(batch, tmp_path, monkeypatch):
    spec, ref, _ = batch
    out = tmp_path / "out"
    shutil.copytree(ref, out)
    changed = tmp_path / "spec.toml"
    changed.write_text(SPEC.replace('printers = ["ender3", "mk3s"]', 'printers = ["mk3s"]')
                       .replace("perimeters = 1", "perimeters = 2").replace('"parts/*.npy"', '"parts/bump.npy"'))
    shutil.copytree(spec.parent / "parts", tmp_path / "parts")
    calls = []
    real = engines.run_job
    monkeypatch.setattr(engines, "run_job", lambda job, *data: calls.append(job.name) or real(job, *data))
    rows = nozzlepath.batch.run(changed, out, engine="serial", progress=False, resume=True)
    assert calls == ["bump__mk3s__layer-height=0.3", "bump__mk3s__layer-height=0.25"]  # same names, new options
    assert [r["job"] for r in rows] == calls and all("--perimeters 2" in r["command"] for r in rows)


def _batch_process(spec, out, *args, **kw):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen([sys.executable, "-m", "nozzlepath", "batch", str(spec), "-o", str(out), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, **kw)


def _wait_for_rows(out: Path, n: int, proc, timeout_s: float = 240.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s and proc.poll() is None:
        table = out / TABLE
        if table.exists() and len(table.read_text().splitlines()) > n:
            return
        time.sleep(0.1)
    if proc.poll() is None:
        proc.kill()
    _, err = proc.communicate()  # and its pipes closed: no ResourceWarning in a later test
    raise AssertionError(f"no {n} rows in {out / TABLE} (exit {proc.returncode}: {err})")


def _wait_for_a_job(out: Path, proc, timeout_s: float = 240.0) -> None:
    """Until the first job's G-code is on disk (jobs finish out of order on processes; the table keeps job order)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s and proc.poll() is None:
        if out.exists() and any(p.suffix == ".gcode" for p in out.iterdir()):
            return
        time.sleep(0.02)
    if proc.poll() is None:
        proc.kill()
    _, err = proc.communicate()
    raise AssertionError(f"no job finished in {out} (exit {proc.returncode}: {err})")


def _complete_and_equal(out: Path, ref: Path) -> None:
    """Every job file in ``out`` is whole: the bytes of the reference run's file of that name."""
    ref_files = _files(ref)
    for name, data in _files(out).items():
        if not name.startswith("."):
            assert data == ref_files[name], name


def test_ctrl_c_exits_130_saying_interrupted_and_resumes(batch, tmp_path):
    """Ctrl-C reaches the terminal's whole process group: the driver and its worker processes."""
    spec, ref, _ = batch
    out = tmp_path / "out"
    proc = _batch_process(spec, out, "--engine", "processes", "--workers", "2", start_new_session=True)
    _wait_for_a_job(out, proc)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err, err
    _complete_and_equal(out, ref)
    resumed = _batch_process(spec, out, "--engine", "serial", "--resume", "--quiet")
    _, err = resumed.communicate(timeout=240)
    assert resumed.returncode == 0, err
    assert _files(out) == _files(ref)
    _no_temporaries(out)


def test_killed_batch_leaves_no_partial_file_and_resumes(batch, tmp_path):
    spec, ref, ref_rows = batch
    out = tmp_path / "out"
    proc = _batch_process(spec, out, "--engine", "serial", "--quiet")
    _wait_for_rows(out, 1, proc)
    proc.kill()
    proc.communicate(timeout=60)
    _complete_and_equal(out, ref)
    done = [line.split(",")[0] for line in (out / TABLE).read_text().splitlines()[1:]]
    inodes = {f"{n}.{ext}": os.stat(out / f"{n}.{ext}").st_ino for n in done for ext in ("gcode", "json")}
    time.sleep(2.1)  # a temporary left by the killed writer is removed once older than fileio.STALE_TMP_S
    rows = nozzlepath.batch.run(spec, out, engine="serial", progress=False, resume=True)
    assert {n: os.stat(out / n).st_ino for n in inodes} == inodes
    assert _files(out) == _files(ref)
    assert _without_wall(rows) == _without_wall(ref_rows)
    _no_temporaries(out)


def test_bad_parts_are_failed_rows(tmp_path):
    x = np.linspace(-1, 1, 41)
    X, Y = np.meshgrid(x, x)
    np.save(tmp_path / "good.npy", 1 + 0.3 * np.cos(2 * X) * np.cos(1.5 * Y))
    (tmp_path / "garbage.npy").write_bytes(b"not a Z-map")
    np.save(tmp_path / "below.npy", np.full((41, 41), -1.0))  # under the bed
    pit = np.full((41, 41), 1.5)
    pit[20, 20:22] = 0.2  # a pit no cone reaches into
    np.save(tmp_path / "pit.npy", pit)
    spec = tmp_path / "spec.toml"
    spec.write_text('parts = ["good.npy", "garbage.npy", "below.npy", "pit.npy"]\nprinters = ["mk3s"]\n'
                    + OPTIONS.replace("[options]\n", "[options]\nrequire-conformal = true\n"))
    rows = nozzlepath.batch.run(spec, tmp_path / "out", engine="serial", progress=False)
    by_part = {r["part"]: r for r in rows}
    assert by_part["good.npy"]["status"] == "ok"
    garbage, below, pit = by_part["garbage.npy"], by_part["below.npy"], by_part["pit.npy"]
    assert garbage["status"] == "error" and "garbage.npy" in garbage["error"] and "not a .npy" in garbage["error"]
    assert str(tmp_path) not in garbage["error"] and "nozzlepath-batch-" not in garbage["error"]  # the spec's name
    assert below["status"] == "error" and "bed" in below["error"]
    # A pit the cone cannot enter: refused as unprintable where conformal is required (sliced hybrid otherwise).
    assert pit["status"] == "unprintable" and "cannot reach" in pit["error"]
    for r in (garbage, below, pit):
        assert r["print_time_s"] is None and r["collisions"] is None
        assert not (tmp_path / "out" / f"{r['job']}.gcode").exists()
    made = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert made == sorted([TABLE, "good__mk3s.gcode", "good__mk3s.json"])


BAD_SPECS = [
    ('parts = ["a.npy"]\ncolour = "red"\n', "'colour'"),
    ('parts = ["a.npy"]\n[grid]\nlayer-heigth = [0.2]\n', "layer-heigth"),
    ('parts = ["a.npy"]\n[grid]\nlayer = [0.2]\n', "layer: not an option"),  # no prefix of --layer-height
    ('parts = ["a.npy"]\n[grid]\nlayer-height = 0.2\n', "[grid] layer-height must be a list"),
    ('parts = ["a.npy"]\n[grid]\nlayer-height = ["thick"]\n', "argument --layer-height: invalid float value"),
    ('parts = ["a.npy"]\n[grid]\nlayer-height = [0.2, -1.0]\n', "--layer-height"),
    ('parts = ["a.npy"]\n[grid]\ntop-pattern = ["zigzag"]\n', "argument --top-pattern: invalid choice"),
    ('parts = ["a.npy"]\n[grid]\nallow-unprintable = [1]\n', "is a switch"),
    ('parts = ["a.npy"]\n[grid]\nperimeters = [true]\n', "takes a value"),
    ('parts = ["a.npy"]\n[options]\njson = "r.json"\n', "[options] json: not a batch setting"),
    ('parts = ["a.npy"]\n[grid]\nprinter = ["mk3s"]\n', "printers = [...]"),
    ('parts = ["a.npy"]\nprinters = ["mk9"]\n', "printers: --printer"),
    ('parts = ["a.npy"]\n[options]\ntoolhead = "missing-head.toml"\n', "missing-head.toml"),
    ('parts = ["a.npy"]\n[options]\nnozzle = "missing.toml"\n', "missing.toml"),
    ('parts = ["parts/*.stl"]\n', "'parts/*.stl' matches no file"),
    ('printers = ["mk3s"]\n', "parts is missing"),
    ('parts = ["a.npy"]\n[grid]\nspacing = [0.25]\n[options]\nspacing = 0.5\n', "spacing is in both"),
    ('parts = ["a.npy", "sub/a.npy"]\n', "both named a__generic-marlin"),
    ("parts = [\n", "not valid TOML"),
]


@pytest.mark.parametrize("text, named", BAD_SPECS)
def test_bad_spec_exits_2_naming_the_key_and_writes_nothing(tmp_path, capsys, text, named):
    np.save(tmp_path / "a.npy", np.ones((41, 41)))
    (tmp_path / "sub").mkdir()
    np.save(tmp_path / "sub" / "a.npy", np.ones((41, 41)))
    spec = tmp_path / "spec.toml"
    spec.write_text(text)
    assert main(["batch", str(spec), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert named in err and str(spec) in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv, named", [
    (["--workers", "0"], "--workers"),
    (["--engine", "processes", "--address", "10.0.0.1:6379"], "--address"),
])
def test_bad_flags_exit_2(tmp_path, capsys, argv, named):
    np.save(tmp_path / "a.npy", np.ones((41, 41)))
    spec = tmp_path / "spec.toml"
    spec.write_text('parts = ["a.npy"]\n')
    assert main(["batch", str(spec), "-o", str(tmp_path / "out"), *argv]) == 2
    assert named in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_ray_engine_without_ray_names_the_extra(monkeypatch):
    monkeypatch.setattr(engines, "has_ray", lambda: False)
    assert engines.resolve_engine("auto", None) == "processes"
    with pytest.raises(ParameterError, match=r"nozzlepath\[batch\]"):
        engines.resolve_engine("ray", None)


def test_example_spec_expands():
    spec = load_spec(ROOT / "examples" / "batch.toml")
    names = [j.name for j in jobs(spec)]
    assert len(names) == len(set(names)) >= 4
