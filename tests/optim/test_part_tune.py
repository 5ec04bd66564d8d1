"""The whole-part tuner: each named constraint of the GP binding on a case built for it, refusals naming the
constraint with numbers, determinism, the time split, the top gap reaching the slicer, and the CLI's bad input."""

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from nozzlepath.errors import ParameterError
from optim.model import InfeasibleError
from optim.part_model import CONSTRAINT_GROUPS, MAX_LAYER_SHARE, PartData, PartModel, check_feasible

BASE = PartData(body_var_s=250.0, body_fixed_s=900.0, inner_s=70.0, top_s=160.0, inner_shells=1,
                rms_floor_mm=0.001, k_rms=0.4, p99_floor_mm=0.0001, k_p99=0.9, rms_mm=0.0045, p99_mm=0.02,
                scallop_mm=0.0045, kappa_max_per_mm=0.05, width_mm=0.45, nozzle_mm=0.4, min_bead_mm=0.05,
                min_layer_mm=0.07, lambda_cap_mm=2.0, feed_mm_s=45.0, flow_mm3_s=11.0, segments_per_s=200.0)


@pytest.fixture(scope="module")
def model():
    return PartModel()


def solve(model, **changes):
    return model.solve(dataclasses.replace(BASE, **changes))


def test_base_case_is_the_analytic_optimum(model):
    sol = solve(model)
    # time wants every height thin but the body's, every gap wide: the bounds the docstring names
    assert sol.body_layer_mm == pytest.approx(MAX_LAYER_SHARE * 0.4 - 0.05, rel=1e-4)
    assert sol.max_bead_mm == pytest.approx(MAX_LAYER_SHARE * 0.4, rel=1e-4)
    assert sol.skin_mm == pytest.approx(0.07, rel=1e-4)
    assert sol.top_gap_mm == pytest.approx(0.45 - 0.07, rel=1e-4)
    assert sol.top_tol_mm == pytest.approx((0.0045 - 0.001) / 0.4, rel=1e-4)
    assert sol.lambda_max_mm == pytest.approx(2.0, rel=1e-4)
    expected = 250 / sol.body_layer_mm + 900 + 70 / sol.inner_spacing_mm + 160 / sol.top_gap_mm
    assert sol.time_s == pytest.approx(expected, rel=1e-6)
    assert sol.rms_mm == pytest.approx(0.0045, rel=1e-4)


# group -> changes to BASE that make it bind
CASES = {
    "rms": {},
    "p99": {"p99_mm": 0.003},
    "scallop": {"kappa_max_per_mm": 0.5, "scallop_mm": 0.005},
    "flat_top": {},
    "inner_spacing": {},
    "bead_range": {},
    "bead_aspect": {},
    "min_layer": {},
    "volumetric_flow": {"flow_mm3_s": 3.0},
    "lambda_cap": {},
}


@pytest.mark.parametrize("group", sorted(CASES))
def test_each_constraint_binds_on_its_case(model, group):
    assert group in solve(model, **CASES[group]).active


def test_segment_rate_binds_where_the_target_leaves_no_room(model):
    d = dataclasses.replace(BASE, kappa_max_per_mm=1.0)
    target = d.rms_floor_mm + d.k_rms * d.min_tol_mm * 1.00001
    sol = model.solve(dataclasses.replace(d, rms_mm=target))
    assert "segment_rate" in sol.active and "rms" in sol.active
    with pytest.raises(InfeasibleError, match=r"rms: .*segment rate needs a top tol >= 0.0063") as exc:
        model.solve(dataclasses.replace(d, rms_mm=d.rms_floor_mm + d.k_rms * d.min_tol_mm * 0.9))
    assert exc.value.constraint == "rms"


def test_volumetric_flow_bounds_the_thickest_bead(model):
    sol = solve(model, **CASES["volumetric_flow"])
    assert sol.max_bead_mm == pytest.approx(3.0 / (45.0 * 0.45), rel=1e-4)
    assert sol.body_layer_mm == pytest.approx(3.0 / (45.0 * 0.45) - 0.05, rel=1e-4)


def test_no_inner_shell_drops_its_time(model):
    one = solve(model, inner_shells=0)
    two = solve(model, inner_shells=1)
    assert one.time_s == pytest.approx(two.time_s - 70 / two.inner_spacing_mm, rel=1e-4)


