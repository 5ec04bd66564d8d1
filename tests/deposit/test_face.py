"""The tip face as it prints (nozzlepath.deposit.face): release windows against a loop over the moves, the face's
floor in closed form, the squeezed tops against dense samples, a tilted plane and a circular run in closed form."""

import math

import numpy as np
import pytest
from face_reference import brute_release, brute_tops
from hypothesis import given, settings
from hypothesis import strategies as st

from nozzlepath.deposit.bead import edge_drop_mm
from nozzlepath.deposit.beads import rasterise, run_beads
from nozzlepath.deposit.face import face_floor_mm, fresh_windows
from nozzlepath.gcode.read import parse_gcode
from nozzlepath.sim.simulate import SimulationParams, beads_from_moves
from nozzlepath.surface.zmap import ZMap


def random_file(rng, n_runs, xy=(1.0, 5.0)):
    """G-code of ``n_runs`` runs of 1-6 extruding moves (0.05-1.5 mm each), with travels, lifts and retractions
    between them."""
    lines, e = ["G90", "M82", "G92 E0"], 0.0
    for _ in range(n_runs):
        p = rng.uniform(*xy, 2)
        z = rng.uniform(0.2, 1.0)
        lines.append(f"G0 X{p[0]:.4f} Y{p[1]:.4f} Z{z:.4f}")
        for _ in range(int(rng.integers(1, 7))):
            step = rng.uniform(0.05, 1.5) * np.array([math.cos(a := rng.uniform(0, 2 * math.pi)), math.sin(a)])
            p = np.clip(p + step, *xy)
            z = z + rng.uniform(-0.1, 0.1)
            e += 0.05
            lines.append(f"G1 X{p[0]:.4f} Y{p[1]:.4f} Z{z:.4f} E{e:.5f}")
        gap = rng.integers(0, 3)
        if gap == 1:
            lines.append(f"G1 E{e - 0.5:.5f}")  # retraction
            lines.append(f"G1 E{e:.5f}")
        elif gap == 2:
            lines.append(f"G0 Z{z + 1:.4f}")  # lift
    return parse_gcode("\n".join(lines))


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([0.0, 0.3, 0.8, 1.0, 3.0]))
def test_release_matches_a_loop_over_the_moves(seed, d):
    moves = random_file(np.random.default_rng(seed), 6)
    beads = beads_from_moves(moves, SimulationParams(bead_width_mm=0.45))
    w = fresh_windows(beads.move, beads.start_mm, beads.end_mm, len(moves), d)
    ref = brute_release(beads.move, beads.start_mm, beads.end_mm, len(moves), d)
    np.testing.assert_array_equal(w.release, ref)
    np.testing.assert_array_equal(w.n_window, ref - beads.move)
    assert w.radius_mm == d / 2 and w.window_mm == d
    if d == 0:  # a point tip: every bead is released at the next move
        np.testing.assert_array_equal(w.release, beads.move + 1)


def test_release_of_an_empty_file_and_of_a_run_ending_the_file():
    w = fresh_windows(np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), 3, 1.0)
    assert w.release.size == 0 and w.n_window.size == 0
    a = np.array([[0.0, 0, 0], [1, 0, 0]])
    w = fresh_windows([1, 2], a, a + [1, 0, 0], 3, 5.0)
    assert w.release.tolist() == [3, 3] and w.n_window.tolist() == [2, 1]


