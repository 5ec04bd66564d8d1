import json
import math

import numpy as np
import pytest

from nozzlepath import Nozzle, ParameterError, ZMap, nl_surface
from nozzlepath.cspace.printability import PARTS, check_printability, is_printable, limiting_part, part_field

REPORT_KEYS = {
    "printable", "unreachable_area_mm2", "unreachable_fraction", "max_gap_mm", "max_gap_xy_mm",
    "limiting_part", "max_slope_deg", "max_printable_half_angle_deg",
}


def test_shared_dome_printable_peaks_not(shared):
    dome = check_printability(nl_surface(ZMap(shared("dome")), Nozzle()))
    assert dome.printable and dome.unreachable_area_mm2 == 0 and dome.max_gap_mm <= 0.01
    assert 27 < dome.max_slope_deg < 29
    peaks = check_printability(nl_surface(ZMap(shared("peaks")), Nozzle()))
    assert not peaks.printable and peaks.limiting_part == "cone"
    assert 0 < peaks.unreachable_fraction < 0.2 and peaks.max_gap_mm > 0.1
    assert peaks.max_slope_deg > 50
    x, y = peaks.max_gap_xy_mm
    g = nl_surface(ZMap(shared("peaks")), Nozzle()).z_nl - shared("peaks")
    assert g[round(y / 0.1), round(x / 0.1)] == pytest.approx(peaks.max_gap_mm)
    assert "31." in peaks.summary() and "cannot reach" in peaks.summary()


def test_suggested_half_angle_is_the_printable_boundary(shared):
    z = ZMap(shared("peaks")[::2, ::2], 0.2)
    rep = check_printability(nl_surface(z, Nozzle()))
    a = rep.max_printable_half_angle_deg
    assert is_printable(z, Nozzle(half_angle_deg=a), 0.01)
    assert not is_printable(z, Nozzle(half_angle_deg=a + 0.1), 0.01)


def test_tilted_plane_critical_slope():
    y, x = np.mgrid[0:41, 0:41] * 0.1
    for slope_deg, printable in ((45.0, True), (55.0, False)):
        z = ZMap(np.tan(math.radians(slope_deg)) * x)
        rep = check_printability(nl_surface(z, Nozzle(half_angle_deg=40)))
        assert rep.printable is printable
        assert rep.max_slope_deg == pytest.approx(slope_deg, abs=1e-9)
        # narrower than 90 - slope prints; the search finds that boundary (within tol's allowance)
        assert rep.max_printable_half_angle_deg == pytest.approx(90 - slope_deg, abs=1.0)


def test_flat_tip_on_slope_prints_and_in_a_narrow_hollow_is_reported_with_reason():
    x = np.mgrid[0:41, 0:41][1] * 0.1
    # On a plane the face leaves the plane (cspace.reach): printable, though the tip stands 0.2 x 0.4 above it.
    nls = nl_surface(ZMap(0.2 * x), Nozzle(tip_diameter_mm=0.8))
    assert np.allclose(nls.z_nl[:, 5:-5], 0.2 * x[:, 5:-5] + 0.08)
    assert check_printability(nls).printable
    # A slot narrower than the face: no cone makes the face reach its bottom.
    rep = check_printability(nl_surface(ZMap(np.where(np.abs(x - 2) < 0.15, 0.0, 0.3)), Nozzle(tip_diameter_mm=0.8)))
    assert not rep.printable
    assert rep.max_printable_half_angle_deg is None and "tip face" in rep.no_cone_reason
    assert rep.max_gap_mm == pytest.approx(0.3, abs=1e-9)


def test_groove_bottom_unreachable():
    z = np.full((41, 61), 5.0)
    z[:, 28:33] = 3.0
    rep = check_printability(nl_surface(ZMap(z, 0.05), Nozzle()))
    assert not rep.printable and rep.limiting_part == "cone"
    assert 28 * 0.05 <= rep.max_gap_xy_mm[0] <= 32 * 0.05
    # A 0.25 mm wide, 2 mm deep groove needs a cone of about 3.6 deg: thinner at its top than the aperture.
    assert rep.max_printable_half_angle_deg is None and rep.no_cone_reason.startswith("no real cone can")
    assert "0.4 mm aperture plus a 0.2 mm wall (at least 11.3 deg)" in rep.no_cone_reason
    assert "No cone half-angle makes it printable: no real cone can" in rep.summary()


def test_block_limited_mound():
    # a tall mound gentle enough for the cone (44 deg at most) that the block, 2.5 mm up, hits it
    y, x = (np.mgrid[0:151, 0:151] - 75) * 0.2
    z = 8.0 * np.exp(-(x**2 + y**2) / (2 * 5.0**2))
    assert check_printability(nl_surface(ZMap(z, 0.2), Nozzle())).printable
    noz = Nozzle(block_size_mm=(10.0, 8.0), block_height_mm=2.5)
    rep = check_printability(nl_surface(ZMap(z, 0.2), noz))
    assert not rep.printable and rep.limiting_part == "block"
    assert rep.max_printable_half_angle_deg is None and "block" in rep.no_cone_reason


