"""`nozzlepath slice` end to end: a small part, its report and annotations, refusals, bad options, determinism."""

import json

import numpy as np
import pytest

from nozzlepath.cli import main
from nozzlepath.gcode.read import read_gcode
from nozzlepath.sim.simulate import SimulationParams, simulate
from nozzlepath.surface.zmap import ZMap

H = 0.2
REPORT_KEYS = {"layers", "shells", "runs", "features", "extruded_length_mm", "travel_length_mm", "filament_mm",
               "moves", "retractions", "est_print_time_s", "printable", "unreachable_fraction", "clamped_segments",
               "shell_bead_height_mm", "lifts", "z_travel_mm", "printer", "self_check", "toolhead", "top_regions"}


def _dome():
    y, x = np.mgrid[0:41, 0:41] * H
    return 1.0 + 1.2 * np.exp(-((x - 4) ** 2 + (y - 4) ** 2) / 12)


@pytest.fixture
def surface(tmp_path):
    path = tmp_path / "dome.npy"
    np.save(path, _dome())
    return str(path)


def test_slice_writes_a_part_the_simulator_finds_on_the_design(tmp_path, surface, capsys):
    out, rep, png = tmp_path / "part.gcode", tmp_path / "part.json", tmp_path / "part.png"
    args = ["slice", surface, "--spacing", str(H), "-o", str(out), "--json", str(rep), "--plot", str(png), "--quiet"]
    assert main(args) == 0
    report = json.loads(rep.read_text())
    assert REPORT_KEYS <= set(report)
    assert report["shells"] == 3 and report["layers"] >= 5 and report["printable"] is True
    assert report["printer"] == "generic-marlin"
    check = report["self_check"]  # the file read back: every move against the material laid before it
    assert check["collisions"] == 0 and check["worst"] is None and check["clearance_mm"] == pytest.approx(0.2)
    assert check["top_interior"]["uncovered_share"] == 0.0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "sliced" in capsys.readouterr().out
    text = out.read_text()
    # one layer marker per planar layer and per shell; PrusaSlicer's feature names
    assert text.count(";LAYER_CHANGE") == report["layers"] + report["shells"]
    for name in ("External perimeter", "Perimeter", "Solid infill", "Top solid infill"):
        assert f";TYPE:{name}\n" in text
    assert "G28" in text  # the printer's start code: a cold printer homes first
    moves = read_gcode(out)
    first_layer = text.splitlines().index(";LAYER_CHANGE") + 1  # the start code's prime line comes before it
    assert int((moves.extruding & (moves.line > first_layer)).sum()) == report["moves"]["extruding"]
    # where the printer profile centred the part: the first layer's perimeter corner against the grid's
    offset = _offset(text)
    sim = simulate(moves, ZMap(_dome(), H), SimulationParams(offset_mm=offset, interior_margin_mm=1.0))
    assert sim.report["interior"]["uncovered_share"] == 0.0
    assert sim.report["interior"]["max_abs_mm"] < 0.06


def _offset(text):
    """G-code X, Y of grid node (0, 0): the first external perimeter starts w/2 inside the part's corner."""
    lines = text.splitlines()
    k = lines.index(";TYPE:External perimeter")
    xs, ys = [], []
    for line in lines[k:]:
        if line.startswith(";TYPE:") and line != ";TYPE:External perimeter":
            break
        if line.startswith("G1 X"):
            words = dict((w[0], float(w[1:])) for w in line.split(";")[0].split()[1:])
            xs.append(words["X"])
            ys.append(words["Y"])
    return min(xs) - 0.225, min(ys) - 0.225


def test_bare_toolpath_and_same_inputs_same_bytes(tmp_path, surface):
    args = ["slice", surface, "--spacing", str(H), "--printer", "none", "--quiet", "--skin-angle", "30",
            "--infill-pattern", "grid", "--relative-e"]
    a, b = tmp_path / "a.gcode", tmp_path / "b.gcode"
    assert main(args + ["-o", str(a), "--json", str(tmp_path / "a.json"), "--plot", str(tmp_path / "a.png")]) == 0
    assert main(args + ["-o", str(b), "--json", str(tmp_path / "b.json"), "--plot", str(tmp_path / "b.png")]) == 0
    assert a.read_bytes() == b.read_bytes()
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    text = a.read_text()
    assert "G28" not in text and "M83" in text
    moves = read_gcode(a)
    sim = simulate(moves, ZMap(_dome(), H), SimulationParams(interior_margin_mm=1.0))
    assert sim.report["interior"]["uncovered_share"] == 0.0


