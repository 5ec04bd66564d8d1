"""Collision check against the deposited material, and over-fill: analytic posts, brute force, real files, CLI."""

import json
import math
import os

import numpy as np
import pytest
from face_reference import brute_release, brute_tops
from hypothesis import given, settings
from hypothesis import strategies as st

from nozzlepath.cli import main
from nozzlepath.cspace.nozzle import Nozzle
from nozzlepath.cspace.parts import Part
from nozzlepath.cspace.pyramid import envelope_height
from nozzlepath.cspace.toolhead import head_dict
from nozzlepath.deposit.bead import bead_profile_mm, edge_drop_mm
from nozzlepath.errors import ParameterError
from nozzlepath.gcode.printer import builtin_printer
from nozzlepath.gcode.read import parse_gcode, read_gcode
from nozzlepath.sim.collision import CollisionParams, excess_per_area_mm
from nozzlepath.sim.defaults import CONTACT_MM
from nozzlepath.sim.head_parts import part_kernels
from nozzlepath.sim.simulate import SimulationParams, beads_from_moves, simulate
from nozzlepath.surface.zmap import ZMap

DATA = os.path.join(os.path.dirname(__file__), "..", "data")
FILAMENT_AREA = math.pi / 4 * 1.75**2
CONE = Nozzle()  # point tip, 40 deg, 2 mm cone
COT = 1 / math.tan(math.radians(40))


class Writer:
    """G-code from a list of moves: ``bead(a, b, area)`` extrudes, ``go(p)`` travels; tracks line numbers."""

    def __init__(self):
        self.lines = ["G90", "M82", "G92 E0"]
        self.e = 0.0
        self.pos = None

    def go(self, p):
        self.lines.append(f"G0 X{p[0]:.6f} Y{p[1]:.6f} Z{p[2]:.6f}")
        self.pos = p
        return len(self.lines)

    def bead(self, a, b, area=0.08):
        if self.pos != a:
            self.go(a)
        self.e += area * math.dist(a, b) / FILAMENT_AREA
        self.lines.append(f"G1 X{b[0]:.6f} Y{b[1]:.6f} Z{b[2]:.6f} E{self.e:.9f}")
        self.pos = b
        return len(self.lines)

    def moves(self):
        return parse_gcode("\n".join(self.lines))


def post(w, top=5.0, layer=0.2, x=5.0, y=5.0):
    """A post: one 0.4 mm bead per layer at (x..x+0.4, y) up to ``top``; then up to 10 mm and off to x = 1."""
    for k in range(1, int(round(top / layer)) + 1):
        z = k * layer
        w.bead((x, y, z), (x + 0.4, y, z))
    w.go((x + 0.4, y, 10.0))
    w.go((1.0, y, 10.0))


def run(w, nozzle=CONE, n=101, **collision):
    zm = ZMap(np.zeros((n, n)), 0.1)
    return simulate(w.moves(), zm, SimulationParams(bead_width_mm=0.45), nozzle=nozzle,
                    collision=CollisionParams(**collision))


# ---------------------------------------------------------------- analytic cases


def test_a_travel_through_a_printed_post_is_flagged_at_its_line():
    w = Writer()
    post(w)
    line = w.go((1.0, 5.0, 1.0))  # the approach, clear of the post
    hit = w.go((9.0, 5.0, 1.0))  # straight through it, 4 mm below its top
    r = run(w).report["collisions"]
    assert r["collisions"] == 1 and r["travel_collisions"] == 1
    assert r["worst"]["line"] == hit and r["worst"]["line"] != line and r["worst"]["kind"] == "travel"
    assert r["worst"]["penetration_mm"] == pytest.approx(4.0, abs=1e-9)  # the tip itself at the top's level


def test_the_cone_beside_a_post_penetrates_by_its_top_minus_the_cone_height_there():
    w = Writer()
    post(w)
    w.go((1.0, 6.0, 3.0))
    w.go((9.0, 6.0, 3.0))  # 1 mm beside the bead's centre line: the nearest covered nodes are 0.8 mm away
    r = run(w).report["collisions"]
    assert r["collisions"] == 1
    h = float(beads_from_moves(w.moves(), SimulationParams(bead_width_mm=0.45)).height_mm[-1])
    # the top layer's nodes 0.1 and 0.2 mm off its centre line (the second on its rounded side), 0.9 and 0.8 mm away
    tops = {u: 5.0 - edge_drop_mm(u, 0.45, h) for u in (0.0, 0.1, 0.2)}
    assert tops[0.2] < tops[0.1] == tops[0.0] == 5.0
    expected = max(tops[u] - 3.0 - COT * (1.0 - u) for u in tops)
    assert r["worst"]["penetration_mm"] == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("dz, y, flagged", [(0.05, 5.0, False), (-0.05, 5.0, True), (3.0, 7.0, False),
                                            (-2.0, 7.2, False)])