@pytest.mark.parametrize("changes, name, text", [
    ({"rms_mm": 0.0009}, "rms", "0.0009 mm is at or below what this part leaves"),
    ({"p99_mm": 0.0001}, "p99", "p99 target 0.0001 mm is at or below"),
    ({"flow_mm3_s": 1.0}, "volumetric_flow", "at most 0.04938 mm tall"),
    ({"nozzle_mm": 0.15}, "bead_range", "at most 0.1125 mm"),
])
def test_infeasible_targets_name_the_constraint_and_numbers(model, changes, name, text):
    d = dataclasses.replace(BASE, **changes)
    with pytest.raises(InfeasibleError, match=text) as exc:
        check_feasible(d)
    assert exc.value.constraint == name
    with pytest.raises(InfeasibleError):
        model.solve(d)


def test_the_same_data_gives_the_same_solution(model):
    a, b = solve(model), PartModel().solve(BASE)
    for f in ("body_layer_mm", "skin_mm", "max_bead_mm", "top_gap_mm", "top_tol_mm", "inner_spacing_mm", "time_s"):
        assert getattr(a, f) == pytest.approx(getattr(b, f), rel=1e-9)
    assert a.active == b.active


def test_every_group_is_named():
    assert set(CASES) | {"segment_rate"} == set(CONSTRAINT_GROUPS)


def test_params_refuse_bad_values():
    from optim.part_tune import PartTuneParams

    with pytest.raises(ParameterError, match="rms_mm"):
        PartTuneParams(rms_mm=-1.0)
    with pytest.raises(ParameterError, match="shells"):
        PartTuneParams(shells=(0,))
    with pytest.raises(ParameterError, match="flow_mm3_s"):
        PartTuneParams(flow_mm3_s=0.0)


@pytest.fixture(scope="module")
def bump():
    from nozzlepath.surface.zmap import load_zmap

    return load_zmap("tests/data/bump.npy")


def test_time_shares_add_up_to_the_motion_model(bump):
    from nozzlepath.cli.slice import DEFAULT_MACHINE
    from nozzlepath.cspace.nozzle import Nozzle
    from nozzlepath.gcode.motion import estimate_gcode
    from nozzlepath.gcode.printer import builtin_printer
    from nozzlepath.paths.part.slice_params import SliceParams
    from optim.part_time import measure

    printer = builtin_printer("ender3")
    m = measure(bump, Nozzle(), SliceParams(z_hop_mm=printer.z_hop_mm), DEFAULT_MACHINE, printer)
    assert m.shares.total_s == pytest.approx(m.time_s, rel=1e-9)
    assert m.time_s == pytest.approx(estimate_gcode(m.gcode, printer.limits).total_s, rel=1e-9)
    assert len(m.shares.inner_s) == 2 and min(m.shares.inner_s) > 0 and m.shares.top_s > 0
    assert m.shares.body_var_s > 0 and m.shares.body_fixed_s > 0


def test_top_gap_reaches_the_top_shell(bump):
    from nozzlepath.cspace.nozzle import Nozzle
    from nozzlepath.paths.part.slice import slice_part
    from nozzlepath.paths.part.slice_params import SliceParams

    lengths = {}
    for gap in (0.35, 0.175):
        part = slice_part(bump, Nozzle(), SliceParams(top_gap_mm=gap))
        lengths[gap] = sum(r.length_mm for r in part.runs if r.feature == "top_skin")
    assert 1.6 < lengths[0.175] / lengths[0.35] < 2.4  # half the gap, about twice the path


def test_slice_params_refuse_a_top_gap_wider_than_the_bead():
    from nozzlepath.paths.part.slice_params import SliceParams

    with pytest.raises(ParameterError, match="top_gap_mm"):
        SliceParams(top_gap_mm=0.5)
    with pytest.raises(ParameterError, match="top_gap_mm"):
        SliceParams(top_gap_mm=0.0)


def _tune(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "optim.tune", *args], capture_output=True, text=True, cwd=cwd)


