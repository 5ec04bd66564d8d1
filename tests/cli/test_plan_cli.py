"""`nozzlepath plan` end to end: shared surfaces, refusal, JSON keys, plot, determinism, every bad option."""

import json
import os

import numpy as np
import pytest

from nozzlepath.cli import main

REPORT_KEYS = {"n_passes", "n_points", "extrude_length_mm", "travel_length_mm", "e_total", "max_deviation_mm",
               "est_print_time_s", "printable", "unreachable_fraction"}


@pytest.fixture
def small(tmp_path, shared):
    path = tmp_path / "dome.npy"
    np.save(path, shared("dome")[::4, ::4])
    return str(path)


def shared_path(shared, name):
    return os.path.join(os.path.dirname(__file__), "..", "..", "examples", f"{name}.npy")


@pytest.mark.parametrize("name", ["dome", "saddle", "wave"])
def test_shared_surfaces_plan(tmp_path, shared, capsys, name):
    out, rep = tmp_path / f"{name}.gcode", tmp_path / f"{name}.json"
    # The paper's point tip (--toolhead none): the planner's own guarantees; the printer's head is tested below.
    assert main(["plan", shared_path(shared, name), "-o", str(out), "--json", str(rep), "--quiet",
                 "--toolhead", "none"]) == 0
    report = json.loads(rep.read_text())
    assert REPORT_KEYS <= set(report)
    assert report["printable"] is True and report["unreachable_fraction"] == 0.0
    assert report["max_deviation_mm"] <= 0.01 and report["n_points"] > 1000
    assert out.read_text().count("\nG1 X") >= report["n_points"] - report["n_passes"]
    assert "planned" in capsys.readouterr().out