def test_moves_above_or_out_of_reach_of_the_post_are_clean(dz, y, flagged):
    # (top + 0.05): above it; (top - 0.05): 0.05 into it; 2 mm beside it at 3 mm below: the cone (reach 1.68 mm
    # from the tip) misses the nodes 1.8 mm away.
    w = Writer()
    post(w)
    w.go((1.0, y, 5.0 + dz))
    w.go((9.0, y, 5.0 + dz))
    r = run(w).report["collisions"]
    assert (r["collisions"] == 1) is flagged


def test_a_heater_block_is_checked_too():
    w = Writer()
    post(w, top=3.0)
    w.go((1.0, 12.0, 10.0))
    down = w.go((1.0, 12.0, 0.5))  # 7 mm beside the post: only the block (10 mm deep, 2 mm up) reaches it
    along = w.go((9.0, 12.0, 0.5))
    block = Nozzle(block_size_mm=(20.0, 20.0), block_height_mm=2.0)
    result = run(w, nozzle=block, n=201)
    r = result.report["collisions"]
    assert r["collisions"] == 2 and r["worst"]["line"] == down and r["worst"]["kind"] == "vertical"
    moves = w.moves()
    k = int(np.flatnonzero(moves.line == along)[0])
    np.testing.assert_allclose(result.collision.penetration_mm[[k - 1, k]], 3.0 - 0.5 - 2.0, atol=1e-9)
    assert r["worst"]["part"] == "heater block" and r["by_part"]["heater block"] == 2
    assert sum(r["by_part"].values()) == r["collisions"]
    assert run(w, n=201).report["collisions"]["collisions"] == 0  # without the block


def test_tol_and_clearance_semantics():
    # A bead next to the previous one at the same height, and a travel over the layer at its height: clean;
    # the travel flags once it must keep a clearance, the extruding move once it sits below the layer by more
    # than tol.
    w = Writer()
    w.bead((2.0, 2.0, 0.2), (8.0, 2.0, 0.2))
    w.bead((8.0, 2.4, 0.2), (2.0, 2.4, 0.2))
    w.go((2.0, 2.2, 0.2))
    w.go((8.0, 2.2, 0.2))
    assert run(w).report["collisions"]["collisions"] == 0
    r = run(w, clearance_mm=0.1).report["collisions"]
    # the step over to the second bead and the two travels on the layer touch it (pen 0): closer than the
    # clearance, and no collision
    assert r["collisions"] == 0 and r["travels_within_clearance"] == 3 and r["worst"] is None
    low = Writer()
    low.bead((2.0, 2.0, 0.2), (8.0, 2.0, 0.2))
    low.bead((8.0, 2.1, 0.195), (2.0, 2.1, 0.195))  # 5 um below the first bead's top: within tol
    low.bead((2.0, 2.2, 0.18), (8.0, 2.2, 0.18))  # 15 um below the second's flat top (0.1 mm off it): over tol
    r = run(low).report["collisions"]
    assert r["extruding_collisions"] == 1 and r["worst"]["penetration_mm"] == pytest.approx(0.015, abs=1e-9)


def test_a_vertical_plunge_into_the_part_is_flagged_and_a_lift_is_not():
    w = Writer()
    post(w, top=1.0)
    w.go((5.2, 5.0, 3.0))  # lift straight up off the post's top
    assert run(w).report["collisions"]["collisions"] == 0
    w.go((5.2, 5.0, 0.5))  # back down, 0.5 mm into it
    r = run(w).report["collisions"]
    assert r["collisions"] == 1 and r["worst"]["kind"] == "vertical"
    assert r["worst"]["penetration_mm"] == pytest.approx(0.5, abs=1e-9)


# ---------------------------------------------------------------- brute force