@pytest.mark.parametrize("args, flag", [
    (["--slice", "--printer", "none"], "--printer"),
    (["--slice", "--printer", "ender3", "--target-rms", "-1"], "--target-rms"),
    (["--target-rms", "0.004"], "--slice"),
    (["--slice", "--printer", "ender3", "--quality", "superb"], "--quality"),
    (["--slice", "--printer", "ender3", "--gcode", "x.txt"], "--gcode"),
])
def test_cli_bad_input(tmp_path, args, flag):
    out = tmp_path / "r.json"
    r = _tune("tests/data/bump.npy", *args, "--json", str(out))
    assert r.returncode == 2, r.stderr
    assert flag in r.stderr
    assert not out.exists()


def test_cli_infeasible_target_exit_2_names_the_constraint(tmp_path):
    out = tmp_path / "r.json"
    r = _tune("tests/data/bump.npy", "--slice", "--printer", "ender3", "--target-rms", "0.0001", "--json", str(out))
    assert r.returncode == 2
    assert "rms: the top interior rms target 0.0001 mm" in r.stderr
    assert not out.exists()


def test_cli_tunes_verifies_and_reports(tmp_path):
    out, g = tmp_path / "r.json", tmp_path / "r.gcode"
    r = _tune("tests/data/bump.npy", "--slice", "--printer", "mk3s", "--quality", "draft", "--json", str(out),
              "--gcode", str(g))
    assert r.returncode in (0, 4), r.stderr
    rep = json.loads(out.read_text())
    assert rep["targets_met"] == (r.returncode == 0)
    assert math.isclose(rep["targets"]["top_rms_mm"], 0.010)
    assert "predicted" in rep and "measured" in rep and g.stat().st_size > 0
    assert rep["measured"]["top_rms_mm"] > 0 and np.isfinite(rep["measured"]["print_time_s"])
    assert "verified" in r.stdout


def _slice(*args):
    return subprocess.run([sys.executable, "-m", "nozzlepath", "slice", "tests/data/bump.npy", *args],
                          capture_output=True, text=True)


def test_slice_with_a_target_slices_the_tuners_choice(tmp_path):
    g, out = tmp_path / "b.gcode", tmp_path / "b.json"
    r = _slice("-o", str(g), "--json", str(out), "--printer", "ender3", "--quality", "draft", "--quiet")
    assert r.returncode == 0, r.stderr
    rep = json.loads(out.read_text())
    choice = rep["tuned"]["choice"]
    assert rep["shells"] == choice["skin_layers"]
    assert rep["layer_tops_mm"][1] - rep["layer_tops_mm"][0] == pytest.approx(
        (rep["layers"] - 1) * choice["layer_height_mm"], abs=1e-6)
    assert rep["tuned"]["measured"]["top_rms_mm"] == pytest.approx(rep["self_check"]["top_interior"]["rms_mm"],
                                                                   rel=1e-9)


@pytest.mark.parametrize("args, text", [
    (["--printer", "none", "--target-rms", "0.004"], "--printer"),
    (["--printer", "ender3", "--target-rms", "0"], "--target-rms"),
    (["--printer", "ender3", "--target-rms", "0.004", "--quality", "fine"], "--quality"),
])
def test_slice_target_bad_input(tmp_path, args, text):
    g = tmp_path / "b.gcode"
    r = _slice("-o", str(g), *args)
    assert r.returncode == 2 and text in r.stderr, r.stderr
    assert not g.exists()


def test_fit_error_runs_through_the_last_two_slices():
    import doctest

    from optim import part_tune
    from optim.part_tune import fit_error

    assert doctest.testmod(part_tune, optionflags=doctest.ELLIPSIS).failed == 0
    prior = (0.001, 0.5)
    assert fit_error(prior, []) == prior and fit_error(prior, [(0.003, 0.9)]) == prior
    floor, slope = fit_error(prior, [(0.001, 0.5), (0.003, 0.0024), (0.008, 0.0034)])
    for t, m in ((0.003, 0.0024), (0.008, 0.0034)):
        assert floor + slope * t == pytest.approx(m, rel=1e-9)
    # tols too close for a slope: the prior's slope through the last slice
    floor, slope = fit_error(prior, [(0.005, 0.004), (0.0055, 0.0045)])
    assert slope == 0.5 and floor == pytest.approx(0.0045 - 0.5 * 0.0055)
    # an error falling with the tol: slope 0, the last slice's error
    assert fit_error(prior, [(0.003, 0.004), (0.008, 0.003)]) == (0.003, 0.0)
    # a line that would cross zero: through the origin and the last slice
    floor, slope = fit_error(prior, [(0.002, 0.0001), (0.004, 0.004)])
    assert floor == 0.0 and slope == pytest.approx(1.0)