def test_the_printers_head_refuses_the_dome_naming_the_part(tmp_path, shared, capsys):
    out, rep = tmp_path / "dome.gcode", tmp_path / "dome.json"
    # The shared dome's corners fall 7 mm: the ender3's sock and block cannot follow the tip down there.
    assert main(["plan", shared_path(shared, "dome"), "--printer", "ender3", "--toolhead", "printer", "-o", str(out),
                 "--json", str(rep), "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "silicone sock" in err and not out.exists() and not rep.exists()


def test_peaks_is_refused_with_the_check_message_then_planned_when_allowed(tmp_path, shared, capsys):
    out, rep = tmp_path / "peaks.gcode", tmp_path / "peaks.json"
    path = shared_path(shared, "peaks")
    assert main(["plan", path, "-o", str(out), "--json", str(rep), "--quiet", "--toolhead", "none"]) == 3
    err = capsys.readouterr().err
    assert "unprintable" in err and "cone half-angle" in err
    assert not out.exists() and not rep.exists()
    assert main(["plan", path, "-o", str(out), "--json", str(rep), "--quiet", "--allow-unprintable",
                 "--toolhead", "none"]) == 0
    report = json.loads(rep.read_text())
    assert report["printable"] is False and 0 < report["unreachable_fraction"] < 0.2
    assert "cannot reach" in capsys.readouterr().err  # warnings go to stderr, as simulate's do


def test_same_inputs_same_bytes_and_plot(tmp_path, small):
    args = ["plan", small, "--spacing", "0.4", "--angle", "20", "--pattern", "zigzag", "--retract", "0.5",
            "--relative-e", "--extrusion", "bead", "--bead-height", "0.25", "--quiet", "--toolhead", "none"]
    a, b = tmp_path / "a.gcode", tmp_path / "b.gcode"
    assert main(args + ["-o", str(a), "--json", str(tmp_path / "a.json"), "--plot", str(tmp_path / "a.png")]) == 0
    assert main(args + ["-o", str(b), "--json", str(tmp_path / "b.json")]) == 0
    assert a.read_bytes() == b.read_bytes()
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    assert (tmp_path / "a.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = a.read_text()
    assert "M83" in text and "E-0.50000" in text


def test_no_perimeters_plans_the_passes_alone(tmp_path, small):
    reports = []
    for extra in ([], ["--no-perimeters"]):
        rep = tmp_path / "r.json"
        assert main(["plan", small, "--spacing", "0.4", "-o", str(tmp_path / "o.gcode"), "--json", str(rep),
                     "--quiet", "--toolhead", "none", *extra]) == 0
        reports.append(json.loads(rep.read_text()))
    with_loops, without = reports
    assert with_loops["perimeters"] is True and with_loops["n_perimeters"] == 1
    assert without["perimeters"] is False and without["n_perimeters"] == 0
    assert without["n_passes"] == with_loops["n_passes"] - 1 and without["n_lines"] == with_loops["n_lines"]


def test_header_footer_and_offset_files(tmp_path, small):
    head, foot = tmp_path / "start.gcode", tmp_path / "end.gcode"
    head.write_text("M104 S215 ; start\nG28\n")
    foot.write_text("M84\n")
    out = tmp_path / "o.gcode"
    assert main(["plan", small, "--spacing", "0.4", "-o", str(out), "--header", str(head), "--footer", str(foot),
                 "--offset", "110,90", "--z-offset", "0.3", "--feed", "1500", "--travel-feed", "7200",
                 "--quiet", "--printer", "none"]) == 0
    lines = out.read_text().splitlines()
    assert lines[1] == "; nozzlepath placement: offset_mm=110.000000,90.000000 z_offset_mm=0.300000"
    assert lines[2] == "M104 S215 ; start" and lines[3] == "G28" and lines[-1] == "M84"
    assert any(" F1500" in ln for ln in lines) and any(" F7200" in ln for ln in lines)
    assert "X110.000 Y90.000" in out.read_text()  # the first pass starts at grid node (0, 0)


BAD = [
    (["--width", "0"], "width"), (["--width", "nan"], "width"), (["--width", "1e-6"], "must be in [0.01, 50]"),
    (["--lambda-max", "-1"], "lambda_max"),
    (["--tol", "0"], "tol"), (["--reach-tol", "-1"], "reach_tol"), (["--angle", "inf"], "angle"),
    (["--pattern", "spiral"], "pattern"),
    (["--pick-schedule", "0:0.3,x"], "pick-schedule"), (["--pick-schedule", "2:0.3,1:0.2"], "sorted"),
    (["--pick-schedule", "0:-1"], "spacing"), (["--clearance", "-1"], "clearance"), (["--retract", "-0.5"], "retract"),
    (["--flow", "0"], "flow"), (["--bead-height", "0.2"], "bead"),
    (["--extrusion", "bead", "--bead-height", "-1"], "bead_height"), (["--extrusion", "glue"], "extrusion"),
    (["--feed", "0"], "feed"), (["--travel-feed", "-5"], "travel_feed"), (["--offset", "1"], "offset"),
    (["--offset", "a,b"], "offset"), (["--offset", "nan,0"], "finite"), (["--z-offset", "nan"], "z_offset"),
    (["--header", "/no/such/file"], "header"),
    (["--footer", "/no/such/file"], "footer"), (["--json", "r.txt"], "json"), (["--plot", "p.jpg"], "plot"),
    (["--half-angle", "95"], "half_angle"), (["--spacing", "-0.1"], "spacing"),
]


def run_cli(argv):
    """main()'s exit code, also for argparse's own refusals (SystemExit)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.mark.parametrize("extra, word", BAD, ids=[" ".join(b[0]) for b in BAD])
def test_bad_options_exit_2_with_a_message_and_no_file(tmp_path, small, capsys, monkeypatch, extra, word):
    monkeypatch.chdir(tmp_path)
    code = run_cli(["plan", small, "-o", str(tmp_path / "x.gcode"), "--json", "r.json", "--quiet", *extra])
    assert code == 2
    err = capsys.readouterr().err
    assert word in err
    if extra[0] not in ("--half-angle", "--spacing"):  # the core's nozzle and surface messages name fields
        assert extra[-2 if extra[0] == "--extrusion" else 0] in err  # the flag the user typed
    assert sorted(os.listdir(tmp_path)) == ["dome.npy"]


@pytest.mark.parametrize("extra, words", [
    # values that overflowed (an inf print time, F0, a travel height or Z of inf) are out of nozzlepath.limits' ranges
    (["--feed", "1e-320", "--printer", "none"], ["--feed", "must be in [0.1, 1e+06]"]),
    (["--feed", "1e-320"], ["--feed", "must be in [0.1, 1e+06]"]),
    (["--clearance", "1e308"], ["--clearance", "must be in [0, 1000]"]),
    (["--z-offset", "1e308"], ["--z-offset", "must be in [-10000, 10000]"]),
])
def test_values_that_overflow_exit_2_and_leave_no_file(tmp_path, small, capsys, extra, words):
    code = main(["plan", small, "--spacing", "0.4", "-o", str(tmp_path / "x.gcode"), "--json",
                 str(tmp_path / "r.json"), "--quiet", *extra])
    assert code == 2
    err = capsys.readouterr().err
    assert all(w in err for w in words), err
    assert sorted(os.listdir(tmp_path)) == ["dome.npy"]


def test_bad_output_path_and_missing_surface(tmp_path, small, capsys):
    assert main(["plan", small, "-o", str(tmp_path / "x.txt"), "--quiet"]) == 2
    assert "-o/--output" in capsys.readouterr().err
    (tmp_path / "d.gcode").mkdir()
    (tmp_path / "d.json").mkdir()
    assert main(["plan", small, "--spacing", "0.4", "-o", str(tmp_path / "d.gcode"), "--quiet"]) == 2
    assert "-o/--output" in capsys.readouterr().err
    out = tmp_path / "x.gcode"
    assert main(["plan", small, "--spacing", "0.4", "-o", str(out), "--json", str(tmp_path / "d.json"), "--quiet"]) == 2
    assert "--json" in capsys.readouterr().err and not out.exists()  # refused before the G-code is written
    (tmp_path / "d.gcode").rmdir()
    (tmp_path / "d.json").rmdir()
    assert main(["plan", small, "-o", str(tmp_path / "nodir" / "x.gcode"), "--quiet"]) == 2
    assert main(["plan", str(tmp_path / "none.npy"), "-o", str(tmp_path / "x.gcode"), "--quiet"]) == 2
    assert "not found" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["dome.npy"]