def test_nan_holes_do_not_count_as_unreachable():
    z = np.ones((40, 40))
    z[10:30, 10:30] = np.nan
    rep = check_printability(nl_surface(ZMap(z), Nozzle()))
    assert rep.printable and rep.part_area_mm2 == pytest.approx((1600 - 400) * 0.01)


def test_report_keys_and_json():
    rep = check_printability(nl_surface(ZMap(np.zeros((5, 5))), Nozzle()))
    d = rep.to_dict()
    assert REPORT_KEYS <= set(d)
    json.dumps(d, allow_nan=False)


@pytest.mark.parametrize("tol", [0, -1, float("nan"), "a"])
def test_bad_tol(tol):
    with pytest.raises(ParameterError, match="tol"):
        check_printability(nl_surface(ZMap(np.zeros((5, 5))), Nozzle()), tol)


# --- issue 13: the part that limits most of the area, and what would fix it -----------------------------------


def _mound():
    y, x = (np.mgrid[0:151, 0:151] - 75) * 0.2
    return ZMap(8.0 * np.exp(-(x**2 + y**2) / (2 * 5.0**2)), 0.2)


def test_block_fix_numbers_are_the_boundary():
    z, noz = _mound(), Nozzle(block_size_mm=(10.0, 8.0), block_height_mm=2.5)
    rep = check_printability(nl_surface(z, noz))
    (fix,) = rep.fixes
    h, (w, d) = fix["block_height_min_mm"], fix["block_size_max_mm"]
    assert fix["part"] == "block" and f"at least {h:.2f} mm above the tip" in rep.summary()
    assert is_printable(z, noz.replace(block_height_mm=h), 0.01)
    assert not is_printable(z, noz.replace(block_height_mm=h - 0.06), 0.01)
    assert is_printable(z, noz.replace(block_size_mm=(w, d)), 0.01)
    assert not is_printable(z, noz.replace(block_size_mm=(w * 1.02, d * 1.02)), 0.01)
    assert rep.unreachable_by_part_mm2["block"] == pytest.approx(rep.unreachable_area_mm2)


def test_post_with_block_names_the_block_not_the_cone():
    # A 10 mm post on a plate: the cone leaves a ring at its foot, the block (6 mm up) most of the plate around it.
    y, x = (np.mgrid[0:201, 0:201] - 100) * 0.2
    z = ZMap(np.where(np.hypot(x, y) <= 2.0, 10.0, 0.0), 0.2)
    noz = Nozzle(block_size_mm=(20, 16), block_height_mm=6.0)
    rep = check_printability(nl_surface(z, noz))
    by = rep.unreachable_by_part_mm2
    assert rep.limiting_part == "block" and by["block"] > 10 * by["cone"] > 0
    assert sum(by.values()) == pytest.approx(rep.unreachable_area_mm2)
    assert rep.max_gap_part == "cone"  # the largest gap, at the post's foot, is the cone's
    text = rep.summary()
    assert text.index("the block keeps the tip from") < text.index("the cone from")
    fix = rep.fixes[0]
    assert fix["part"] == "block" and 10.0 - 0.01 <= fix["block_height_min_mm"] <= 10.0 + 0.06
    assert fix["block_size_max_mm"] is None and "narrower than the cone's top" in fix["text"]
    # the cone's own share: no real cone reaches the foot of a vertical wall
    assert rep.fixes[1]["part"] == "cone" and "no real cone can" in rep.fixes[1]["text"]


def test_unreachable_share_never_reads_as_zero():
    z = np.zeros((401, 401))
    z[200, 200] = -0.05  # a dimple under a flat tip face: one node of 160,801 unreachable
    rep = check_printability(nl_surface(ZMap(z), Nozzle(tip_diameter_mm=0.4)), suggest_nozzle=False)
    assert not rep.printable and rep.unreachable_area_mm2 == pytest.approx(0.01)
    assert "(0.000622 % of the part)" in rep.summary()


def test_every_unreachable_node_has_one_part():
    z = np.zeros((81, 81))
    z[30:50, 38:42] = 3.0  # a wall
    noz = Nozzle(tip_diameter_mm=0.4, body_diameter_mm=6.0, block_size_mm=(6, 6), block_height_mm=4.0)
    nls = nl_surface(ZMap(z, 0.1), noz)
    rep = check_printability(nls)
    labels = part_field(nls)
    # brute force: the part of each unreachable node is the one whose own C-space is the whole nozzle's
    bad = np.argwhere(np.nan_to_num(nls.z_nl - z, nan=0) > 0.01)
    for i, j in bad[:: max(1, len(bad) // 40)]:
        assert PARTS[labels[i, j]] == limiting_part(nls, i, j)
    assert sum(rep.unreachable_by_part_mm2.values()) == pytest.approx(rep.unreachable_area_mm2)