def brute_penetration(moves, laid, nozzle, zm, k, samples=801):
    """max over t and nodes of D(p) - z(t) - T(p - q(t)), D the beads released before move k, each squeezed by the
    tip face while fresh; ``laid`` = (release, tops) of :func:`laid_tops`."""
    release, tops = laid
    before = release <= k
    if not before.any():
        return -np.inf
    top = np.nanmax(np.where(np.isnan(tops[before]), -np.inf, tops[before]), axis=0)
    i, j = np.nonzero(np.isfinite(top))
    px, py, pz = j * zm.spacing_mm, i * zm.spacing_mm, top[i, j]
    a, b = moves.start_mm[k], moves.end_mm[k]
    best = -np.inf
    for t in np.linspace(0.0, 1.0, samples):
        q = a + t * (b - a)
        best = max(best, float(np.max(pz - q[2] - envelope_height(nozzle, px - q[0], py - q[1], zm.spacing_mm))))
    return best


def laid_tops(moves, beads, nozzle, zm):
    """Each bead's release move and squeezed top (dense samples of the faces: tests/face_reference.py)."""
    release = brute_release(beads.move, beads.start_mm, beads.end_mm, len(moves), nozzle.tip_diameter_mm)
    return release, brute_tops(beads, release, nozzle.tip_radius_mm, zm)[0]


@settings(max_examples=8, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([CONE, Nozzle(tip_diameter_mm=0.6, half_angle_deg=30.0),
                                                   Nozzle(block_size_mm=(3.0, 2.0), block_height_mm=2.5,
                                                          block_offset_mm=(0.7, -0.4))]))
def test_penetration_matches_a_brute_force_over_nodes_and_dense_samples(seed, nozzle):
    rng = np.random.default_rng(seed)
    w = Writer()
    for _ in range(14):
        a = (*rng.uniform(2.0, 4.0, 2), float(rng.uniform(0.2, 1.5)))
        if w.pos is not None and rng.random() < 0.5:
            a = w.pos  # the run goes on
        b = (*rng.uniform(2.0, 4.0, 2), float(rng.uniform(0.2, 1.5)))
        if rng.random() < 0.6:
            w.bead(a, b)
        else:
            w.go(a)
            w.go(b)
    moves = w.moves()
    zm = ZMap(np.zeros((61, 61)), 0.1)
    result = simulate(moves, zm, SimulationParams(bead_width_mm=0.45), nozzle=nozzle)
    beads = beads_from_moves(moves, SimulationParams(bead_width_mm=0.45))
    pen, thr = result.collision.penetration_mm, result.collision.threshold_mm
    laid = laid_tops(moves, beads, nozzle, zm)
    for k in range(len(moves)):
        if not np.isfinite(thr[k]):
            continue
        ref = max(brute_penetration(moves, laid, nozzle, zm, k), thr[k])
        step = float(np.linalg.norm(moves.end_mm[k] - moves.start_mm[k])) / 800
        assert pen[k] >= ref - 1e-9 - (2e-4 if nozzle.tip_diameter_mm > 0 else 0)  # never misses what they see

        # and is no more than the samples' gap allows (the envelope is Lipschitz with the cone's slope, the
        # tip's height moves with the step) plus the split tolerance, except at jumps where a node enters the rim
        slack = (nozzle.cone_slope + 1.0) * step + 2e-4
        assert pen[k] <= ref + slack or nozzle.has_block or nozzle.tip_diameter_mm > 0


# ---------------------------------------------------------------- real files


@pytest.mark.parametrize("name, gcode, offset, z_offset", [
    ("bump", "bump_prusa_abs_e.gcode", (96.0, 96.0), -1.0),
    ("flat", "flat_prusa.gcode", (96.0, 96.0), -0.5),
    ("post", "post_prusa.gcode", (95.0, 95.0), 0.0),
])
@pytest.mark.parametrize("nozzle", [CONE, Nozzle(tip_diameter_mm=0.8),
                                    Nozzle(block_size_mm=(20.0, 16.0), block_height_mm=3.0)])
def test_prusaslicer_planar_files_are_clean(name, gcode, offset, z_offset, nozzle):
    """PrusaSlicer 2.5.0, 0.2 mm layers, no Z lift: travels graze the layer they print; post_prusa.gcode is a
    2 x 2 x 5 mm post on a 10 x 10 x 1 mm plate (made by tests/data/make_prusa_gcode.py)."""
    zm = ZMap(np.load(os.path.join(DATA, f"{name}.npy")), 0.1)
    r = simulate(read_gcode(os.path.join(DATA, gcode)), zm, SimulationParams(offset_mm=offset, z_offset_mm=z_offset),
                 nozzle=nozzle)
    c = r.report["collisions"]
    assert c["collisions"] == 0 and c["worst"] is None
    assert c["overfill"]["area_share"] == 0.0  # its infill's overlap with the perimeters stays under 50 %
    assert r.report["interior"]["uncovered_share"] == 0.0  # the mapping is right: the part is covered
    # a travel that must keep 0.1 mm off the material is what these files do not do
    frame = SimulationParams(offset_mm=offset, z_offset_mm=z_offset)
    tight = simulate(read_gcode(os.path.join(DATA, gcode)), zm, frame, collision=CollisionParams(clearance_mm=0.1))
    assert tight.report["collisions"]["travels_within_clearance"] > 0
    assert tight.report["collisions"]["collisions"] == 0


