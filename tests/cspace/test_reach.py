"""The surface a flat tip face leaves (cspace.reach): closed forms, a brute force, and the point tip unchanged."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import brute_face_rim, rim_tolerance_mm

from nozzlepath import Nozzle, ZMap, nl_surface
from nozzlepath.cspace.printability import check_printability, part_names
from nozzlepath.cspace.reach import face_footprint, face_position, left_surface, reach_gap

# A cone so narrow that it never touches these slopes: the face alone sets the C-space.
FACE = dict(half_angle_deg=10.0, cone_height_mm=0.5)


def _grid(n=41, h=0.1):
    y, x = np.mgrid[0:n, 0:n] * h
    return x, y


@pytest.mark.parametrize("slope_deg", [5.0, 20.0, 35.0])
@pytest.mark.parametrize("face_mm", [0.4, 0.8, 1.0])
def test_plane_the_face_leaves_the_plane(slope_deg, face_mm):
    x, y = _grid()
    s = math.tan(math.radians(slope_deg))
    for z, grid_mm in ((s * x, 1e-9), (s * (0.6 * x + 0.8 * y), s * 0.1)):  # along x, and across the grid
        nls = nl_surface(ZMap(z, 0.1), Nozzle(tip_diameter_mm=face_mm, **FACE))
        inner = np.zeros(z.shape, bool)
        k = int(face_mm / 0.2) + 1
        inner[k:-k, k:-k] = True
        r = face_mm / 2
        # The face rests on its uphill edge: the tip stands s r above the plane (its C-space) ...
        assert np.allclose(nls.z_nl[inner], z[inner] + s * r, atol=s * 0.1 + 1e-9)
        # ... and the lowest face bottom over each node is the plane itself, everywhere (the border included);
        # across the grid to the grid's sampling of the disc (at most s h).
        gap = left_surface(nls) - z
        assert gap.min() >= -1e-9 and gap.max() <= grid_mm
        assert check_printability(nls, grid_mm + 1e-6, suggest_nozzle=False).printable


def test_plane_tip_height_closed_form_on_grid_diagonals():
    x, y = _grid()
    z = 0.3 * x
    nls = nl_surface(ZMap(z, 0.1), Nozzle(tip_diameter_mm=0.8, **FACE))
    # Along x the uphill edge of a 0.4 mm disc is a grid node: N = S + 0.3 * 0.4 exactly.
    assert np.allclose(nls.z_nl[5:-5, 5:-5], z[5:-5, 5:-5] + 0.12, atol=1e-12)


def test_concave_dome_is_left_as_designed():
    x, y = _grid(61)
    z = 5.0 - 0.15 * ((x - 3) ** 2 + (y - 3) ** 2)  # a cap, slopes up to 40 deg at the corners
    nls = nl_surface(ZMap(z, 0.1), Nozzle(tip_diameter_mm=1.0, half_angle_deg=30, cone_height_mm=0.3))
    gap = left_surface(nls) - z
    assert gap.min() >= -1e-9
    # Exact where the fall line is a grid axis (through the apex); elsewhere to the disc's sampling (slope x h).
    assert np.abs(gap[30]).max() < 1e-9 and np.abs(gap[:, 30]).max() < 1e-9
    slope = 0.3 * np.hypot(x - 3, y - 3)
    assert np.all(gap <= slope * 0.1 + 1e-9)


def test_hollow_narrower_than_the_face_is_unreachable_by_the_face():
    x, y = _grid(61)
    z = np.where(np.abs(x - 3.0) <= 0.15, 1.0, 2.0)  # a slot 0.3 mm wide, 1 mm deep
    nls = nl_surface(ZMap(z, 0.1), Nozzle(tip_diameter_mm=0.8, **FACE))
    g = reach_gap(nls)
    # The face cannot enter it: the slot is left full (but at the grid's border rows, where the face may stand
    # beyond the part's end over the slot's open end).
    assert np.allclose(g[5:-5, 29:32], 1.0)
    assert np.allclose(np.delete(g, [29, 30, 31], axis=1), 0.0)
    rep = check_printability(nls, 0.01, suggest_nozzle=False)
    assert not rep.printable and rep.limiting_part == "tip face" and rep.max_gap_part == "tip face"
    wide = nl_surface(ZMap(np.where(np.abs(x - 3.0) <= 0.6, 1.0, 2.0), 0.1), Nozzle(tip_diameter_mm=0.8, **FACE))
    assert np.allclose(reach_gap(wide)[:, 30], 0.0)  # a slot wider than the face: its bottom is reached


def test_the_part_that_keeps_the_face_away_is_named():
    x, y = _grid(81)
    z = np.where((np.abs(x - 4) < 0.3) & (np.abs(y - 4) < 0.3), 6.0, 1.0)  # a post 5 mm tall on a plate
    noz = Nozzle(tip_diameter_mm=0.8, half_angle_deg=30, cone_height_mm=1.0, block_size_mm=(4, 4),
                 block_height_mm=3.0)
    rep = check_printability(nl_surface(ZMap(z, 0.1), noz), 0.01, suggest_nozzle=False)
    assert not rep.printable and rep.limiting_part == "block"
    assert set(rep.unreachable_by_part_mm2) == set(part_names(noz))


def test_point_tip_is_the_c_space_itself():
    x, y = _grid()
    z = np.sin(x) * np.cos(1.3 * y)
    nls = nl_surface(ZMap(z, 0.1), Nozzle())
    assert left_surface(nls) is nls.z_nl
    assert np.array_equal(reach_gap(nls), nls.z_nl - z)
    i, j = face_position(nls, np.array([3, 7]), np.array([5, 1]))
    assert i.tolist() == [3, 7] and j.tolist() == [5, 1]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), face=st.sampled_from([0.2, 0.5, 0.8]), nan_share=st.sampled_from([0.0, 0.3]))
def test_left_surface_equals_brute_force(seed, face, nan_share):
    rng = np.random.default_rng(seed)
    n, h = 13, 0.1
    z = rng.uniform(0, 0.6, (n, n))
    z[rng.random((n, n)) < nan_share] = np.nan
    nls = nl_surface(ZMap(z, h), Nozzle(tip_diameter_mm=face, half_angle_deg=float(rng.uniform(20, 70))))
    r = face / 2
    k = int(math.floor(r / h + 1e-9))
    got = left_surface(nls)
    rims = brute_face_rim(nls.z_nl, h, r, "min", angles=4096)
    tol = rim_tolerance_mm(nls.z_nl, h, r, reference=4096)
    for i in range(n):
        for j in range(n):
            best = np.inf
            for di in range(-k, k + 1):
                for dj in range(-k, k + 1):
                    if (di * h) ** 2 + (dj * h) ** 2 > r * r * (1 + 1e-9):
                        continue
                    inside = 0 <= i + di < n and 0 <= j + dj < n  # the grid C-space there, the exact one off it
                    v = float(nls.z_nl[i + di, j + dj] if inside else nls.exact_at((j + dj) * h, (i + di) * h))
                    if np.isfinite(v):
                        best = min(best, v)
            rim = rims[i, j]  # the face's positions on its rim, on the bilinear N between nodes
            if np.isfinite(z[i, j]) and min(best, rim) < np.inf:  # no face stands under the design over it
                best, rim = max(best, z[i, j]), max(rim, z[i, j])
            if best == np.inf and rim == np.inf:
                assert np.isnan(got[i, j])
            else:  # either sampled rim misses its lowest point by at most the documented bound
                assert abs(got[i, j] - min(best, rim)) <= tol


def test_footprint_is_the_nodes_within_the_radius():
    f = face_footprint(0.5, 0.1)
    assert f.shape == (11, 11) and f[5, 0] and f[5, 10] and not f[0, 0]
    assert f.sum() == sum(1 for a in range(-5, 6) for b in range(-5, 6) if a * a + b * b <= 25)
