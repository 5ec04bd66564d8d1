"""The flat tip face on the design between samples (cspace.face): closed forms, a brute force, the C-space it gives."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import brute_face_rim, rim_tolerance_mm

from nozzlepath import Nozzle, ZMap, nl_surface
from nozzlepath.cspace.face import RIM_SAMPLES, disc_extreme, rim_angles


@pytest.mark.parametrize("angle_deg", [0.0, 23.0, 45.0, 117.0])
@pytest.mark.parametrize("r", [0.05, 0.3, 0.5])
def test_a_plane_rests_the_face_on_its_uphill_edge(angle_deg, r):
    """On S = s (x cos a + y sin a) the disc's highest point is s r above its centre and its lowest s r below, at
    any angle to the grid (not only where a node lies on the rim), to the rim's sampling."""
    h, s = 0.1, 0.7
    y, x = np.mgrid[0:30, 0:30] * h
    a = math.radians(angle_deg)
    z = s * (x * math.cos(a) + y * math.sin(a))
    k = int(r / h) + 2
    inner = (slice(k, -k), slice(k, -k))
    tol = s * r * (math.pi / RIM_SAMPLES) ** 2 / 2 + 1e-9
    hi = disc_extreme(z, h, r, "max")
    lo = disc_extreme(z, h, r, "min")
    assert np.all(hi[inner] <= z[inner] + s * r + 1e-9) and np.all(hi[inner] >= z[inner] + s * r - tol)
    assert np.all(lo[inner] >= z[inner] - s * r - 1e-9) and np.all(lo[inner] <= z[inner] - s * r + tol)


def test_no_value_counts_nothing():
    z = np.full((9, 9), np.nan)
    assert np.all(disc_extreme(z, 0.1, 0.3, "max") == -np.inf) and np.all(disc_extreme(z, 0.1, 0.3, "min") == np.inf)
    z[4, 4] = 2.0  # one sample: only the nodes within r of it see it; no cell has a bilinear value
    hi = disc_extreme(z, 0.1, 0.25, "max")
    assert hi[4, 4] == 2.0 and hi[4, 6] == 2.0 and hi[4, 7] == -np.inf and hi[6, 6] == -np.inf
    with pytest.raises(ValueError, match="mode"):
        disc_extreme(z, 0.1, 0.25, "mean")


def test_rim_angles_hold_every_grid_line_crossing():
    r, h = 0.5, 0.1
    a = rim_angles(r, h)
    assert np.all(np.diff(a) > 0) and a[0] >= 0 and a[-1] < 2 * math.pi and len(a) >= RIM_SAMPLES
    for m in range(-5, 6):  # x = m h and y = m h cross the rim at these angles
        for t in (math.acos(m * h / r), -math.acos(m * h / r), math.asin(m * h / r), math.pi - math.asin(m * h / r)):
            assert np.min(np.abs((a - t % (2 * math.pi) + math.pi) % (2 * math.pi) - math.pi)) < 1e-9


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), r=st.sampled_from([0.04, 0.2, 0.35, 0.5]), holes=st.booleans(),
       mode=st.sampled_from(["max", "min"]))
def test_rim_extremes_equal_a_dense_brute_force(seed, r, holes, mode):
    rng = np.random.default_rng(seed)
    h = 0.1
    z = rng.normal(size=(12, 14)) * rng.choice([0.05, 0.5])
    if holes:
        z[rng.random(z.shape) < 0.25] = np.nan
    got = disc_extreme(z, h, r, mode)
    k = int(math.floor(r / h + 1e-9))
    nodes = np.full(z.shape, -np.inf if mode == "max" else np.inf)  # the samples within r, by a loop
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            for di in range(-k, k + 1):
                for dj in range(-k, k + 1):
                    a, b = i + di, j + dj
                    if (di * h) ** 2 + (dj * h) ** 2 <= r * r * (1 + 1e-9) and 0 <= a < z.shape[0] \
                            and 0 <= b < z.shape[1] and np.isfinite(z[a, b]):
                        nodes[i, j] = max(nodes[i, j], z[a, b]) if mode == "max" else min(nodes[i, j], z[a, b])
    rim = brute_face_rim(z, h, r, mode)
    want = np.maximum(nodes, rim) if mode == "max" else np.minimum(nodes, rim)
    tol = rim_tolerance_mm(z, h, r)
    assert np.array_equal(np.isinf(got), np.isinf(want))
    ok = np.isfinite(want)
    # the sampled rim falls short of the extreme by at most the bound; the reference by its own kink term
    assert np.abs(want[ok] - got[ok]).max(initial=0.0) <= tol


def test_the_face_c_space_no_longer_ripples_across_the_grid():
    """A 35 degree plane at 30 degrees to the grid: the samples' C-space ripples by up to about s h as samples
    cross the face's rim; the face on the bilinear design rests at S + s r at every node."""
    h, r = 0.2, 0.5
    s = math.tan(math.radians(35))
    y, x = np.mgrid[0:40, 0:40] * h
    z = s * (x * math.cos(math.radians(30)) + y * math.sin(math.radians(30)))
    nozzle = Nozzle(tip_diameter_mm=2 * r, half_angle_deg=45.0)
    nls = nl_surface(ZMap(z, h), nozzle)
    inner = (slice(6, -6), slice(6, -6))
    err = nls.z_nl[inner] - (z[inner] + s * r)
    assert np.abs(err).max() <= s * r * (math.pi / RIM_SAMPLES) ** 2 / 2 + 1e-9
    # along a line across the grid: the interpolated C-space keeps to the plane's S + s r; the collision reference,
    # the samples' C-space, ripples by 0.03 mm (ten times the top's tolerance) and never rises above it
    t = np.arange(2.0, 6.0, 0.013)
    py = np.full_like(t, 4.0)
    rest = s * (t * math.cos(math.radians(30)) + py * math.sin(math.radians(30))) + s * r
    along = nls.bilinear_at(t, py) - rest
    samples_only = nls.exact_at(t, py) - rest
    assert np.abs(along).max() <= 1e-3
    assert samples_only.max() - samples_only.min() > 0.03 and samples_only.max() <= 1e-9
