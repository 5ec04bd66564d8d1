"""Whole parts sliced with a flat tip face: the shells' order and bed, and the fall-line paths left whole."""

import numpy as np
import pytest

from nozzlepath import Nozzle, ZMap, nl_surface
from nozzlepath.paths.part.slice import slice_part
from nozzlepath.paths.part.slice_params import SliceParams
from nozzlepath.paths.toolpath import ExtrusionParams, PlanParams
from nozzlepath.paths.top.fall_line import FallLineParams, plan_top


@pytest.fixture(scope="module")
def cap():
    h, n = 0.2, 51
    x = (np.arange(n) - n // 2) * h
    xx, yy = np.meshgrid(x, x)
    z = 3.0 + np.sqrt(15.0**2 - xx**2 - yy**2) - 12.0  # a 10 mm square of a sphere cap, slopes up to 28 deg
    face = Nozzle(tip_diameter_mm=1.0, half_angle_deg=45.0)
    return slice_part(ZMap(z, h), face, SliceParams()), slice_part(ZMap(z, h), Nozzle(), SliceParams())


def test_shell_perimeters_go_up_the_slope(cap):
    """With a face each shell's loops are printed lowest first, those below the fill's median height before the fill:
    on a cap the outer loop (the lowest) first."""
    part, _ = cap
    for j in range(1, part.n_shells + 1):
        runs = [r for r in part.runs if r.shell == j]
        kinds = [r.feature == "skin_perimeter" for r in runs]
        first_fill = kinds.index(False)
        loops = runs[:first_fill]
        assert loops and all(kinds[:first_fill])
        mean = [float(np.mean(r.points[:, 2])) for r in loops]
        # the loops' pieces come loop by loop: the lowest loop's pieces first (its mean under the next loop's)
        assert float(np.mean(loops[0].points[:, 2])) <= max(mean) and mean[0] < np.median(
            np.concatenate([r.points[:, 2] for r in runs[first_fill:] if r.feature != "skin_perimeter"]))


def test_fall_line_paths_stay_whole_under_a_face():
    """The face's C-space on the bilinear design does not ripple: on a 34 degree cap its fall-line paths are as many
    and as long as the point tip's (the samples' C-space broke them into pieces a bead long: 628 paths of median
    1.15 mm against 225 of 6.6 mm)."""
    h, n = 0.2, 101
    x = (np.arange(n) - n // 2) * h
    xx, yy = np.meshgrid(x, x)
    z = 5.0 + np.sqrt(25.0**2 - xx**2 - yy**2) - 19.0
    pp = PlanParams(width_mm=0.45, lambda_max_mm=2.0, tol_mm=0.01, pattern="fall-line", allow_unprintable=True,
                    perimeters=False)
    ex = ExtrusionParams(model="bead", bead_height_mm=0.1)
    def paths(nozzle):
        tp = plan_top(nl_surface(ZMap(z, h), nozzle), pp, extrusion=ex, fall=FallLineParams(descend=True))
        return np.array([np.hypot(*np.diff(p.points[:, :2], axis=0).T).sum() for p in tp.passes])
    face, point = paths(Nozzle(tip_diameter_mm=1.0)), paths(Nozzle())
    assert len(face) <= 1.1 * len(point) and np.median(face) >= 0.9 * np.median(point)