def test_face_floor_in_closed_form():
    seg = np.array([0.0, 0.0, 1.0, 2.0, 0.0, 0.0])  # falls 0.5 mm per mm along x
    # on the line at x = 1: covered for x in [0.7, 1.3], lowest at 1.3
    assert face_floor_mm(1.0, 0.0, seg, 0.3, 0.0) == pytest.approx(1.0 - 0.5 * 1.3, abs=1e-12)
    # 0.2 off the line: half-chord sqrt(0.09 - 0.04)
    assert face_floor_mm(1.0, 0.2, seg, 0.3, 0.0) == pytest.approx(1.0 - 0.5 * (1 + math.sqrt(0.05)), abs=1e-12)
    assert face_floor_mm(1.0, 0.31, seg, 0.3, 0.0) == np.inf  # beyond the face's reach
    assert face_floor_mm(2.2, 0.0, seg, 0.3, 0.0) == pytest.approx(0.0, abs=1e-12)  # the end stops it
    assert face_floor_mm(1.0, 0.0, seg, 0.3, 0.8) == np.inf  # the tip is past it from t = 0.8
    up = seg[[3, 4, 5, 0, 1, 2]]  # the same way back, rising: lowest where the face first covers the point
    assert face_floor_mm(1.0, 0.0, up, 0.3, 0.0) == pytest.approx(1.0 - 0.5 * 1.3, abs=1e-12)
    assert face_floor_mm(1.0, 0.0, up, 0.3, 0.5) == pytest.approx(0.5, abs=1e-12)  # from the point on: its height
    still = np.array([1.0, 0.0, 0.4, 1.0, 0.0, 0.2])  # no XY motion: a disc going down
    assert face_floor_mm(1.2, 0.0, still, 0.3, 0.0) == pytest.approx(0.2)
    assert face_floor_mm(1.4, 0.0, still, 0.3, 0.0) == np.inf


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([0.0, 0.45, 0.8, 1.0]))
def test_squeezed_tops_match_dense_samples_of_the_faces(seed, d):
    moves = random_file(np.random.default_rng(seed), 3, xy=(0.8, 2.2))
    beads = beads_from_moves(moves, SimulationParams(bead_width_mm=0.45))
    zm = ZMap(np.zeros((31, 31)), 0.1)
    w = fresh_windows(beads.move, beads.start_mm, beads.end_mm, len(moves), d)
    top, owner, _ = rasterise(beads, zm, face=w)
    tops, rim = brute_tops(beads, w.release, d / 2, zm)
    ref = np.nanmax(np.where(np.isnan(tops), -np.inf, tops), axis=0)
    ref[~np.isfinite(ref)] = np.nan
    np.testing.assert_array_equal(np.isnan(top), np.isnan(ref))
    ok = ~rim & np.isfinite(ref)
    # samples every 1/4000 of a move find a floor at most one step's fall above the exact one
    np.testing.assert_allclose(top[ok], ref[ok], rtol=0, atol=2e-4)
    raw, raw_owner, _ = rasterise(beads, zm)
    if d == 0:  # a point tip leaves the raw beads, bit for bit
        np.testing.assert_array_equal(top, raw)
        np.testing.assert_array_equal(owner, raw_owner)
    else:
        assert np.all(top[np.isfinite(top)] <= raw[np.isfinite(top)])  # a face only lowers


def _plane_run(s, r, phi, h, width=0.45, length=3.0, step=0.25):
    """A straight run in direction phi over the plane S = s x, its tip on the face's C-space S + |s| r."""
    u = np.array([math.cos(phi), math.sin(phi)])
    a = np.array([2.5, 2.5]) - 0.5 * length * u
    lam = np.arange(0.0, length + 1e-9, step)
    xy = a + lam[:, None] * u
    pts = np.column_stack([xy, s * xy[:, 0] + abs(s) * r])
    return run_beads(pts, width, h), a, u, length


@pytest.mark.parametrize("s", [0.05, -0.1, 0.2])
@pytest.mark.parametrize("r", [0.4, 0.5])
@pytest.mark.parametrize("phi_deg", [0.0, 180.0, 37.0, 250.0, 90.0])
def test_a_straight_run_on_a_tilted_plane_in_closed_form(s, r, phi_deg):
    """Downhill along the fall line the face's uphill edge rides the design: the ironed top is S on the run's centre
    line (its tip is |s| r above S); uphill the face only meets what the tip laid behind it, at the tip's height:
    S + |s| r. At an angle phi to the fall line the face falls |s cos(phi)| r over its radius ahead; off the centre
    line (e across it) it covers sqrt(r^2 - e^2) ahead; by the run's end, only what is left."""
    h = 0.15
    phi = math.radians(phi_deg)
    beads, a, u, length = _plane_run(s, r, phi, h)
    zm = ZMap(np.zeros((101, 101)), 0.05)
    w = fresh_windows(beads.move, beads.start_mm, beads.end_mm, len(beads.move), 2 * r)
    top, _, _ = rasterise(beads, zm, face=w)
    i, j = np.mgrid[0:101, 0:101]
    px, py = j * 0.05, i * 0.05
    lam = (px - a[0]) * u[0] + (py - a[1]) * u[1]
    e = np.abs(-(px - a[0]) * u[1] + (py - a[1]) * u[0])
    inside = (lam > 1e-6) & (lam < length - 1e-6) & (e < 0.225 - 1e-6)
    z_tip = s * (a[0] + lam * u[0]) + abs(s) * r  # the tip where it laid the node
    raw = z_tip - np.vectorize(edge_drop_mm)(e, 0.45, h)
    fall = min(0.0, s * u[0])  # dz per mm of path
    ahead = np.minimum(np.sqrt(np.maximum(r * r - e * e, 0.0)), length - lam)
    expected = np.minimum(raw, np.maximum(z_tip + fall * ahead, z_tip - h))
    np.testing.assert_allclose(top[inside], expected[inside], rtol=0, atol=1e-9)
    line = inside & (e < 1e-9) & (lam < length - r)
    # on the centre line the face's trailing edge sits |s cos(phi)| r below the tip: along the fall line downhill the
    # design itself, uphill (or across) the tip's height S + |s| r
    np.testing.assert_allclose(top[line], s * px[line] + abs(s) * r + fall * r, atol=1e-9)
    if phi_deg in (0.0, 180.0) and line.any():
        np.testing.assert_allclose(top[line], s * px[line] + (0.0 if fall < 0 else abs(s) * r), atol=1e-9)


