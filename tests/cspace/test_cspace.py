import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import brute_cspace_points, brute_ito, ito_tolerance_mm, random_part

from nozzlepath import Nozzle, ZMap, inverse_tool_offset, nl_surface

COT40 = 1 / math.tan(math.radians(40))


def plane(m_x=0.0, m_y=0.0, n=41, h=0.1, c=1.0):
    y, x = np.mgrid[0:n, 0:n] * h
    return c + m_x * x + m_y * y


def interior(a, k):
    return a[k:-k, k:-k]


def test_flat_plane_is_its_own_nl_surface():
    for noz in (Nozzle(), Nozzle(tip_diameter_mm=0.6, body_diameter_mm=6, block_size_mm=(8, 6), block_height_mm=4)):
        z = plane(c=3.0)
        assert np.array_equal(inverse_tool_offset(ZMap(z), noz), z)


def test_tilted_plane_below_critical_slope_is_reached():
    z = plane(m_x=0.9 * COT40, m_y=0.1)
    assert np.allclose(inverse_tool_offset(ZMap(z), Nozzle()), z, atol=1e-12, rtol=0)


def test_tilted_plane_above_critical_slope_rides_the_cone_rim():
    m = 1.5 * COT40
    h = 0.1
    z = plane(m_x=m, n=81, h=h)
    zn = inverse_tool_offset(ZMap(z, h), Nozzle())
    reach_cells = math.floor(Nozzle().cone_radius_mm / h)  # furthest uphill sample on the x axis
    expected_gap = (m - COT40) * reach_cells * h
    k = reach_cells + 1
    gap = (zn - z)[:, : -k]
    assert np.allclose(interior(gap, k)[:, k:], expected_gap, atol=1e-9)


def test_flat_tip_rests_on_the_uphill_side():
    m, h = 0.3, 0.05
    z = plane(m_x=m, n=81, h=h)
    noz = Nozzle(tip_diameter_mm=0.4)
    gap = inverse_tool_offset(ZMap(z, h), noz) - z
    k = 40
    assert np.allclose(gap[k:-k or None, 10:-40], m * 0.2, atol=1e-9)


def test_single_spike_gives_a_cone():
    h, n, peak = 0.1, 61, 1.5
    z = np.zeros((n, n))
    z[30, 30] = peak
    zn = inverse_tool_offset(ZMap(z, h), Nozzle())
    i, j = np.mgrid[0:n, 0:n]
    r = np.hypot(i - 30, j - 30) * h
    expected = np.maximum(0.0, np.where(r <= Nozzle().cone_radius_mm, peak - COT40 * r, 0.0))
    assert np.allclose(zn, expected, atol=1e-12)


def test_narrow_groove_bottom_is_unreachable():
    h, depth = 0.05, 2.0
    z = np.full((41, 61), 5.0)
    z[:, 28:33] = 5.0 - depth  # 5 samples wide: walls at columns 27 and 33
    zn = inverse_tool_offset(ZMap(z, h), Nozzle())
    centre = zn[20, 30] - z[20, 30]
    assert centre == pytest.approx(depth - COT40 * 3 * h, abs=1e-9)
    assert centre > 0.1


def test_tall_post_inside_block_footprint_limits_height():
    h = 0.1
    z = np.zeros((101, 101))
    z[50, 80] = 8.0  # post at x = 8.0, y = 5.0 mm
    noz = Nozzle(block_size_mm=(6.0, 4.0), block_height_mm=5.0)
    zn = inverse_tool_offset(ZMap(z, h), noz)
    # tips at x in [5, 11] and y in [3, 7] have the post under the block: z_NL = 8 - 5 = 3
    assert zn[50, 50] == pytest.approx(3.0)
    assert zn[30, 60] == pytest.approx(3.0)
    assert zn[50, 49] == 0.0  # block edge at x + 3 = 7.9 < 8
    # within the cone's reach the cone is higher still
    assert zn[50, 79] == pytest.approx(8.0 - COT40 * h)


def test_off_centre_block_is_not_mirrored():
    h = 0.1
    z = np.zeros((61, 61))
    z[30, 30] = 9.0
    noz = Nozzle(block_size_mm=(1.0, 1.0), block_height_mm=4.0, block_offset_mm=(2.0, 0.0))
    zn = inverse_tool_offset(ZMap(z, h), noz)
    # the block sits at +x of the tip, so it hits the post when the tip is 1.5..2.5 mm to its -x side
    assert zn[30, 10] == pytest.approx(5.0) and zn[30, 8] == pytest.approx(5.0)
    assert zn[30, 50] == 0.0 and zn[30, 52] == 0.0


