"""Shell runs ridden over the beads laid before them: a downhill free end's cap beside a later run."""

import numpy as np
import pytest

from nozzlepath.cspace.nozzle import Nozzle
from nozzlepath.cspace.pyramid import envelope_height
from nozzlepath.paths.part.laid import laid_beads, ride_laid
from nozzlepath.paths.part.runs import Run
from nozzlepath.sim.simulate import rasterise
from nozzlepath.surface.zmap import ZMap

H = 0.1
N = 101
Y, X = np.mgrid[0:N, 0:N] * H
SLOPE = 0.5
TOL = 0.01


def _plane():
    return ZMap(1.0 + SLOPE * (10.0 - X), H)  # falls along +x


def _on(zm, xs, y):
    xs = np.asarray(xs, float)
    return np.column_stack((xs, np.full(xs.shape, y), 1.0 + SLOPE * (10.0 - xs)))


def _run(points):
    return Run(points, np.full(len(points) - 1, 0.1), 0.45, 0.35, "top_skin", shell=3)


def _pen_brute(earlier, later, zm, nozzle):
    """Deepest point (mm) of ``later``'s straight segments into ``earlier``'s beads, every node, 2000 samples each."""
    top, _, _ = rasterise(laid_beads(earlier, zm.origin_mm, nozzle.filament_diameter_mm), zm)
    ii, jj = np.nonzero(np.isfinite(top))
    px, py, d = jj * H, ii * H, top[ii, jj]
    worst = -np.inf
    for a, b in zip(later.points[:-1], later.points[1:], strict=True):
        q = a + np.linspace(0, 1, 2000)[:, None] * (b - a)
        near = np.flatnonzero((np.abs(px - q[:, 0].mean()) < 2) & (np.abs(py - q[0, 1]) < 2))
        t = envelope_height(nozzle, px[near][None] - q[:, :1], py[near][None] - q[:, 1:2])
        worst = max(worst, float(np.max(d[near][None] - q[:, 2:3] - t)))
    return worst


def test_a_run_beside_a_downhill_free_end_rides_over_its_cap():
    zm, nozzle = _plane(), Nozzle()
    a = _run(_on(zm, [2.0, 3.0, 4.0, 5.0], 5.0))  # ends downhill at x = 5: its cap stands above the slope
    b = _run(_on(zm, [2.0, 4.0, 6.0, 8.0], 5.2))  # 0.2 mm beside it, on the plane, past the end
    before = _pen_brute(a, b, zm, nozzle)
    assert before > 2 * TOL  # the cap's level top, not the plane: ~ m * sqrt((w/2)^2 - 0.2^2) less its rounding
    out, raised, _ = ride_laid([a, b], zm, nozzle, TOL, max_raise_mm=0.05)
    assert raised >= 1 and out[0] is a
    assert _pen_brute(a, out[1], zm, nozzle) <= 0.5 * TOL
    # raised only near the cap, never lowered, same XY path and plastic
    rb = out[1]
    on_plane = 1.0 + SLOPE * (10.0 - rb.points[:, 0])
    assert np.all(rb.points[:, 2] >= on_plane - 1e-12)
    moved = rb.points[:, 2] > on_plane + 1e-9
    assert moved.any() and np.all(np.abs(rb.points[moved, 0] - 5.1) < 0.3)
    assert rb.filament_mm(1.75).sum() == pytest.approx(b.filament_mm(1.75).sum(), rel=1e-12)
    assert np.allclose(np.interp(rb.points[:, 0], b.points[:, 0], b.points[:, 1]), rb.points[:, 1])
    # a raise is bounded: where clearing the cap needs more than 5 um, the run is left as planned
    capped, n, _ = ride_laid([a, b], zm, nozzle, TOL, max_raise_mm=0.005)
    assert n == 0 and capped[1] is b


def test_runs_whose_beads_stay_on_the_surface_are_left_alone():
    zm, nozzle = _plane(), Nozzle()
    a = _run(_on(zm, [2.0, 5.0, 8.0], 5.0))  # along the fall line, its downhill cap past x = 8
    b = _run(_on(zm, [8.0, 5.0, 2.0], 4.65))  # 0.35 mm beside it, both ends level with a's
    out, raised, _ = ride_laid([a, b], zm, nozzle, TOL, max_raise_mm=0.05)
    assert raised == 0 and out[0] is a and out[1] is b
    assert _pen_brute(a, b, zm, nozzle) <= TOL


def test_fall_line_ends_side_by_side_are_linked_only_where_the_link_climbs():
    from shapely.geometry import box

    from nozzlepath.cspace.nlsurface import nl_surface
    from nozzlepath.paths.part.body import Staircase
    from nozzlepath.paths.part.shells import BeadRule, link_runs

    zm, nozzle = _plane(), Nozzle()
    nls = nl_surface(zm, nozzle)
    stair = Staircase()
    rule = BeadRule(zm, stair, stair.tops_mm(float(np.nanmax(zm.z))), stair.skin_layers)
    fill = box(1.0, 1.0, 9.0, 9.0)
    down = _run(_on(zm, [2.0, 5.0, 8.0], 5.0))  # ends downhill at x = 8, next to the fill boundary
    up = _run(_on(zm, [8.0, 5.0, 2.0], 5.3))  # starts 0.3 mm beside that end, level with it, and climbs
    joined = link_runs([down, up], nls, rule, fill, tol_mm=TOL, max_link_mm=0.45)
    assert len(joined) == 1
    assert np.array_equal(joined[0].points[:3], down.points) and np.array_equal(joined[0].points[-3:], up.points)
    assert joined[0].height_mm.size == 5 and np.all(joined[0].height_mm > 0)
    # the run after the link would go downhill beside the link's level top: not linked
    again = _run(_on(zm, [8.0, 8.5], 5.3))
    assert len(link_runs([down, again], nls, rule, fill, tol_mm=TOL, max_link_mm=0.45)) == 2
    # too far apart, or the link outside the fill: not linked
    far = _run(_on(zm, [8.0, 5.0, 2.0], 5.6))
    assert len(link_runs([down, far], nls, rule, fill, tol_mm=TOL, max_link_mm=0.45)) == 2
    for y, n_runs in ((7.2, 1), (9.2, 2)):  # the same pair inside the fill and outside it
        pair = [_run(_on(zm, [8.0, 5.0], y)), _run(_on(zm, [5.0, 2.0], y + 0.3))]
        assert len(link_runs(pair, nls, rule, fill, tol_mm=TOL, max_link_mm=0.45)) == n_runs


def test_a_segment_without_xy_motion_lays_no_bead_and_riding_over_it_does_not_fail():
    zm = _plane()
    pts = _on(zm, [2.0, 3.0, 3.0, 4.0], 5.0)
    pts[2, 2] += 0.05  # a lift in place inside the run (a raised chain's step): no XY motion
    run = _run(pts)
    beads = laid_beads(run, zm.origin_mm, 1.75)
    assert beads.move.size == 2 and np.all(np.hypot(*(beads.end_mm - beads.start_mm)[:, :2].T) > 0)
    flat = laid_beads(_run(_on(zm, [2.0, 3.0, 4.0], 5.0)), zm.origin_mm, 1.75)
    assert beads.height_mm[0] == flat.height_mm[0] and np.all(beads.height_mm > 0)
    # a later run beside it is searched against those beads without a ZeroDivisionError (the bunny's traceback)
    out, _, _ = ride_laid([run, _run(_on(zm, [2.0, 4.0], 5.35))], zm, Nozzle(tip_diameter_mm=1.0), TOL, 0.05)
    assert len(out) == 2