def test_a_top_the_head_cannot_reach_is_sliced_hybrid_or_refused_when_conformal_is_required(tmp_path, capsys):
    y, x = np.mgrid[0:41, 0:41] * H
    spike = np.where(np.hypot(x - 4, y - 4) < 1.0, 4.0, 1.0)  # a 3 mm post: no cone reaches its foot
    path = tmp_path / "post.npy"
    np.save(path, spike)
    out, rep, png = tmp_path / "post.gcode", tmp_path / "post.json", tmp_path / "post.png"
    args = ["slice", str(path), "--spacing", str(H), "-o", str(out), "--json", str(rep), "--quiet",
            "--toolhead", "none"]
    assert main(args + ["--require-conformal"]) == 3
    err = capsys.readouterr().err
    assert "unprintable" in err and "cone half-angle" in err
    assert not out.exists() and not rep.exists()
    # By default: planar top layers around the post's foot, where the cone keeps the tip away; shells elsewhere.
    assert main(args + ["--plot", str(png)]) == 0
    report = json.loads(rep.read_text())
    regions = report["top_regions"]
    assert report["printable"] is False and 0 < report["unreachable_fraction"] < 0.5
    assert 0.3 < regions["conformal_share"] < 1.0 and set(regions["planar_by_part_mm2"]) <= {"cone", "small region"}
    assert regions["planar_by_part_mm2"]["cone"] > 0 and report["self_check"]["collisions"] == 0
    assert "% conformal shells" in capsys.readouterr().out and png.read_bytes()[:4] == b"\x89PNG"
    # Planar layers rise beside the post to its top (4 mm: 20 layers); shelled, the body stops 3 shells lower.
    assert report["layers"] == 20
    # With --allow-unprintable the shells cover the whole top on the C-space, off the design by the foot, where
    # their own level bead tops stand in the way of later runs: the self-check finds it, and nothing is written.
    out.unlink()
    rep.unlink()
    assert main(args + ["--allow-unprintable"]) == 4
    assert "collision:" in capsys.readouterr().err and not out.exists() and not rep.exists()
    with pytest.raises(SystemExit) as exc:  # one or the other
        main(args + ["--allow-unprintable", "--require-conformal"])
    assert exc.value.code == 2 and "not allowed with" in capsys.readouterr().err


@pytest.mark.parametrize("flags,named", [
    (["--layer-height", "0"], "--layer-height"),
    (["--layer-height", "nan"], "--layer-height"),
    (["--first-layer-height", "-0.2"], "--first-layer-height"),
    (["--first-layer-height", "0.6"], "--layer-height/--first-layer-height"),
    (["--skin-layers", "0"], "--skin-layers"),
    (["--skin-height", "0.02"], "--min-bead-height"),
    (["--min-bead-height", "0"], "--min-bead-height"),
    (["--max-bead-height", "0.5"], "--max-bead-height"),
    (["--width", "0"], "--width"),
    (["--perimeters", "-1"], "--perimeters"),
    (["--infill-density", "101"], "--infill-density"),
    (["--bottom-layers", "-2"], "--bottom-layers"),
    (["--support-layers", "-1"], "--support-layers"),
    (["--lambda-max", "0"], "--lambda-max"),
    (["--tol", "-1"], "--tol"),
    (["--reach-tol", "0"], "--reach-tol"),
    (["--skin-angle", "inf"], "--skin-angle"),
    (["--z-hop", "0"], "--z-hop"),
    (["--feed", "0"], "--feed"),
    (["--travel-feed", "-5"], "--travel-feed"),
    (["--retract", "-1"], "--retract"),
    (["--retract-min-travel", "-1"], "--retract-min-travel"),
    (["--top-tol", "0"], "--top-tol"),
    (["--offset", "1"], "--offset"),
    (["--printer", "no-such-printer"], "--printer"),
])
def test_every_bad_option_exits_2_naming_it_and_writes_nothing(tmp_path, surface, capsys, flags, named):
    out, rep = tmp_path / "x.gcode", tmp_path / "x.json"
    assert main(["slice", surface, "--spacing", str(H), "-o", str(out), "--json", str(rep), "--quiet"] + flags) == 2
    err = capsys.readouterr().err
    assert named in err
    assert not out.exists() and not rep.exists()


@pytest.mark.parametrize("flags", [["--infill-pattern", "honeycomb"], ["--top-pattern", "spiral"],
                                   ["--skin-layers", "2.5"], ["--perimeters", "x"]])
def test_choices_and_integers_are_checked_by_the_parser(tmp_path, surface, flags):
    with pytest.raises(SystemExit) as exc:
        main(["slice", surface, "-o", str(tmp_path / "x.gcode"), "--quiet"] + flags)
    assert exc.value.code == 2
    assert not (tmp_path / "x.gcode").exists()