def test_nozzlepath_plan_output_is_clean(tmp_path):
    surface = os.path.join(DATA, "bump.npy")
    g = tmp_path / "bump.gcode"
    assert main(["plan", surface, "-o", str(g), "--quiet", "--printer", "none"]) == 0
    r = simulate(read_gcode(g), ZMap(np.load(surface), 0.1), SimulationParams(bead_width_mm=0.45))
    assert r.report["collisions"]["collisions"] == 0
    assert r.report["moves"]["extruding"] > 100


# ---------------------------------------------------------------- over-fill


def test_a_line_printed_twice_overfills_by_its_second_bead():
    w = Writer()
    for _ in range(2):
        w.bead((2.0, 5.0, 0.2), (8.0, 5.0, 0.2), area=0.0814)
    r = run(w)
    h = float(np.median(beads_from_moves(w.moves(), SimulationParams(bead_width_mm=0.45)).height_mm))
    u = np.arange(-2, 3) * 0.1  # the nodes across the bead
    thick = 2 * bead_profile_mm(u, 0.45, h) - h
    expected = 2 * thick.sum() / (h * u.size) - 1  # plastic of two beads over one slab of room
    share = r.collision.excess_per_area_mm  # absolute excess; the share is in the report's worst
    o = r.report["collisions"]["overfill"]
    assert o["worst_share"] == pytest.approx(expected, rel=1e-6)
    assert o["area_share"] > 0.9 and np.nanmax(share) > 0
    once = Writer()
    once.bead((2.0, 5.0, 0.2), (8.0, 5.0, 0.2), area=0.0814)
    assert run(once).report["collisions"]["overfill"]["worst_share"] == 0.0


def test_a_piled_plan_shows_its_overfill_and_a_plain_one_does_not(tmp_path):
    surface = os.path.join(DATA, "flat.npy")
    zm = ZMap(np.load(surface), 0.1)
    shares = {}
    for name, width in (("plain", "0.45"), ("piled", "0.1")):
        g = tmp_path / f"{name}.gcode"
        assert main(["plan", surface, "-o", str(g), "--quiet", "--printer", "none", "--width", width]) == 0
        r = simulate(read_gcode(g), zm, SimulationParams(bead_width_mm=0.45))
        shares[name] = r.report["collisions"]["overfill"]
    assert shares["piled"]["area_share"] > 0.9 and shares["piled"]["worst_share"] > 2.0
    assert shares["plain"]["area_share"] < 0.05


def test_excess_per_area_of_an_exact_fill_is_zero_and_of_a_double_fill_is_the_room():
    room = np.zeros((9, 9))
    room[2:7, 2:7] = 0.2
    absolute, share = excess_per_area_mm(room.copy(), room, 3)
    assert np.nanmax(absolute) == 0.0 and np.isnan(share[0, 0])
    absolute, share = excess_per_area_mm(2 * room, room, 3)
    assert share[4, 4] == pytest.approx(1.0) and absolute[4, 4] == pytest.approx(0.2)


# ---------------------------------------------------------------- parameters and CLI


@pytest.mark.parametrize("kwargs, message", [({"tol_mm": -1}, "collision tol must be in"),
                                             ({"clearance_mm": math.nan}, "travel clearance must be finite"),
                                             ({"overfill_share": 0}, "overfill share must be in")])
