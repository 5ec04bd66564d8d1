"""The written G-code, checked independently of the planner's code paths.

The file is parsed with the third-party ``gcodeparser`` package; every move is sampled densely
and compared with the brute-force C-space of ``tests/reference.py`` (all samples, all nozzle parts).
"""

import dataclasses
import math
import re

import numpy as np
import pytest
from gcodeparser import parse_gcode_lines
from reference import brute_cspace_points

from nozzlepath import GCodeError, Nozzle, ParameterError, ZMap, nl_surface
from nozzlepath.gcode.write import gcode_text
from nozzlepath.paths.toolpath import MachineParams, PlanParams
from nozzlepath.paths.top.planner import plan

SQRT3 = math.sqrt(3)


def read_moves(text):
    """Moves as dicts: kind ('G0'/'G1'), start and end (x, y, z), de; E mode from M82/M83."""
    pos = np.full(3, np.nan)
    e, relative, moves = 0.0, False, []
    for line in parse_gcode_lines(text):
        cmd = line.command
        if cmd == ("M", 83):
            relative = True
        elif cmd == ("M", 82):
            relative = False
        elif cmd == ("G", 92):
            e = float(line.params.get("E", e))
        elif cmd in (("G", 0), ("G", 1)):
            end = pos.copy()
            for k, axis in enumerate("XYZ"):
                if axis in line.params:
                    end[k] = float(line.params[axis])
            de = 0.0
            if "E" in line.params:
                v = float(line.params["E"])
                de = v if relative else v - e
                e = e + v if relative else v
            moves.append({"kind": f"G{cmd[1]}", "start": pos.copy(), "end": end, "de": de, "e": e})
            pos = end
    return moves


def commands(text):
    return {f"{ln.command[0]}{ln.command[1]}" for ln in parse_gcode_lines(text)}


def check_against_brute_force(text, z, h, nozzle, tol, rate):
    """Every move sampled every h/8 against the brute-force C-space; returns the worst extrusion gouge."""
    res_xy = nozzle.cone_slope * math.sqrt(2) * 0.0005  # XY rounded to 0.001 mm moves the C-space this much
    worst = -np.inf
    moves = read_moves(text)
    assert moves and all(np.isfinite(m["end"]).all() for m in moves[1:])  # [0]: G0 Z to the safe height
    e_prev = 0.0
    for m in moves:
        a, b = m["start"], m["end"]
        assert m["e"] >= e_prev - 1e-12, "E never decreases"
        e_prev = m["e"]
        if m["kind"] == "G0":
            assert m["de"] == 0.0, "G0 never extrudes"
        if not np.isfinite(a).all():
            continue  # the first move: from the unknown start to the safe height
        if m["kind"] == "G1" and m["de"] == 0.0 and np.array_equal(a, b):
            continue
        n = max(2, int(math.ceil(np.hypot(*(b - a)[:2]) / (h / 8))) + 1)
        q = a + (b - a) * np.linspace(0, 1, n)[:, None]
        exact = brute_cspace_points(z, h, nozzle, q[:, 1] / h, q[:, 0] / h)
        below = np.nan_to_num(exact - q[:, 2], nan=-np.inf)
        if m["kind"] == "G1":
            assert m["de"] > 0
            dl = np.linalg.norm(b - a)
            assert abs(m["de"] - dl * rate) <= 1e-5 + rate * SQRT3 * 0.001, "dE is eq. 2 of the rounded move"
            assert below.max() <= tol + res_xy, "extrusion never below the exact C-space by more than tol"
            worst = max(worst, below.max())
        else:
            assert below.max() <= res_xy, "travel never below the exact C-space"
    return worst


def cap(n=41, h=0.25, r=12.0):
    y, x = np.mgrid[0:n, 0:n] * h
    c = (n - 1) * h / 2
    return np.sqrt(r**2 - (x - c) ** 2 - (y - c) ** 2), h


def holed_wave(n=41, h=0.25):
    y, x = np.mgrid[0:n, 0:n] * h
    z = 2 + 0.6 * np.sin(x / 1.7) * np.cos(y / 2.3)
    z[(x - 6) ** 2 + (y - 4) ** 2 < 1.6**2] = np.nan
    return z, h


def posts(n=41, h=0.25):
    y, x = np.mgrid[0:n, 0:n] * h
    z = 1 + 0.03 * x
    z[(x - 5) ** 2 + (y - 5) ** 2 < 0.6**2] = 3.5
    return z, h