def test_surface_below_the_bed_is_refused(tmp_path, capsys):
    path = tmp_path / "low.npy"
    np.save(path, np.full((21, 21), -1.0))
    assert main(["slice", str(path), "-o", str(tmp_path / "x.gcode"), "--quiet"]) == 2
    assert "bed" in capsys.readouterr().err
    assert not (tmp_path / "x.gcode").exists()


def test_fall_line_top_is_smoother_than_the_raster(tmp_path, surface):
    rms = {}
    for pattern in ("raster", "fall-line"):
        out, rep = tmp_path / f"{pattern}.gcode", tmp_path / f"{pattern}.json"
        assert main(["slice", surface, "--spacing", str(H), "-o", str(out), "--json", str(rep), "--quiet",
                     "--top-pattern", pattern]) == 0
        check = json.loads(rep.read_text())["self_check"]
        assert check["collisions"] == 0 and check["top_interior"]["uncovered_share"] == 0.0
        rms[pattern] = check["top_interior"]["rms_mm"]
        assert ";TYPE:Top solid infill\n" in out.read_text()
    # no cross-slope under a fall line: the raster's sawtooth is gone (measured 0.0079 against 0.0198 mm)
    assert rms["fall-line"] < 0.5 * rms["raster"]


@pytest.mark.parametrize("min_travel", [0.0, 2.0])
def test_only_travels_as_long_as_the_retract_min_travel_are_retracted(tmp_path, surface, min_travel):
    out, rep = tmp_path / "part.gcode", tmp_path / "part.json"
    assert main(["slice", surface, "--spacing", str(H), "-o", str(out), "--json", str(rep), "--quiet",
                 "--retract-min-travel", str(min_travel)]) == 0
    lines = out.read_text().splitlines()
    report = json.loads(rep.read_text())
    retract = [k for k, line in enumerate(lines) if line.endswith("; retract")]
    restore = [k for k, line in enumerate(lines) if line.endswith("; restore")]
    first = lines.index(";LAYER_CHANGE")
    restores = [k for k in restore if k > first]
    parts = [k for k in retract if first < k < max(restores, default=-1)]  # not the end code's
    assert len(parts) == len(restores) == report["retractions"]
    # the XY travelled between each retract and its restore; and between runs not retracted, the travels
    moves = read_gcode(out)
    xy = np.hypot(*(moves.end_mm - moves.start_mm)[:, :2].T)
    travel = ~moves.extruding & (moves.line > first)
    gaps = np.flatnonzero(np.diff(moves.extruding.astype(int)) == -1) + 1  # first travel move after each run
    lengths, retracted = [], []
    for g in gaps:
        end = g
        while end < len(xy) and travel[end]:
            end += 1
        if end < len(xy) and moves.line[g] > first:
            lengths.append(xy[g:end].sum())
            retracted.append(any(moves.line[g - 1] < k + 1 < moves.line[end] for k in parts))  # lines are 1-based
    lengths, retracted = np.array(lengths), np.array(retracted)
    assert retracted.sum() == len(parts)
    assert np.all(lengths[retracted] >= min_travel - 1e-3) and np.all(lengths[~retracted] < min_travel + 1e-3)
    if min_travel > 0:
        assert (~retracted).any()  # the short hops between neighbouring runs go unretracted
    else:
        assert retracted.all()


def test_every_slice_is_self_checked_and_a_collision_is_an_error_writing_nothing(tmp_path, surface, capsys,
                                                                                  monkeypatch):
    import nozzlepath.cli.slice as slice_cli

    calls = []
    real = slice_cli.self_check

    def fake_check(*args, **kwargs):
        calls.append(1)
        found = real(*args, **kwargs)
        return dict(found, collisions=7, worst={"penetration_mm": 0.2331, "kind": "extruding", "line": 108452})

    monkeypatch.setattr(slice_cli, "self_check", fake_check)
    out, rep = tmp_path / "part.gcode", tmp_path / "part.json"
    assert main(["slice", surface, "--spacing", str(H), "-o", str(out), "--json", str(rep), "--quiet",
                 "--toolhead", "none"]) == 4
    assert calls == [1]  # a printable top, checked all the same
    err = capsys.readouterr().err
    assert "collision:" in err and "found 7 moves" in err and "0.233 mm" in err and "line 108452" in err
    assert not out.exists() and not rep.exists()
    monkeypatch.setattr(slice_cli, "self_check", real)
    assert main(["slice", surface, "--spacing", str(H), "-o", str(out), "--quiet", "--toolhead", "none"]) == 0
