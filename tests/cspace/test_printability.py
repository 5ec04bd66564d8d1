import json
import math

import numpy as np
import pytest

from nozzlepath import Nozzle, ParameterError, ZMap, nl_surface
from nozzlepath.cspace.printability import check_printability, is_printable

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


def test_flat_tip_on_slope_is_reported_with_reason():
    x = np.mgrid[0:41, 0:41][1] * 0.1
    rep = check_printability(nl_surface(ZMap(0.2 * x), Nozzle(tip_diameter_mm=0.8)))
    assert not rep.printable
    assert rep.max_printable_half_angle_deg is None and "tip face" in rep.no_cone_reason
    assert rep.max_gap_mm == pytest.approx(0.2 * 0.4, abs=1e-9)


def test_groove_bottom_unreachable():
    z = np.full((41, 61), 5.0)
    z[:, 28:33] = 3.0
    rep = check_printability(nl_surface(ZMap(z, 0.05), Nozzle()))
    assert not rep.printable and rep.limiting_part == "cone"
    assert 28 * 0.05 <= rep.max_gap_xy_mm[0] <= 32 * 0.05
    assert rep.max_printable_half_angle_deg < 40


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