CASES = [
    ("cap", cap, Nozzle(), PlanParams()),
    ("wave-hole-block", holed_wave,
     Nozzle(tip_diameter_mm=0.3, body_diameter_mm=5.0, block_size_mm=(8.0, 6.0), block_height_mm=3.0),
     PlanParams(angle_deg=30.0, pattern="zigzag", allow_unprintable=True)),
    ("posts", posts, Nozzle(half_angle_deg=30), PlanParams(angle_deg=-60.0, allow_unprintable=True,
                                                          lambda_max_mm=1.0)),
]


@pytest.mark.parametrize("name, make, nozzle, params", CASES, ids=[c[0] for c in CASES])
def test_every_move_against_the_brute_force_c_space(name, make, nozzle, params):
    z, h = make()
    tp = plan(ZMap(z, h), nozzle, params)
    text = gcode_text(tp)
    rate = nozzle.aperture_mm**2 / nozzle.filament_diameter_mm**2
    worst = check_against_brute_force(text, z, h, nozzle, params.tol_mm, rate)
    assert -0.05 < worst  # the lines do follow the C-space closely
    assert commands(text) <= {"G0", "G1", "G21", "G90", "M82", "G92"}
    assert len(read_moves(text)) >= tp.n_points


def test_relative_e_matches_absolute_e():
    z, h = cap()
    tp = plan(ZMap(z, h), Nozzle())
    absolute = read_moves(gcode_text(tp))
    rel_text = gcode_text(tp, MachineParams(relative_e=True))
    relative = read_moves(rel_text)
    assert "M83" in commands(rel_text) and "M82" not in commands(rel_text)
    assert [m["e"] for m in relative] == pytest.approx([m["e"] for m in absolute], abs=1e-9)
    assert relative[-1]["e"] == pytest.approx(tp.e_total, abs=1e-5)