def test_nan_holes_are_no_obstacle_and_far_cells_are_nan():
    h = 0.1
    z = np.full((40, 80), 1.0)
    z[:, 40:] = np.nan
    z[10:20, 10:20] = np.nan
    zn = inverse_tool_offset(ZMap(z, h), Nozzle())
    assert np.all(zn[10:20, 10:20] < 1.0)  # inside the hole the tip may go lower than the rim
    assert np.all(np.isfinite(zn[:, :56]))  # within the cone radius of material
    assert np.all(np.isnan(zn[:, 58:]))  # 1.8 mm beyond the last sample: nothing in reach
    assert np.array_equal(zn[:, :10], z[:, :10])


def test_footprint_is_closed_on_exact_rim_radii():
    # cone radius exactly 5 cells (3-4-5 offsets included)
    h = 0.1
    noz = Nozzle(half_angle_deg=45, cone_height_mm=0.5)
    z = np.zeros((21, 21))
    z[10, 10] = 10.0
    zn = inverse_tool_offset(ZMap(z, h), noz)
    for di, dj in ((0, 5), (3, 4), (4, 3), (5, 0)):
        assert zn[10 + di, 10 + dj] == pytest.approx(10.0 - 0.5)
    assert zn[10, 16] == 0.0


def head_parts(seed, above_mm):
    """0-3 random toolhead parts from ``seed`` (None: none), their bottoms above ``above_mm``."""
    if seed is None:
        return ()
    rng = np.random.default_rng(seed)
    return tuple(random_part(rng, above_mm) for _ in range(seed % 4))


nozzles = st.builds(
    lambda tip, ang, ch, body, blk, bx, by, bw, bd, bh, parts: Nozzle(
        tip_diameter_mm=tip,
        half_angle_deg=ang,
        cone_height_mm=ch,
        body_diameter_mm=(2 * (tip / 2 + ch * math.tan(math.radians(ang))) + body) if body is not None else None,
        block_size_mm=(bw, bd) if blk else None,
        block_height_mm=ch + bh if blk else None,
        block_offset_mm=(bx, by),
        parts=head_parts(parts, ch),
    ),
    st.sampled_from([0.0, 0.0, 0.25, 0.4]),
    st.floats(15, 75),
    st.floats(0.2, 1.5),
    st.one_of(st.none(), st.floats(0.0, 1.0)),
    st.booleans(),
    st.floats(-1.0, 1.0),
    st.floats(-1.0, 1.0),
    st.floats(0.2, 2.0),
    st.floats(0.2, 2.0),
    st.floats(0.0, 1.0),
    st.one_of(st.none(), st.integers(0, 2**31)),  # a seed for 0-3 further parts of a toolhead
)


@settings(max_examples=60, deadline=None)
@given(
    noz=nozzles,
    shape=st.tuples(st.integers(2, 18), st.integers(2, 18)),
    seed=st.integers(0, 2**31),
    h=st.sampled_from([0.05, 0.1, 0.2]),
    holes=st.booleans(),
)
def test_grid_ito_equals_brute_force(noz, shape, seed, h, holes):
    rng = np.random.default_rng(seed)
    z = rng.normal(size=shape) * rng.choice([0.05, 0.5, 2.0])
    if holes:
        z[rng.random(shape) < 0.3] = np.nan
        if np.isnan(z).all():
            z[0, 0] = 0.0
    got = inverse_tool_offset(ZMap(z, h), noz)
    ref = brute_ito(z, h, noz)
    assert np.array_equal(np.isnan(got), np.isnan(ref))
    assert np.nanmax(np.abs(got - ref), initial=0.0) <= ito_tolerance_mm(z, h, noz)


@settings(max_examples=40, deadline=None)
@given(noz=nozzles, seed=st.integers(0, 2**31))
def test_point_evaluation_is_exact_and_never_below(noz, seed):
    rng = np.random.default_rng(seed)
    z = rng.normal(size=(15, 19)) * 0.5
    h = 0.1
    nls = nl_surface(ZMap(z, h, (1.0, -2.0)), noz)
    qi = rng.uniform(0, 14, 50)
    qj = rng.uniform(0, 18, 50)
    x, y = 1.0 + qj * h, -2.0 + qi * h
    ref = brute_cspace_points(z, h, noz, qi, qj)
    got = nls.exact_at(x, y)
    assert np.array_equal(np.isnan(got), np.isnan(ref))
    assert np.nanmax(np.abs(got - ref), initial=0.0) <= 1e-9
    height = nls.height_at(x, y)
    reached = ~np.isnan(ref)  # a cone narrower than the grid reaches no sample from some points
    assert np.all(height[reached] >= ref[reached] - 1e-12)
    assert np.all(height >= nls.bilinear_at(x, y) - 1e-12)


def test_point_evaluation_matches_grid_at_nodes():
    rng = np.random.default_rng(1)
    z = rng.normal(size=(30, 30))
    nls = nl_surface(ZMap(z, 0.1), Nozzle(tip_diameter_mm=0.3))
    i, j = np.mgrid[0:30, 0:30]
    assert np.allclose(nls.exact_at(j * 0.1, i * 0.1), nls.z_nl, atol=1e-12)


