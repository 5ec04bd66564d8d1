"""The exact C-space of a multi-part toolhead (nozzle plus boxes, slabs, cylinders, hexes at offsets) against a
brute force over every sample and every part (tests/reference.py), and closed forms."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import brute_cspace_points, brute_ito, ito_tolerance_mm, random_part

from nozzlepath import Nozzle, ZMap, inverse_tool_offset, nl_surface
from nozzlepath.cspace.nlsurface import envelope_height
from nozzlepath.cspace.parts import Part


def random_head(seed):
    rng = np.random.default_rng(seed)
    noz = Nozzle(tip_diameter_mm=float(rng.choice([0.0, 0.3, 0.8])), half_angle_deg=float(rng.uniform(15, 75)),
                 cone_height_mm=float(rng.uniform(0.2, 1.5)))
    if rng.random() < 0.3:
        noz = noz.replace(block_size_mm=(1.0, 0.6), block_height_mm=noz.cone_height_mm + 0.3,
                          block_offset_mm=(0.3, -0.2))
    return noz.replace(parts=tuple(random_part(rng, float(rng.uniform(0, 1.5))) for _ in range(rng.integers(1, 7))))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), shape=st.tuples(st.integers(2, 18), st.integers(2, 18)),
       h=st.sampled_from([0.05, 0.1, 0.2]), holes=st.booleans(), amp=st.sampled_from([0.05, 0.5, 2.0]))
def test_multi_part_grid_ito_equals_brute_force(seed, shape, h, holes, amp):
    rng = np.random.default_rng(seed + 1)
    z = rng.normal(size=shape) * amp
    if holes:
        z[rng.random(shape) < 0.3] = np.nan
        z[0, 0] = 0.0
    noz = random_head(seed)
    got = inverse_tool_offset(ZMap(z, h), noz)
    ref = brute_ito(z, h, noz)
    assert np.array_equal(np.isnan(got), np.isnan(ref))
    assert np.nanmax(np.abs(got - ref), initial=0.0) <= ito_tolerance_mm(z, h, noz)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), amp=st.floats(0.0, 3.0))
def test_multi_part_smooth_surface_and_points_equal_brute_force(seed, amp):
    # smooth surfaces take the certificate's fast path for most nodes; off-grid points run the search
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:22, 0:26] * 0.1
    z = amp * np.sin(rng.uniform(0.1, 2.0) * x) * np.cos(rng.uniform(0.1, 2.0) * y) + rng.uniform(-0.5, 0.5) * x
    noz = random_head(seed)
    nls = nl_surface(ZMap(z, 0.1), noz)
    ref = brute_ito(z, 0.1, noz)
    assert np.nanmax(np.abs(nls.z_nl - ref)) <= ito_tolerance_mm(z, 0.1, noz)
    qi, qj = rng.uniform(-1, 22, 40), rng.uniform(-1, 26, 40)
    got = nls.exact_at(qj * 0.1, qi * 0.1)
    want = brute_cspace_points(z, 0.1, noz, qi, qj)
    assert np.array_equal(np.isnan(got), np.isnan(want))
    assert np.nanmax(np.abs(got - want), initial=0.0) <= 1e-9


def test_envelope_is_the_lowest_part_over_each_offset():
    noz = Nozzle(tip_diameter_mm=0.8, half_angle_deg=45, cone_height_mm=1.5,
                 parts=(Part("hex", 7.0, 2.0, name="hex"), Part("box", (16, 20), 4.5, (4, 0), name="block"),
                        Part("cylinder", 8.0, 1.0, (-20, 5), name="probe"),
                        Part("slab", 30.0, 30.0, (0, 40), axis="x")))
    dx = np.array([0.0, 0.4, 1.0, 1.8, 3.0, 4.1, 11.9, 12.1, -20.0, -16.0, 500.0, 0.0])
    dy = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 5.0, 5.0, 30.0, 60.0])
    t = envelope_height(noz, dx, dy, 0.1)
    r_hex = 3.5 * 2 / math.sqrt(3)  # 4.04: the circumscribed cylinder
    # the face, the cone (top radius 1.9), the hex to its circumscribed radius, the block, the probe, the gantry
    expected = [0.0, 0.0, 0.6, 1.4, 2.0, 4.5, 4.5, np.inf, 1.0, 1.0, 30.0, np.inf]
    assert r_hex > 4.0 and np.allclose(t, expected)


def test_probe_and_gantry_in_closed_form():
    h = 0.1
    z = np.zeros((201, 201))
    z[100, 150] = 6.0  # a post at x = 15, y = 10 mm
    probe = Part("cylinder", 2.0, 1.0, (-3.0, 0.0), name="probe")
    noz = Nozzle(parts=(probe,))
    zn = inverse_tool_offset(ZMap(z, h), noz)
    # tips whose probe (centre 3 mm to -x) covers the post: within 1 mm of x = 18, y = 10
    assert zn[100, 180] == pytest.approx(5.0) and zn[100, 189] == pytest.approx(5.0)
    assert zn[100, 191] == 0.0 and zn[107, 180] == pytest.approx(5.0) and zn[111, 180] == 0.0
    # a gantry along x 3 mm deep, centred 5 mm to +y, 4 mm up: every tip 3.5..6.5 mm to -y of the post
    gantry = Part("slab", 3.0, 4.0, (0.0, 5.0), axis="x")
    zn = inverse_tool_offset(ZMap(z, h), Nozzle(parts=(gantry,)))
    assert np.all(zn[35:66, :] == pytest.approx(2.0))
    assert np.all(zn[:34, :] == 0.0) and np.all(zn[67:80, :] == 0.0)  # the cone reaches the post from row 84


def test_no_parts_is_the_plain_nozzle():
    rng = np.random.default_rng(3)
    z = rng.normal(size=(40, 40))
    noz = Nozzle(tip_diameter_mm=0.4, block_size_mm=(2, 3), block_height_mm=2.5)
    same = Part("box", (2, 3), 2.5)  # the nozzle flags' block as a part: the same C-space
    a = inverse_tool_offset(ZMap(z, 0.1), noz)
    b = inverse_tool_offset(ZMap(z, 0.1), Nozzle(tip_diameter_mm=0.4, parts=(same,)))
    assert a.tobytes() == b.tobytes()


@pytest.mark.parametrize("kwargs, text", [
    (dict(kind="ring", size_mm=1.0, height_mm=1.0), "kind must be one of"),
    (dict(kind="box", size_mm=1.0, height_mm=1.0), "size must be two numbers"),
    (dict(kind="cylinder", size_mm=-1.0, height_mm=1.0), "size"),
    (dict(kind="hex", size_mm=7.0, height_mm=0.0), "height"),
    (dict(kind="slab", size_mm=7.0, height_mm=30.0), "axis"),
    (dict(kind="box", size_mm=(1, 1), height_mm=1.0, axis="x"), "only a slab"),
    (dict(kind="box", size_mm=(1, 1), height_mm=1.0, offset_mm=(1, 2, 3)), "offset"),
])
def test_bad_parts_are_refused(kwargs, text):
    from nozzlepath.errors import NozzleError

    with pytest.raises(NozzleError, match=text):
        Part(**kwargs)