def test_retraction_is_restored_before_extruding_again():
    z, h = holed_wave()
    r = 0.8
    moves = read_moves(gcode_text(plan(ZMap(z, h), Nozzle(), PlanParams(allow_unprintable=True)),
                                  MachineParams(retract_mm=r)))
    pulls = [m for m in moves if m["kind"] == "G1" and np.array_equal(m["start"], m["end"])]
    assert pulls and len(pulls) % 2 == 0
    assert [m["de"] for m in pulls] == pytest.approx([-r, r] * (len(pulls) // 2), abs=1e-5)
    kinds = "".join("0" if m["kind"] == "G0" else "1" for m in moves)
    groups = [g.span() for g in re.finditer("0+", kinds)]
    assert len(groups) >= 3
    for a, b in groups[1:-1]:  # every travel between passes: retract before, restore after
        assert moves[a - 1]["de"] == pytest.approx(-r, abs=1e-5)
        assert moves[b]["de"] == pytest.approx(r, abs=1e-5)


def test_offsets_header_footer_and_format():
    z, h = cap()
    tp = plan(ZMap(z, h, origin_mm=(3.0, -2.0)), Nozzle())
    plain = gcode_text(tp)
    m = MachineParams(offset_mm=(100.0, 50.0), z_offset_mm=0.25, header="M104 S210\nG28", footer="M84",
                      feed_mm_min=900, travel_feed_mm_min=4800)
    placed = gcode_text(tp, m)
    lines = placed.splitlines()
    assert lines[1] == "; nozzlepath placement: offset_mm=100.000000,50.000000 z_offset_mm=0.250000"
    assert lines[2:4] == ["M104 S210", "G28"] and lines[-1] == "M84"
    assert lines.index("G28") < lines.index("G21 ; millimetres") < lines.index("G92 E0 ; reset extruder")
    a, b = read_moves(plain), read_moves(placed)
    assert min(m["end"][0] for m in a[1:]) == pytest.approx(0.0, abs=1e-3)  # grid x = 3 is G-code X = 0
    for p, q in zip(a[1:], b[1:], strict=True):
        # node (0, 0) sits at (3, -2) on the grid, at (0, 0) in plain G-code and at (100, 50) when placed
        assert q["end"][:2] == pytest.approx(p["end"][:2] + np.array([100.0, 50.0]), abs=1.01e-3)
        assert q["end"][2] == pytest.approx(p["end"][2] + 0.25, abs=1.01e-3)
    feeds = {int(ln.params["F"]) for ln in parse_gcode_lines(placed) if "F" in ln.params}
    assert feeds == {900, 4800}
    for word in re.findall(r"\b[XYZ]-?\d+\.\d+", placed):
        assert len(word.split(".")[1]) == 3
    for word in re.findall(r"\bE-?\d+\.\d+", placed):
        assert len(word.split(".")[1]) == 5
    assert not re.search(r"nan|inf", placed.lower().replace("info", ""))
    assert "-0.000" not in placed


def test_g_code_is_deterministic_and_refuses_non_finite_values():
    z, h = holed_wave()
    zm = ZMap(z, h)
    nls = nl_surface(zm, Nozzle())
    params = PlanParams(angle_deg=15, allow_unprintable=True)
    assert gcode_text(plan(nls, params=params)) == gcode_text(plan(ZMap(z, h), Nozzle(), params))
    tp = plan(nls, params=params)
    bad = dataclasses.replace(tp.passes[0], points=np.where(np.arange(3) == 2, np.nan, tp.passes[0].points))
    with pytest.raises(GCodeError, match="NaN"):
        gcode_text(dataclasses.replace(tp, passes=(bad,) + tp.passes[1:]))


def test_shared_peaks_g_code_against_brute_force_on_a_subsample(tmp_path, shared):
    """peaks planned with --allow-unprintable: 1500 random points on the moves against the brute force."""
    from nozzlepath.cli import main

    z = shared("peaks")
    h, nozzle, tol = 0.1, Nozzle(), 0.01
    path = tmp_path / "peaks.npy"
    np.save(path, z)
    out = tmp_path / "peaks.gcode"
    assert main(["plan", str(path), "-o", str(out), "--allow-unprintable", "--quiet", "--printer", "none"]) == 0
    moves = [m for m in read_moves(out.read_text()) if np.isfinite(m["start"]).all()]
    rng = np.random.default_rng(7)
    reach = int(math.ceil(nozzle.reach_radius_mm / h)) + 1
    res_xy = nozzle.cone_slope * math.sqrt(2) * 0.0005
    for k in rng.choice(len(moves), size=1500, replace=False):
        m = moves[k]
        q = m["start"] + (m["end"] - m["start"]) * rng.uniform()
        qi, qj = q[1] / h, q[0] / h
        i0, j0 = max(int(qi) - reach, 0), max(int(qj) - reach, 0)
        win = z[i0:int(qi) + reach + 2, j0:int(qj) + reach + 2]  # every sample the nozzle can touch
        exact = brute_cspace_points(win, h, nozzle, np.array([qi - i0]), np.array([qj - j0]))[0]
        allowed = tol + res_xy if m["kind"] == "G1" and m["de"] > 0 else res_xy
        assert q[2] >= exact - allowed, (m, q, exact)


def _past_the_checks(params, **fields):
    """``params`` with ``fields`` set as they are, bypassing its range checks (a value that got past them)."""
    for name, value in fields.items():
        object.__setattr__(params, name, value)
    return params


@pytest.mark.parametrize("cls, field", [(MachineParams, "z_offset_mm"), (PlanParams, "clearance_mm")])
def test_numbers_beyond_any_printer_are_refused_by_the_parameters(cls, field):
    with pytest.raises(ParameterError, match=f"{field} must be in"):
        cls(**{field: 1e308})


@pytest.mark.parametrize("machine, params", [
    (_past_the_checks(MachineParams(), z_offset_mm=1e308), PlanParams()),  # Z + offset overflows when rounded up
    (MachineParams(), _past_the_checks(PlanParams(), clearance_mm=1e308)),  # travel height rounds up to inf
])
def test_numbers_that_overflow_are_refused_not_written_as_inf(machine, params):
    """The writer's own guard, behind the parameters' range checks."""
    z, h = cap()
    tp = plan(ZMap(z, h), Nozzle(), params)
    with pytest.raises(GCodeError, match="non-finite"):
        gcode_text(tp, machine)


@pytest.mark.parametrize("kwargs, word", [
    ({"relative_e": "no"}, "relative_e"), ({"relative_e": 1}, "relative_e"), ({"feed_mm_min": 0}, "feed_mm_min"),
    ({"retract_mm": -1}, "retract_mm"), ({"offset_mm": (1.0,)}, "offset_mm"), ({"header": 5}, "header"),
])
def test_bad_machine_params_are_refused_with_the_name(kwargs, word):
    with pytest.raises(ParameterError, match=word):
        MachineParams(**kwargs)