def _synthetic_part(monkeypatch, law):
    """A tuner result calibrated on a synthetic reference, and ``measure`` replaced by ``law`` (top tol ->
    (RMS, p99)) with the model's own time: the verification loop alone."""
    from nozzlepath.cli.slice import DEFAULT_MACHINE
    from nozzlepath.gcode.printer import builtin_printer
    from nozzlepath.paths.part.slice_params import SliceParams
    from optim import part_tune
    from optim.part_time import Measured, TimeShares

    def fake(zmap, nozzle, params, machine, printer):
        rms, p99 = law(params.top_tol_mm)
        s = params.stair
        shares = TimeShares(300.0 * 0.2 / s.layer_mm, 900.0, (80.0,) * (s.skin_layers - 1),
                            160.0 * 0.35 / (params.top_gap_mm or 0.35))
        return Measured(shares.total_s, shares, rms, p99, 0.0, 1, 0.0, "", {"features": {}})

    monkeypatch.setattr(part_tune, "measure", fake)
    base = SliceParams()
    cal = part_tune.Calibration(base, fake(None, None, base, None, None), 0.05)
    printer = builtin_printer("ender3")
    result = part_tune.tune_part(None, None, printer, DEFAULT_MACHINE, part_tune.PartTuneParams(rms_mm=0.0045),
                                 base=base, calibration=cal)
    return part_tune.verify_part(result, None, None, printer, DEFAULT_MACHINE)


def test_verify_refits_a_conservative_prediction_per_part(monkeypatch):
    # this part's error grows half as fast with the tol as the dome's prior says: the first choice meets the
    # target with room, 10 % or more off its prediction; the refit through this part's slices takes the room
    check = _synthetic_part(monkeypatch, lambda t: (0.0012 + 0.2 * t, 0.002 + 0.4 * t))
    first, last = check.history[0], check.history[-1]
    assert abs(first["predicted_rms_mm"] - first["measured_rms_mm"]) > 0.1 * first["measured_rms_mm"]
    assert check.rounds >= 1 and not check.missed()
    assert check.errors()["top_rms"] <= 0.10
    assert last["top_tol_mm"] > first["top_tol_mm"]
    assert check.result.solution.top_tol_mm == last["top_tol_mm"]


def test_a_prior_that_leaves_no_tol_is_refitted_on_a_finer_reference(monkeypatch):
    # the reference's RMS (0.0101 mm at tol 0.003) puts the prior's floor (46 %) over the 0.0045 target; this part's
    # floor is 0.0005: the second reference at tol 0.001 finds the tol that meets it
    check = _synthetic_part(monkeypatch, lambda t: (0.0005 + 3.2 * t, 2 * (0.0005 + 3.2 * t)))
    assert check.result.observed and check.result.observed[0][1] == pytest.approx(0.001)
    assert not check.missed() and check.errors()["top_rms"] <= 0.10
    assert check.result.solution.top_tol_mm == pytest.approx((0.0045 - 0.0005) / 3.2, rel=1e-3)


def test_verify_reports_the_last_choice_that_met_the_targets(monkeypatch):
    # an error that jumps past the target above tol 0.008: the refit overshoots into it, and the reported choice is
    # the last verified slice that met the target, not that miss
    check = _synthetic_part(monkeypatch, lambda t: (0.0012 + 0.2 * t if t < 0.008 else 0.01, 0.004))
    assert len(check.history) == check.rounds + 1 >= 2
    assert check.history[-1]["measured_rms_mm"] == 0.01 or check.history[1]["measured_rms_mm"] == 0.01
    assert not check.missed() and check.measured.rms_mm <= 0.0045
    met = [r for r in check.history if r["measured_rms_mm"] <= 0.0045]
    assert check.result.solution.top_tol_mm == met[-1]["top_tol_mm"]


def test_the_segment_rate_is_the_top_shells_feeds():
    d = dataclasses.replace(BASE, kappa_max_per_mm=1.0)
    assert dataclasses.replace(d, top_feed_mm_s=d.feed_mm_s / 2).min_tol_mm == pytest.approx(d.min_tol_mm / 4)
    assert dataclasses.replace(d, top_feed_mm_s=None).min_tol_mm == d.min_tol_mm
