"""The planner: the paper's step and pick rules on analytic surfaces, line checks, coverage, holes, angles."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import brute_cspace_points
from scipy.spatial import cKDTree

from nozzlepath import Nozzle, ParameterError, UnprintableError, ZMap, nl_surface
from nozzlepath.cspace import field as nlfield
from nozzlepath.paths.raster import RasterFrame, pass_segments, raster_frame
from nozzlepath.paths.rounding import LATTICE_MM
from nozzlepath.paths.toolpath import ExtrusionParams, PlanParams
from nozzlepath.paths.top.planner import plan
from nozzlepath.paths.top.steps import line_deviation, step_rule

H = 0.1


def grid(n=151, h=H):
    y, x = np.mgrid[0:n, 0:n] * h
    return x, y


def raster(tp):
    return [p for p in tp.passes if p.kind == "raster"]


def steps_3d(tp):
    return [np.linalg.norm(np.diff(p.points, axis=0), axis=1) for p in raster(tp)]


def line_vs(tp):
    return np.array(sorted({p.v_mm for p in raster(tp)}))


# ---------------------------------------------------------------- analytic rules


def test_flat_plane_every_step_is_lambda_max_and_every_pick_is_w():
    x, _ = grid()
    zm = ZMap(np.full_like(x, 2.0), H)
    p = PlanParams(width_mm=0.45, lambda_max_mm=2.0)
    tp = plan(zm, Nozzle(), p)
    for s in steps_3d(tp):
        assert np.allclose(s[:-1], 2.0, rtol=0, atol=1e-12)  # the last step ends at the edge
        assert s[-1] <= 2.0 + 1e-12
    dv = np.diff(line_vs(tp))
    assert np.allclose(dv[:-1], 0.45, rtol=0, atol=1e-12)
    assert dv[-1] <= 0.45 + 1e-12
    assert tp.n_splits == 0 and tp.n_breaks == 0 and tp.max_deviation_mm < 1e-12
    rule = step_rule(nl_surface(zm, Nozzle()), raster_frame(zm)[0], 3.0, 4.0, p)
    assert rule.radius_mm == math.inf and rule.lambda_mm == 2.0 and rule.alpha_f_deg == 0 and rule.alpha_p_deg == 0


@pytest.mark.parametrize("radius", [8.0, 20.0, 60.0])
def test_cylinder_along_y_steps_are_2_sqrt_2_tol_r(radius):
    x, y = grid(n=121)
    zm = ZMap(np.sqrt(radius**2 - (x - 6.0) ** 2), H)
    nls = nl_surface(zm, Nozzle())
    p = PlanParams(lambda_max_mm=5.0, tol_mm=0.01)
    expected = 2 * math.sqrt(2 * p.tol_mm * radius)
    frame = raster_frame(zm)[0]
    for u in (1.0, 3.3, 6.0, 6.9):  # probes reach u + lambda_max, inside the grid
        rule = step_rule(nls, frame, u, 5.0, p)
        assert rule.radius_mm == pytest.approx(radius, rel=2e-3)
        assert rule.lambda_mm == pytest.approx(expected, rel=1e-3)
        assert rule.alpha_p_deg == pytest.approx(0.0, abs=1e-9)
    # After the line check: no step longer than the rule, none shorter than the rule shortened to
    # the vertical sagitta (cos of the steepest chord), and every line within tol.
    tp = plan(nls, params=p)
    slope = math.atan(6.0 / math.sqrt(radius**2 - 36.0))
    for s in steps_3d(tp):
        assert s.max() <= expected * (1 + 1e-3)
        assert np.all(s[:-1] >= expected * 0.9 * math.sqrt(math.cos(slope)))  # 0.9: shrink margin, grid
    assert tp.max_gouge_mm <= p.tol_mm and tp.max_float_mm <= p.tol_mm


@pytest.mark.parametrize("alpha_deg", [5.0, 20.0, 35.0])
def test_plane_tilted_in_pick_direction_gives_w_cos_alpha(alpha_deg):
    x, y = grid()
    zm = ZMap(1.0 + y * math.tan(math.radians(alpha_deg)), H)
    p = PlanParams(width_mm=0.5)
    tp = plan(zm, Nozzle(), p)
    dv = np.diff(line_vs(tp))
    assert np.allclose(dv[:-1], 0.5 * math.cos(math.radians(alpha_deg)), rtol=0, atol=1e-9)
    for s in steps_3d(tp):  # the feed is level: lambda_max steps
        assert np.allclose(s[:-1], p.lambda_max_mm, atol=1e-9)


def test_plane_tilted_in_feed_direction_steps_lambda_along_the_slope():
    x, _ = grid()
    m = 0.5
    zm = ZMap(1.0 + m * x, H)
    tp = plan(zm, Nozzle(), PlanParams(lambda_max_mm=1.5))
    for s in steps_3d(tp):  # 3-D step lambda: horizontal lambda*cos(alpha_f), to the written lattice's rounding
        assert np.allclose(s[:-1], 1.5, rtol=0, atol=math.sqrt(1 + m * m) * LATTICE_MM)
    assert np.allclose(np.diff(line_vs(tp))[:-1], 0.45, atol=1e-12)


def test_pick_direction_follows_the_raster_angle():
    x, _ = grid()
    alpha = math.radians(25)
    zm = ZMap(1.0 + x * math.tan(alpha), H)  # tilted along x: the pick direction at angle 90
    tp = plan(zm, Nozzle(), PlanParams(angle_deg=90.0, width_mm=0.4))
    assert np.allclose(np.diff(line_vs(tp))[:-1], 0.4 * math.cos(alpha), atol=1e-9)


def test_pick_schedule_caps_the_spacing_from_its_start():
    x, _ = grid()
    zm = ZMap(np.zeros_like(x), H)
    tp = plan(zm, Nozzle(), PlanParams(width_mm=0.45, pick_schedule_mm=((0.0, 0.3), (6.0, 0.2))))
    v = line_vs(tp)
    dv = np.diff(v)
    assert np.allclose(dv[v[:-1] < 6.0 - 1e-9][:-1], 0.3, atol=1e-9)
    assert np.all(dv[v[:-1] >= 6.0 - 1e-9][:-1] == pytest.approx(0.2, abs=1e-9))
    wide = plan(zm, Nozzle(), PlanParams(width_mm=0.1, pick_schedule_mm=((0.0, 0.3),)))
    assert np.allclose(np.diff(line_vs(wide))[:-1], 0.1, atol=1e-9)  # still capped by w


# ---------------------------------------------------------------- frame, segments, patterns


@given(st.floats(-360, 360), st.floats(-50, 50), st.floats(-50, 50))
def test_raster_frame_round_trip(angle, x, y):
    f = RasterFrame(angle, (1.5, -2.0))
    u, v = f.to_frame(x, y)
    xb, yb = f.to_xy(u, v)
    assert xb == pytest.approx(x, abs=1e-9) and yb == pytest.approx(y, abs=1e-9)
    assert math.hypot(u, v) == pytest.approx(math.hypot(x - 1.5, y + 2.0), abs=1e-9)


def test_feed_direction_follows_the_angle_and_zigzag_alternates():
    x, y = grid(n=101)
    zm = ZMap(1.0 + 0.05 * np.sin(x) * np.cos(y), H)
    for angle in (0.0, 30.0, 135.0):
        d = np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle))])
        for pattern in ("oneway", "zigzag"):
            tp = plan(zm, Nozzle(), PlanParams(angle_deg=angle, pattern=pattern))
            for p in raster(tp):
                seg = np.diff(p.points[:, :2], axis=0)
                along = seg @ d
                across = seg @ np.array([-d[1], d[0]])
                assert np.allclose(across, 0, atol=math.sqrt(2) * LATTICE_MM)  # points on the written lattice
                sign = -1 if pattern == "zigzag" and p.line_index % 2 else 1
                assert np.all(sign * along > 0)


def test_pass_segments_break_at_a_nan_hole():
    x, y = grid(n=101)
    z = np.ones_like(x)
    hole = (x - 5) ** 2 + (y - 5) ** 2 < 2.0**2
    z[hole] = np.nan
    zm = ZMap(z, H)
    nls = nl_surface(zm, Nozzle())
    frame = raster_frame(zm)[0]
    segs = pass_segments(nls, frame, 5.0)
    assert len(segs) == 2
    (a0, a1), (b0, b1) = segs
    # The design's bilinear domain ends at the last full cell before the hole (ends pulled in 1e-9 mm).
    assert (a0, a1, b0, b1) == pytest.approx((0.0, 3.0, 7.0, 10.0), abs=2e-9)
    assert pass_segments(nls, frame, 0.0) == [pytest.approx((0.0, 10.0), abs=2e-9)]
    for u in np.linspace(a0, b1, 97):
        x, y = frame.to_xy(u, 5.0)
        assert np.isfinite(nls.design_at(x, y)) == any(p <= u <= q for p, q in segs)
    assert pass_segments(nls, raster_frame(zm, 45.0)[0], -1.0) == []  # outside the part


def test_passes_and_lines_stay_on_the_part_around_holes_and_travel_crosses_them():
    x, y = grid(n=121)
    z = 1.0 + 0.02 * (x - 6) ** 2
    z[(x - 6) ** 2 + (y - 6) ** 2 < 2.5**2] = np.nan
    z[(x > 1) & (x < 2) & (y > 8)] = np.nan
    zm = ZMap(z, H)
    nls = nl_surface(zm, Nozzle())
    for angle in (0.0, 37.0):
        tp = plan(nls, params=PlanParams(angle_deg=angle))
        assert tp.n_perimeters == 2  # the outer boundary (with the notch) and the hole
        for p in raster(tp):
            t = np.linspace(0, 1, 9)[:, None]
            dense = (p.points[:-1, None, :2] * (1 - t) + p.points[1:, None, :2] * t).reshape(-1, 2)
            # the ends lie on the part's closed edge, to the written lattice's rounding: a lattice step in
            inward = np.diff(dense[[0, 1, -2, -1]], axis=0)[[0, 2]] * [[1], [-1]]
            ends = dense[[0, -1]] + LATTICE_MM * inward / np.linalg.norm(inward, axis=1)[:, None]
            dense = np.concatenate((dense[1:-1], ends))
            # on the closed part: a lattice point on a grid line belongs to the full cell on either side
            near = [np.isfinite(nls.design_at(dense[:, 0] + ex, dense[:, 1] + ey)) for ex in (-1e-6, 1e-6)
                    for ey in (-1e-6, 1e-6)]
            assert np.logical_or.reduce(near).all()
        assert len(raster(tp)) > tp.n_lines  # holes add runs
        assert len(tp.travels) == tp.n_passes + 1
        for a, b in zip(tp.travels[1:-1], tp.passes[1:], strict=True):
            assert np.array_equal(a[-1], b.points[0])


# ---------------------------------------------------------------- coverage


@pytest.mark.parametrize("angle", [0.0, 30.0])
def test_every_reachable_node_lies_within_w_over_2_of_an_extruding_line(shared, angle):
    z = shared("dome")[::2, ::2]
    z = z.copy()
    yy, xx = np.mgrid[0:z.shape[0], 0:z.shape[1]] * 0.2
    z[(xx - 25) ** 2 + (yy - 15) ** 2 < 4**2] = np.nan
    zm = ZMap(z, 0.2)
    nls = nl_surface(zm, Nozzle())
    p = PlanParams(angle_deg=angle)
    tp = plan(nls, params=p)
    samples = []
    for q in tp.passes:
        for a, b in zip(q.points[:-1, :2], q.points[1:, :2], strict=True):
            n = int(np.ceil(np.linalg.norm(b - a) / 0.004)) + 1
            samples.append(a + (b - a) * np.linspace(0, 1, n)[:, None])
    tree = cKDTree(np.concatenate(samples))
    gap = nls.z_nl - zm.z
    m = zm.mask
    full = m[:-1, :-1] & m[1:, :-1] & m[:-1, 1:] & m[1:, 1:]
    in_cell = np.zeros_like(m)
    for di in (0, 1):
        for dj in (0, 1):
            in_cell[di:di + full.shape[0], dj:dj + full.shape[1]] |= full
    reach = in_cell & (gap <= p.tol_mm)
    i, j = np.nonzero(reach)
    d, _ = tree.query(np.column_stack((zm.x_mm[j], zm.y_mm[i])))
    assert d.max() <= p.width_mm / 2 + 1e-4  # the sampling of the lines adds at most 2e-6 mm


# ---------------------------------------------------------------- point kernels and line checks


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000))
def test_point_kernels_equal_the_numpy_nl_surface(seed):
    rng = np.random.default_rng(seed)
    z = rng.normal(1.0, 0.1, (15, 17))
    z[rng.random(z.shape) < 0.1] = np.nan
    zm = ZMap(z, 0.2, origin_mm=(1.0, -0.5))
    nls = nl_surface(zm, Nozzle(tip_diameter_mm=0.2))
    fld = nlfield.field(nls)
    x = rng.uniform(0.5, 5.0, 60)
    y = rng.uniform(-1.0, 3.0, 60)
    x[:3], y[:3] = 1.0, -0.5 + 0.2 * np.arange(3)  # on nodes and the grid's edge
    b = [nlfield.bilinear1(nls.z_nl, *zm.to_grid(a, c)) for a, c in zip(x, y, strict=True)]
    assert np.array_equal(np.array(b), nls.bilinear_at(x, y), equal_nan=True)
    hk = [nlfield.height(fld, a, c) for a, c in zip(x, y, strict=True)]
    assert np.array_equal(np.array(hk), nls.height_at(x, y), equal_nan=True)
    mat = [nlfield.in_material(fld, a, c) for a, c in zip(x, y, strict=True)]
    assert mat == list(np.isfinite(nls.design_at(x, y)))



def test_line_deviation_on_a_plane_and_a_cylinder():
    x, y = grid(n=81)
    nls = nl_surface(ZMap(np.full_like(x, 1.0), H), Nozzle())
    assert line_deviation(nls, (1, 1, 1.5), (5, 3, 1.5)) == pytest.approx((0.0, 0.5), abs=1e-12)
    assert line_deviation(nls, (1, 1, 0.7), (5, 3, 0.7)) == pytest.approx((0.3, 0.0), abs=1e-12)
    r = 20.0
    nls = nl_surface(ZMap(np.sqrt(r**2 - (x - 4) ** 2), H), Nozzle())
    z = lambda u: math.sqrt(r**2 - (u - 4) ** 2)  # noqa: E731
    g, f = line_deviation(nls, (3, 2, z(3)), (5, 2, z(5)))
    assert f == pytest.approx(0.0, abs=1e-12)
    assert g == pytest.approx(r - math.sqrt(r**2 - 1), abs=2e-4)  # vertical sagitta at the apex


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000), st.booleans())
def test_line_deviation_bounds_the_brute_force_c_space_between_samples(seed, flat_tip):
    rng = np.random.default_rng(seed)
    n, h = 24, 0.1
    z = np.cumsum(np.cumsum(rng.normal(0, 0.02, (n, n)), 0), 1)
    noz = Nozzle(tip_diameter_mm=0.5 if flat_tip else 0.0, half_angle_deg=40, cone_height_mm=0.8)
    nls = nl_surface(ZMap(z, h), noz)
    p0 = np.array([*rng.uniform(0.3, 2.0, 2), 0.0])
    p1 = np.array([*rng.uniform(0.3, 2.0, 2), 0.0])
    p0[2], p1[2] = nls.height_at(p0[0], p0[1]), nls.height_at(p1[0], p1[1])
    p1[2] += rng.uniform(-0.05, 0.05)
    g, f = line_deviation(nls, p0, p1)
    t = np.linspace(0, 1, 801)
    q = p0 + (p1 - p0) * t[:, None]
    exact = brute_cspace_points(z, h, noz, q[:, 1] / h, q[:, 0] / h)
    margin = (noz.cone_slope + abs(p1[2] - p0[2]) / max(np.hypot(*(p1 - p0)[:2]), 1e-9)) * h / 64
    assert g >= np.max(exact - q[:, 2]) - margin  # collision: never under-reported
    ht = nls.height_at(q[:, 0], q[:, 1])
    assert g >= np.max(ht - q[:, 2]) - margin
    assert g <= max(np.max(ht - q[:, 2]), 0) + margin + 1e-12
    # Floats are taken at the samples, grid crossings and the bilinear part's extremes: a real
    # value of the line's height over the NL-surface, never above the largest one.
    assert f <= max(np.max(q[:, 2] - ht), 0.0) + margin
    n = int(np.ceil(np.hypot(*(p1 - p0)[:2]) / (h / 2)))
    s = p0 + (p1 - p0) * np.linspace(0, 1, n + 1)[:, None]
    assert f >= np.max(s[:, 2] - nls.height_at(s[:, 0], s[:, 1])) - 1e-12


def test_every_printed_line_is_within_tol_and_jumps_break_the_run():
    x, y = grid(n=121)
    z = np.zeros_like(x)
    z[(x - 6) ** 2 + (y - 6) ** 2 < 0.5**2] = 4.0  # a post: the C-space jumps at the cone's rim
    nls = nl_surface(ZMap(z, H), Nozzle())
    with pytest.raises(UnprintableError) as err:
        plan(nls, params=PlanParams())
    assert err.value.report is not None and not err.value.report.printable
    p = PlanParams(allow_unprintable=True)
    tp = plan(nls, params=p)
    assert tp.n_breaks > 0 and not tp.printable and tp.unreachable_fraction > 0
    worst = 0.0
    for q in tp.passes:
        for a, b in zip(q.points[:-1], q.points[1:], strict=True):
            worst = max(worst, line_deviation(nls, a, b)[0])
    assert worst <= p.tol_mm + 1e-12
    assert tp.max_gouge_mm <= p.tol_mm


# ---------------------------------------------------------------- shared surfaces, E, determinism


@pytest.mark.parametrize("name", ["dome", "saddle", "wave"])
def test_shared_surfaces_plan_within_tol(shared, name):
    zm = ZMap(shared(name), 0.1)
    tp = plan(zm, Nozzle())
    assert tp.printable and tp.unreachable_fraction == 0
    assert tp.max_deviation_mm <= 0.01
    assert tp.n_points > 1000
    e = np.concatenate([p.e for p in tp.passes])
    assert np.all(np.diff(e) >= 0) and e[0] == 0
    for p in tp.passes:
        dl = np.linalg.norm(np.diff(p.points, axis=0), axis=1)
        assert np.allclose(p.de, dl * 0.4**2 / 1.75**2, rtol=1e-12)


def test_peaks_is_refused_then_planned_with_allow_unprintable(shared):
    zm = ZMap(shared("peaks"), 0.1)
    nls = nl_surface(zm, Nozzle())
    with pytest.raises(UnprintableError, match="cone half-angle"):
        plan(nls)
    tp = plan(nls, params=PlanParams(allow_unprintable=True))
    assert not tp.printable and 0 < tp.unreachable_fraction < 0.2
    assert tp.report()["unreachable_fraction"] == tp.unreachable_fraction


def test_reach_tolerance_is_separate_from_the_chord_tolerance():
    x, y = grid(n=81)
    # A valley z = k u^2 (|u| <= 1 mm): a 0.6 mm flat face leaves its bottom k r^2 = 0.015 mm full (cspace.reach).
    u = np.clip(x - 0.5 * x.max(), -1.0, 1.0)
    zm = ZMap(1.0 + 0.015 / 0.09 * u * u, H)
    nozzle = Nozzle(tip_diameter_mm=0.6)
    with pytest.raises(UnprintableError):
        plan(zm, nozzle, PlanParams(tol_mm=0.01))
    tp = plan(zm, nozzle, PlanParams(tol_mm=0.01, reach_tol_mm=0.02))
    assert tp.printable and tp.report()["reach_tol_mm"] == 0.02 and tp.max_deviation_mm <= 0.01
    with pytest.raises(ParameterError, match="reach_tol_mm"):
        PlanParams(reach_tol_mm=0)


def test_bead_model_and_flow_scale_e():
    x, _ = grid(n=51)
    zm = ZMap(np.zeros_like(x), H)
    base = plan(zm, Nozzle())
    bead = plan(zm, Nozzle(), extrusion=ExtrusionParams(model="bead", bead_height_mm=0.3, flow=0.9))
    ratio = 0.9 * (0.45 * 0.3 / (math.pi * 1.75**2 / 4)) / (0.4**2 / 1.75**2)
    assert bead.e_total == pytest.approx(base.e_total * ratio, rel=1e-12)


def test_plan_is_deterministic(shared):
    zm = ZMap(shared("wave")[::2, ::2], 0.2)
    a = plan(zm, Nozzle(), PlanParams(angle_deg=20, pattern="zigzag"))
    b = plan(zm, Nozzle(), PlanParams(angle_deg=20, pattern="zigzag"))
    assert a.n_passes == b.n_passes
    for p, q in zip(a.passes, b.passes, strict=True):
        assert np.array_equal(p.points, q.points) and np.array_equal(p.e, q.e)


# ---------------------------------------------------------------- parameters


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"width_mm": 0}, "width_mm"), ({"width_mm": float("nan")}, "width_mm"), ({"width_mm": "a"}, "width_mm"),
        ({"lambda_max_mm": -1}, "lambda_max_mm"), ({"lambda_max_mm": float("inf")}, "lambda_max_mm"),
        ({"tol_mm": 0}, "tol_mm"), ({"angle_deg": float("inf")}, "angle_deg"), ({"pattern": "spiral"}, "pattern"),
        ({"pick_schedule_mm": ()}, "pick_schedule"), ({"pick_schedule_mm": ((0, 0),)}, "spacing"),
        ({"pick_schedule_mm": ((-1, 0.3),)}, "v_from"), ({"pick_schedule_mm": ((2, 0.3), (1, 0.2))}, "sorted"),
        ({"pick_schedule_mm": ((1, 2, 3),)}, "pairs"), ({"allow_unprintable": "yes"}, "allow_unprintable"),
        ({"clearance_mm": -0.1}, "clearance_mm"),
    ],
)
def test_bad_plan_params_are_refused_with_the_name(kwargs, word):
    with pytest.raises(ParameterError, match=word):
        PlanParams(**kwargs)


@pytest.mark.parametrize(
    "kwargs, word",
    [({"model": "cone"}, "model"), ({"flow": 0}, "flow"), ({"model": "paper", "bead_height_mm": 0.2}, "bead"),
     ({"model": "bead", "bead_height_mm": -0.2}, "bead_height")],
)
def test_bad_extrusion_params_are_refused(kwargs, word):
    with pytest.raises(ParameterError, match=word):
        ExtrusionParams(**kwargs)


def test_plan_refuses_a_mismatched_nozzle_and_non_surfaces():
    x, _ = grid(n=21)
    nls = nl_surface(ZMap(np.zeros_like(x), H), Nozzle())
    with pytest.raises(ParameterError, match="different nozzle"):
        plan(nls, Nozzle(half_angle_deg=30))
    with pytest.raises(ParameterError, match="ZMap or an NLSurface"):
        plan(np.zeros((5, 5)))


@pytest.mark.parametrize("params, word", [
    (PlanParams(width_mm=0.01), "width_mm"),
    (PlanParams(pick_schedule_mm=((0.0, 0.3), (2.0, 0.001))), "pick_schedule"),
])
def test_a_pick_spacing_that_needs_too_many_raster_lines_is_refused_before_planning(params, word):
    """Spacings in range (nozzlepath.limits) on a 2 m part: 200,000 and 2,000,000 raster lines."""
    with pytest.raises(ParameterError, match=rf"{word}.*at least [0-9.e+]+ raster lines"):
        plan(ZMap(np.zeros((3, 3)), 1000.0), Nozzle(), params)