def test_a_circular_run_on_a_tilted_plane_in_closed_form():
    """Three quarters of a circle (radius R, anticlockwise) over S = s x, its tip at S + s r: a node at radius rho,
    angle theta is covered by the face for tip angles within alpha = acos((rho^2 + R^2 - r^2) / (2 rho R)) of
    theta, and ironed from theta (where the tip laid it) to theta + alpha; the tip's height s (cx + R cos) + s r
    is lowest there at an end or at angle pi."""
    s, r, big_r, h, n = 0.15, 0.5, 1.5, 0.15, 1080
    c = np.array([2.5, 2.5])
    th = np.linspace(0.0, 1.5 * math.pi, n + 1)
    xy = c + big_r * np.column_stack([np.cos(th), np.sin(th)])
    pts = np.column_stack([xy, s * xy[:, 0] + s * r])
    beads = run_beads(pts, 0.45, h)
    zm = ZMap(np.zeros((101, 101)), 0.05)
    w = fresh_windows(beads.move, beads.start_mm, beads.end_mm, n, 2 * r)
    top, _, _ = rasterise(beads, zm, face=w)
    i, j = np.mgrid[0:101, 0:101]
    px, py = j * 0.05 - c[0], i * 0.05 - c[1]
    rho = np.maximum(np.hypot(px, py), 1e-9)
    theta = np.mod(np.arctan2(py, px), 2 * math.pi)
    e = np.abs(rho - big_r)
    inside = (theta > 0.05) & (theta < 1.5 * math.pi - 0.05) & (e < 0.225 - 0.02)
    alpha = np.arccos(np.clip((rho**2 + big_r**2 - r * r) / (2 * rho * big_r), -1.0, 1.0))
    hi = np.minimum(theta + alpha, 1.5 * math.pi)
    low_cos = np.minimum(np.cos(theta), np.cos(hi))
    low_cos = np.where((theta < math.pi) & (hi > math.pi), -1.0, low_cos)
    z_tip = s * (c[0] + big_r * np.cos(theta)) + s * r
    raw = z_tip - np.vectorize(edge_drop_mm)(e, 0.45, h)
    expected = np.minimum(raw, np.maximum(s * (c[0] + big_r * low_cos) + s * r, z_tip - h))
    # the chords stand at most R (1 - cos(pi / 720)) = 14 um inside the circle
    np.testing.assert_allclose(top[inside], expected[inside], rtol=0, atol=2e-4)
    assert np.mean(top[inside] < raw[inside] - 1e-3) > 0.3  # the face did iron much of it


@pytest.mark.parametrize("lift", [0.0, 0.1, 0.3, 0.49, 0.51, 0.8])
def test_a_bead_rests_on_its_bed_within_the_face_radius(lift):
    """A bed laid flat at B, then a run over it with its tip ``lift`` above where its bead of height h would sit:
    under a face of radius 0.5 the bead lies on the bed (top B + h) up to 0.5 mm of lift, and hangs from the tip
    beyond (top B + h + lift); a point tip always hangs it from the tip; with no bed under it, it hangs too."""
    b, h = 1.0, 0.15
    zm = ZMap(np.zeros((41, 61)), 0.1)
    bed = np.full(zm.shape, np.nan)
    bed[:, :] = b
    beads = run_beads(np.array([[1.0, 2.0, b + h + lift], [5.0, 2.0, b + h + lift]]), 0.45, h)
    mid = (20, 30)  # the run's centre line, away from its ends and its face's reach of them
    for d, want in ((1.0, b + h if lift <= 0.5 else b + h + lift), (0.0, b + h + lift)):
        w = fresh_windows(beads.move, beads.start_mm, beads.end_mm, len(beads.move), d)
        top, _, _ = rasterise(beads, zm, face=w, under_mm=bed)
        assert top[mid] == pytest.approx(want, abs=1e-12)
        alone, _, _ = rasterise(beads, zm, face=w)
        assert alone[mid] == pytest.approx(b + h + lift, abs=1e-12)