def test_bad_parameters_are_refused(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        CollisionParams(**kwargs)


def test_cli_reports_collisions_in_text_and_json(tmp_path, capsys):
    w = Writer()
    post(w)
    w.go((1.0, 5.0, 1.0))
    hit = w.go((9.0, 5.0, 1.0))
    g = tmp_path / "post.gcode"
    g.write_text("\n".join(w.lines))
    surface = tmp_path / "s.npy"
    np.save(surface, np.zeros((101, 101)))
    report = tmp_path / "r.json"
    # A few moves over a 10 mm grid: the coverage warning's exit 5 (the report is written all the same).
    assert main(["simulate", str(g), "--surface", str(surface), "--bead-width", "0.45", "--json", str(report),
                 "--quiet"]) == 5
    out = capsys.readouterr().out
    assert "collisions: 1 moves" in out and f"line {hit}" in out
    data = json.loads(report.read_text())
    assert data["collisions"]["worst"]["line"] == hit
    assert data["collisions"]["nozzle"]["half_angle"] == 40.0
    # the nozzle flags reach the check: a 10 deg cone clears nothing less
    assert main(["simulate", str(g), "--surface", str(surface), "--half-angle", "10", "--quiet"]) == 5


@pytest.mark.parametrize("flag, value, message", [("--tol", "-1", "--tol must be"),
                                                  ("--clearance", "nan", "--clearance must be finite"),
                                                  ("--overfill-share", "0", "--overfill-share must be"),
                                                  ("--half-angle", "95", "half_angle")])
def test_cli_bad_collision_flags_exit_2_without_output(tmp_path, capsys, flag, value, message):
    surface = tmp_path / "s.npy"
    np.save(surface, np.zeros((11, 11)))
    g = tmp_path / "g.gcode"
    g.write_text("G1 X0.2 Y0.5 Z0.2\nG1 X0.8 Y0.5 E0.05\n")
    report = tmp_path / "r.json"
    assert main(["simulate", str(g), "--surface", str(surface), "--json", str(report), flag, value]) == 2
    assert message in capsys.readouterr().err and not report.exists()


def test_beads_too_far_apart_for_the_check_grid_are_refused_naming_the_size():
    w = Writer()
    w.bead((1.0, 1.0, 0.2), (2.0, 1.0, 0.2))
    w.bead((900.0, 900.0, 0.2), (901.0, 900.0, 0.2))  # 900 mm apart: 81 M nodes at 0.1 mm
    with pytest.raises(ParameterError, match="collision check's grid"):
        run(w)


@pytest.mark.parametrize("depth_mm, collides", [(0.0, False), (0.0005, False), (CONTACT_MM - 1e-6, False),
                                                (CONTACT_MM + 1e-6, True), (0.05, True)])
def test_a_travel_collides_only_beyond_the_contact_threshold(depth_mm, collides):
    """A travel written at a bead's top (the prime line's travel of a start block) touches it; one that goes more
    than CONTACT_MM (the G-code's resolution) into it collides, whatever the clearance."""
    for clearance in (0.0, 0.2):
        w = Writer()
        w.bead((2.0, 2.0, 0.3), (2.0, 5.0, 0.3))
        w.go((1.0, 3.5, 0.3 - depth_mm))  # off the bead's end from its top (pen 0, more where it descends)
        w.go((3.0, 3.5, 0.3 - depth_mm))  # across the bead, depth_mm below its top
        r = run(w, clearance_mm=clearance).report["collisions"]
        assert r["contact_mm"] == CONTACT_MM
        assert r["collisions"] == r["travel_collisions"] == int(collides)
        within = (1 + int(not collides)) if (depth_mm > 0 or clearance > 0) else 0
        assert r["travels_within_clearance"] == within


def test_an_extruding_move_collides_beyond_tol_plus_the_contact_threshold():
    for depth, collides in ((0.01, False), (0.01 + CONTACT_MM, False), (0.0125, True)):
        w = Writer()
        w.bead((2.0, 2.0, 0.3), (8.0, 2.0, 0.3))
        w.bead((8.0, 2.1, 0.3 - depth), (2.0, 2.1, 0.3 - depth))
        assert run(w).report["collisions"]["extruding_collisions"] == int(collides), depth


# ---------------------------------------------------------------- the tip face as it prints

FACE = Nozzle(tip_diameter_mm=1.0, half_angle_deg=45.0)


def u_turn(lift):
    """A run 1 mm along x at z 0.2, a step 0.4 mm across and down to 0.15, and back along x: the face of the way
    back covers the first leg's bead. With ``lift``, a lift and a descent end the run before the way back."""
    w = Writer()
    w.bead((2.0, 5.0, 0.2), (3.0, 5.0, 0.2))
    w.bead((3.0, 5.0, 0.2), (3.0, 5.4, 0.15))
    if lift:
        w.go((3.0, 5.4, 1.0))
    back = w.bead((3.0, 5.4, 0.15), (2.0, 5.4, 0.15))
    return w, back


def test_a_fresh_bead_under_the_face_is_ironed_not_hit():
    w, _ = u_turn(lift=False)
    result = run(w, nozzle=FACE)
    assert result.report["collisions"]["collisions"] == 0
    assert result.report["collisions"]["face"] == {"diameter_mm": 1.0, "fresh_window_mm": 1.0,
                                                   "fresh_length": "xy path length along the run"}
    # the first leg's nodes within the face's radius of the way back are ironed down to it
    top = result.height_mm
    assert top[50, 25] == pytest.approx(0.15, abs=1e-9)  # (2.5, 5.0): 0.4 from the way back
    h = float(beads_from_moves(w.moves(), SimulationParams(bead_width_mm=0.45)).height_mm[0])
    # (2.2, 4.8), on the bead's rounded side: 0.6 from the way back, 0.82 from the step: as laid
    assert top[48, 22] == pytest.approx(0.2 - edge_drop_mm(0.2, 0.45, h), abs=1e-9)
    assert run(w).report["collisions"]["collisions"] == 0  # the point tip never reaches it


def test_a_face_pressing_into_an_older_runs_bead_collides_and_names_the_tip_face():
    w, back = u_turn(lift=True)
    r = run(w, nozzle=FACE).report["collisions"]
    assert r["extruding_collisions"] == 1 and r["worst"]["part"] == "tip face"
    assert r["worst"]["penetration_mm"] == pytest.approx(0.05, abs=1e-9)  # the cooled leg's 0.2 over the face's 0.15
    assert r["by_part"]["tip face"] == r["collisions"] and r["by_part"]["cone"] == 0
    assert run(w).report["collisions"]["collisions"] == 0  # the point tip's cone stays 0.48 mm above it


def test_a_cone_and_a_named_duct_are_named():
    w = Writer()
    post(w, top=1.0)
    w.go((5.2, 6.0, 1.0))
    w.go((5.2, 6.0, 0.5))  # 1 mm beside the post, 0.5 mm below its top: the cone (foot at 0.5 mm, 45 deg) is in it
    r = run(w, nozzle=FACE).report["collisions"]
    h = float(beads_from_moves(w.moves(), SimulationParams(bead_width_mm=0.45)).height_mm[-1])
    # under a face each layer's bead rests, node by node, on the one below where that lies within the face's radius
    # under its hanging bottom (deposit.beads.rasterise): the post's top u off its centre line, layer by layer
    def top(u):
        t = 0.2 - edge_drop_mm(u, 0.45, h)  # the first layer hangs from the tip: nothing under it
        for z in (0.4, 0.6, 0.8, 1.0):
            t = t + h - edge_drop_mm(u, 0.45, h) if z - h - 0.5 <= t < z - h else z - edge_drop_mm(u, 0.45, h)
        return t
    # the top layer's nodes u off its centre line, 1 - u from the tip: under the cone's 1 - u - 0.5
    expected = max(top(u) - 0.5 - (1.0 - u - 0.5) for u in (0.0, 0.1, 0.2))
    assert r["worst"]["part"] == "cone" and r["worst"]["penetration_mm"] == pytest.approx(expected, abs=1e-9)
    duct = FACE.replace(parts=(Part("box", (2.0, 2.0), 0.2, (0.0, -2.0), name="fan duct"),))
    w.go((5.2, 7.0, 1.0))
    w.go((5.2, 7.0, 0.5))  # 2 mm beside it: out of the cone's reach, under the duct 0.2 mm up
    r = run(w, nozzle=duct).report["collisions"]
    # the duct, 0.2 mm up from 1 to 3 mm in front of the tip, is deeper in the post than the cone at 1 mm too
    assert r["worst"]["part"] == "fan duct" and r["worst"]["penetration_mm"] == pytest.approx(top(0.0) - 0.7, abs=1e-9)
    assert r["by_part"] == {"tip face": 0, "cone": 0, "fan duct": r["collisions"]} and r["collisions"] >= 2


def test_part_kernels_name_every_part_of_a_real_head_as_its_report_does():
    head = builtin_printer("ender3").toolhead
    names = part_kernels(head, 0.1).names
    assert set(names) <= {p["name"] for p in head_dict(head)["parts"]}
    assert names[:2] == ("tip face", "cone") and len(names) == 2 + len(head.parts)
    shoulder = Nozzle(body_diameter_mm=6.0, block_size_mm=(4.0, 4.0), block_height_mm=3.0)
    assert part_kernels(shoulder, 0.1).names == ("tip face", "cone", "shoulder", "heater block")