def test_bilinear_between_nodes_and_outside():
    z = np.array([[0.0, 1.0], [2.0, 3.0]])
    nls = nl_surface(ZMap(z, 1.0), Nozzle(half_angle_deg=80))
    assert nls.design_at(0.5, 0.5) == pytest.approx(1.5)
    assert np.isnan(nls.design_at(-0.5, 0.5))
    assert nls.bilinear_at(1.0, 1.0) == pytest.approx(nls.z_nl[1, 1])


def test_deterministic():
    rng = np.random.default_rng(5)
    z = rng.normal(size=(64, 50))
    noz = Nozzle(block_size_mm=(2, 3), block_height_mm=2.5)
    a = inverse_tool_offset(ZMap(z, 0.05), noz)
    b = inverse_tool_offset(ZMap(z.copy(), 0.05), noz)
    assert a.tobytes() == b.tobytes()


def test_scipy_grey_dilation_agrees_with_a_symmetric_cone(shared):
    from scipy.ndimage import grey_dilation

    z = shared("wave")[::4, ::4]
    h = 0.4
    noz = Nozzle()
    r = int(noz.cone_radius_mm / h)
    di, dj = np.mgrid[-r : r + 1, -r : r + 1]
    t = np.hypot(di, dj) * h * noz.cone_slope
    inside = np.hypot(di, dj) <= noz.cone_radius_mm / h
    ref = grey_dilation(z, footprint=inside, structure=np.where(inside, -t, 0.0), mode="constant", cval=-np.inf)
    assert np.allclose(inverse_tool_offset(ZMap(z, h), noz), ref, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(noz=nozzles, seed=st.integers(0, 2**31), amp=st.floats(0.0, 3.0), holes=st.booleans())
def test_smooth_surfaces_equal_brute_force(noz, seed, amp, holes):
    # smooth, gently sloped surfaces take the certified fast path for most nodes
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:24, 0:28] * 0.1
    kx, ky, px = rng.uniform(0.1, 2.0, 3)
    z = amp * np.sin(kx * x + px) * np.cos(ky * y) + rng.uniform(-0.5, 0.5) * x
    if holes:
        z[5:9, 3:12] = np.nan
    got = inverse_tool_offset(ZMap(z, 0.1), noz)
    ref = brute_ito(z, 0.1, noz)
    assert np.array_equal(np.isnan(got), np.isnan(ref))
    assert np.nanmax(np.abs(got - ref)) <= ito_tolerance_mm(z, 0.1, noz)


def test_certificate_takes_smooth_nodes_and_rejects_reachable_gaps():
    from nozzlepath.cspace._certify import certify

    y, x = np.mgrid[0:60, 0:60] * 0.1
    smooth = ZMap(0.3 * x + 0.2 * y)
    assert certify(smooth.z, Nozzle(), 0.1).all()
    steep = 1.5 * x  # steeper than the cone: every node but the top edge is lifted
    assert not certify(steep, Nozzle(), 0.1)[:, :-20].any()


@settings(max_examples=30, deadline=None)
@given(noz=nozzles, seed=st.integers(0, 2**31))
def test_max_along_segment_bounds_dense_sampling(noz, seed):
    rng = np.random.default_rng(seed)
    z = rng.normal(size=(14, 17))
    z[rng.random(z.shape) < 0.2] = np.nan
    nls = nl_surface(ZMap(z, 0.1), noz)
    a, b = rng.uniform(-0.2, 1.8, 2), rng.uniform(-0.2, 1.8, 2)
    t = np.linspace(0, 1, 4001)
    qi, qj = (a[1] + t * (b[1] - a[1])) / 0.1, (a[0] + t * (b[0] - a[0])) / 0.1
    dense = np.nanmax(brute_cspace_points(z, 0.1, noz, qi, qj), initial=-np.inf)
    got = nls.max_along(a[0], a[1], b[0], b[1])
    if np.isnan(got):
        assert dense == -np.inf
    else:
        assert got >= dense - 1e-9


def test_max_along_sees_a_post_touching_the_rim():
    # a travel whose line passes exactly the cone's radius from a tall post: the rim touches it
    # at one point only, which sampling would miss
    h = 0.1
    noz = Nozzle(half_angle_deg=45, cone_height_mm=0.5)  # reach exactly 5 cells
    z = np.zeros((41, 41))
    z[20, 20] = 10.0
    nls = nl_surface(ZMap(z, h), noz)
    assert nls.max_along(0.0, 1.5, 4.0, 1.5) == pytest.approx(9.5)  # 0.5 mm from the post, rim height 0.5
    assert nls.max_along(0.0, 1.4, 4.0, 1.4) == pytest.approx(0.0, abs=1e-12)  # 0.6 mm away: out of reach
    shifted = np.linspace(0, 4.0, 801)
    assert np.nanmax(nls.exact_at(shifted + 0.0025, np.full_like(shifted, 1.5))) < 9.5
