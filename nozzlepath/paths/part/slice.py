"""The whole part: a planar body under conformal non-planar skin shells, as one typed, collision-free toolpath.

The part is the solid between the bed (z = 0) and the design surface S over the Z-map's
material. :func:`slice_part` prints the planar layers (:mod:`nozzlepath.paths.part.body`) bottom up,
then the shells (:mod:`nozzlepath.paths.part.shells`) from the lowest to the top one, and joins the
runs by travels that clear everything printed before them:

* over the planar body, up to the highest layer printed so far (or the next layer) plus the
  z-hop: all material lies at or below that height, so the tip, cone and block clear it;
* to and on shell j, the exact supremum of shell j's C-space along the move plus the clearance
  (:func:`nozzlepath.paths.travel.travel_between`): everything printed lies at or below S_j.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass, field

import numpy as np
from shapely.geometry import Polygon
from tqdm import tqdm

from ...cspace.nlsurface import nl_surface
from ...cspace.nozzle import Nozzle
from ...cspace.printability import require_printable
from ...cspace.reach import left_surface
from ...deposit.bead import extrusion_spacing_mm
from ...errors import ParameterError, SurfaceError
from ...surface.zmap import ZMap
from ..toolpath import ExtrusionParams, Pass, PlanParams
from ..top.fall_line import FallLineParams, plan_top
from ..top.planner import plan
from ..travel import approach, lift_off, travel_between
from .body import Staircase, infill_area, layer_runs, perimeter_rings, planar_travel, polygons, region
from .laid import laid_top, ride_laid
from .regions import TopRegions, top_regions
from .runs import FEATURES, Run, polyline_mm
from .shells import BeadRule, link_runs, pick_schedule, shell_runs, shell_zmap
from .slice_params import TOP_PATTERNS as TOP_PATTERNS  # the parameter records live without kernels
from .slice_params import SliceParams


@dataclass(frozen=True)
class SlicedPart:
    """A sliced whole part: typed runs and the travels between them.

    ``passes`` are the runs as the G-code writer takes them (:class:`~nozzlepath.paths.toolpath.Pass`
    with absolute E, feature, layer, shell, width and per-segment height), so
    ``nozzlepath.gcode.write.gcode_text(part, ...)`` writes the part.

    ``travels[0]`` comes down from the safe height to the first run, ``travels[k]`` joins run k-1 to
    run k, ``travels[-1]`` lifts off the last run; each an (m, 3) polyline, mm.
    """

    runs: tuple
    travels: tuple
    origin_mm: tuple[float, float]
    safe_z_mm: float
    layer_tops_mm: tuple
    n_shells: int
    printable: bool
    unreachable_fraction: float
    clamped_segments: int
    raised_segments: int
    params: SliceParams
    passes: tuple = field(repr=False)
    regions: TopRegions | None = field(default=None, repr=False)

    @property
    def n_layers(self) -> int:
        return len(self.layer_tops_mm)

    def filament_mm(self, nozzle: Nozzle) -> float:
        return float(sum(r.filament_mm(nozzle.filament_diameter_mm).sum() for r in self.runs))

    def by_feature(self, nozzle: Nozzle) -> dict:
        """Per feature: runs, segments, extruded length (mm) and filament (mm)."""
        out = {}
        for f in FEATURES:
            rs = [r for r in self.runs if r.feature == f]
            if rs:
                out[f] = {"runs": len(rs), "moves": int(sum(len(r.height_mm) for r in rs)),
                          "extruded_length_mm": float(sum(r.length_mm for r in rs)),
                          "filament_mm": float(sum(r.filament_mm(nozzle.filament_diameter_mm).sum() for r in rs))}
        return out


def _check_size(zmap: ZMap, stair: Staircase) -> np.ndarray:
    if np.nanmin(zmap.z) < 0:
        raise SurfaceError(f"the part lies between the bed (z = 0) and the surface, but the surface goes down to "
                           f"{float(np.nanmin(zmap.z)):g} mm: shift it up (all heights >= 0)")
    tops = stair.tops_mm(float(np.nanmax(zmap.z)) + 0.5 * max(stair.layer_mm, stair.first_layer_mm))  # nearest top
    if tops.size > 100_000:
        raise ParameterError(f"layer_height_mm = {stair.layer_mm:g} needs {tops.size} layers for a part "
                             f"{float(np.nanmax(zmap.z)):g} mm tall; at most 100000 (heights are in mm)")
    return tops


class _Joiner:
    """Collects runs in print order and the travel in front of each."""

    def __init__(self, hop_mm: float):
        self.hop = hop_mm
        self.runs: list[Run] = []
        self.travels: list[np.ndarray] = []
        self.top = 0.0

    def add_planar(self, runs):
        for r in runs:
            if self.runs:
                self.travels.append(planar_travel(self.runs[-1].points[-1], r.points[0], self.top, self.hop))
            self.runs.append(r)
            self.top = max(self.top, float(r.points[:, 2].max()))

    def add_shell(self, runs, nls):
        for r in runs:
            if self.runs:
                self.travels.append(travel_between(nls, self.runs[-1].points[-1], r.points[0], self.hop))
            self.runs.append(r)


def slice_part(zmap: ZMap, nozzle: Nozzle | None = None, params: SliceParams | None = None, *,
               progress: bool = False) -> SlicedPart:
    """Slice the solid between the bed and ``zmap`` into planar layers and conformal shells.

    Raises
    ------
    UnprintableError
        The head cannot leave the whole top on the design (``check``'s verdict) and ``require_conformal`` is set.
        Otherwise the top is printed in planar layers where it cannot (:mod:`nozzlepath.paths.part.regions`), or
        in shells on the head's C-space anyway with ``allow_unprintable``.
    SurfaceError, ParameterError
        A surface below the bed, too many layers, or a part too small to print.
    """
    nozzle = nozzle or Nozzle()
    params = params or SliceParams()
    stair, lp = params.stair, params.layers
    tops = _check_size(zmap, stair)
    bar = tqdm(total=len(tops) + stair.skin_layers, unit="layer", desc="slice", file=sys.stderr,
               disable=not (progress and sys.stderr.isatty()))

    # The top first: where the head leaves the design (conformal shells) and where it cannot (planar top layers);
    # with require_conformal an unprintable top is refused before any other work.
    final = nl_surface(zmap, nozzle)
    reach_tol = params.reach_tol_mm or params.tol_mm
    unreachable_share = require_printable(final, reach_tol, not params.require_conformal)
    regions = top_regions(final, reach_tol, lp.width_mm)
    if params.allow_unprintable or not regions.hybrid:
        planar, conformal = None, zmap.mask
    else:
        planar, conformal = regions.planar, regions.conformal
    n = stair.skin_layers if conformal.any() else 0
    face = nozzle.tip_diameter_mm > 0
    # Every shell along the fall lines (descending with a face): with a flat face, the way it leaves the design; on a
    # hybrid top, where the slopes are steep enough for the head to be kept off somewhere, level beads laid across
    # them would stand in the way of their neighbours.
    along = face or planar is not None
    floor = stair.floor_mm(zmap.z, tops, planar) if planar is not None else None

    join = _Joiner(params.z_hop_mm)
    pos = np.array(zmap.origin_mm, dtype=float)
    layers = [region(zmap, stair.layer_field(zmap.z, tops, k, planar)) for k in range(len(tops))]
    layers = [r for r in layers if not r.is_empty]  # nested: empty regions are the top ones
    for k, area in enumerate(layers):
        above = layers[k + lp.support_layers] if k + lp.support_layers < len(layers) else Polygon()
        h = stair.first_layer_mm if k == 0 else stair.layer_mm
        runs = layer_runs(k, float(tops[k]), h, area, above, lp, pos)
        join.add_planar(runs)
        if join.runs:
            pos = join.runs[-1].points[-1, :2]
        bar.update(1)
    tops = tops[:len(layers)]

    outline = region(zmap, np.ones(zmap.shape) if planar is None else np.where(conformal, 1.0, -1.0))
    rings = [xy for poly in polygons(outline) for xy, _ in perimeter_rings(poly, lp.width_mm, lp.perimeters)]
    fill = infill_area(outline, lp.width_mm, lp.perimeters)
    cap = float(extrusion_spacing_mm(lp.width_mm, stair.skin_mm))
    clamped = raised = 0
    nls = {}
    # what is printed before each shell as the simulator reads it back: the body's beads, then the shells'
    printed = laid_top(join.runs, zmap, nozzle) if face else None
    for j in range(1, n + 1):
        # Shell j lies on S_j, raised where the shells below stand above S_{j-1} to a shell height above them:
        # its C-space covers all printed before. With a flat face "above" is the beads the shells below laid as
        # the simulator reads them back (their caps, their perimeters' level tops across a slope, their raised
        # stretches); with a point tip what the head left of the shell below (on the shared peaks' hybrid top the
        # laid beads gave more collisions: 3,280 against 2,442). Where the top is planar, the planar layers'
        # top is the obstacle.
        surface = shell_zmap(zmap, stair, j)
        if j > 1:
            below = printed if face else left_surface(nls[j - 1])
            raised_z = np.where(zmap.mask, np.fmax(surface.z, below + stair.skin_mm), np.nan)
            surface = ZMap(raised_z, zmap.spacing_mm, zmap.origin_mm)
        if planar is not None:
            surface = ZMap(np.where(planar, floor, surface.z), zmap.spacing_mm, zmap.origin_mm)
        nls[j] = nl_surface(surface, nozzle)
        angle = params.shell_angle_deg(j)
        pp = PlanParams(width_mm=lp.width_mm, lambda_max_mm=params.lambda_max_mm, tol_mm=params.tol_mm,
                        angle_deg=angle, pattern="zigzag",
                        pick_schedule_mm=pick_schedule(zmap, angle, lp.width_mm, lp.perimeters, cap),
                        allow_unprintable=True, clearance_mm=params.z_hop_mm,
                        reach_tol_mm=params.reach_tol_mm, perimeters=False)
        fall = _fall_line(params, j, n, along)
        if fall:
            # Streamlines at most w - h apart (the beads' flat tops overlap): that gap is the strip each fills.
            # A flat tip face prints them downhill, the way it leaves the design.
            gap = params.top_gap_mm if j == n else None
            tp = plan_top(nls[j], dataclasses.replace(pp, pattern="fall-line", pick_schedule_mm=None,
                                                      tol_mm=params.top_tol_mm if j == n else params.tol_mm),
                          extrusion=ExtrusionParams(model="bead", bead_height_mm=stair.skin_mm),
                          fall=FallLineParams(descend=face, gap_max_mm=gap))
            spacing = lp.width_mm - stair.skin_mm if gap is None else gap
        else:
            tp = plan(nls[j], params=pp)
            spacing = cap
        rule = BeadRule(zmap, stair, tops, j)
        feature = "top_skin" if j == n else "skin"
        runs = shell_runs([p.points for p in tp.passes], rings, nls[j], rule, fill, width_mm=lp.width_mm,
                          tol_mm=params.tol_mm, spacing_mm=spacing, feature=feature, start_xy=pos,
                          rings_by_height=face)
        clamped += _count_clamped(runs, rule, stair)
        tol = params.top_tol_mm if fall and j == n else params.tol_mm
        if fall:  # streamline ends side by side at the fill boundary: one run, no travel, no free ends
            runs = link_runs(runs, nls[j], rule, fill, tol_mm=tol, max_link_mm=lp.width_mm)
        # Each run against its own shell's beads laid before it where they stand above S_j (a downhill end's cap).
        # A point tip raised hangs its bead higher: at most half a shell height, so the shells do not pile up. A
        # bead under a face rests on its bed when the tip stands up to the face's radius above it: so far it is
        # raised at no cost to the top.
        lift = nozzle.tip_radius_mm if face else 0.5 * stair.skin_mm
        runs, n_raised, laid = ride_laid(runs, nls[j].zmap, nozzle, tol, max_raise_mm=lift, under_mm=printed)
        raised += n_raised
        if face:
            printed = np.fmax(printed, laid)
        join.add_shell(runs, nls[j])
        if join.runs:
            pos = join.runs[-1].points[-1, :2]
        bar.update(1)
    bar.close()
    if not join.runs:
        raise SurfaceError("nothing to print: the part is smaller than a bead")
    top = nls[n].z_nl if n else final.z_nl
    safe_z = float(max(np.nanmax(top), join.top)) + params.z_hop_mm
    travels = [approach(join.runs[0].points[0], safe_z), *join.travels, lift_off(join.runs[-1].points[-1], safe_z)]
    return SlicedPart(runs=tuple(join.runs), travels=tuple(travels), origin_mm=zmap.origin_mm, safe_z_mm=safe_z,
                      layer_tops_mm=tuple(float(t) for t in tops), n_shells=n, printable=unreachable_share == 0,
                      unreachable_fraction=unreachable_share, clamped_segments=clamped, raised_segments=raised,
                      params=params, passes=_passes(join.runs, nozzle), regions=regions)


def _fall_line(params: SliceParams, shell: int, n_shells: int, every: bool) -> bool:
    """Shell ``shell`` is printed along the fall lines: the top one with the fall-line pattern, and every shell where
    ``every`` (a flat tip face, a hybrid top)."""
    return params.top_pattern == "fall-line" and (shell == n_shells or every)



def _passes(runs, nozzle: Nozzle) -> tuple:
    """The runs as the writer's typed passes, E absolute from 0 over the whole part."""
    out, e = [], 0.0
    for k, r in enumerate(runs):
        ev = e + np.concatenate(([0.0], np.cumsum(r.filament_mm(nozzle.filament_diameter_mm))))
        out.append(Pass(r.points, ev, float("nan"), k, kind=r.feature, feature=r.feature, layer=r.layer,
                        shell=r.shell, width_mm=r.width_mm, height_mm=r.height_mm))
        e = float(ev[-1])
    return tuple(out)


def _count_clamped(runs, rule, stair) -> int:
    """Shell segments whose local thickness was above the largest bead (clamped to it)."""
    count = 0
    for r in runs:
        mid = 0.5 * (r.points[:-1] + r.points[1:])
        t, _ = rule.at(mid[:, 0], mid[:, 1])
        count += int(np.count_nonzero(t > stair.max_bead_mm + 1e-9))
    return count


def report(part: SlicedPart, nozzle: Nozzle, *, feed_mm_min: float, travel_feed_mm_min: float,
           retract_mm: float, retract_feed_mm_min: float, retract_min_travel_mm: float = 0.0) -> dict:
    """The ``--json`` report (README, section slice): plain Python values. Travels shorter than
    ``retract_min_travel_mm`` in XY are not retracted (as the writer does)."""
    extrude = float(sum(r.length_mm for r in part.runs))
    travel = float(sum(polyline_mm(t) for t in part.travels))
    moves_extruding = int(sum(len(r.height_mm) for r in part.runs))
    moves_travel = int(sum(len(t) - 1 for t in part.travels))
    xy = [float(np.hypot(*np.diff(np.asarray(t)[:, :2], axis=0).T).sum()) for t in part.travels[1:-1]]
    n_retract = sum(d >= retract_min_travel_mm for d in xy) if retract_mm > 0 else 0
    t_min = extrude / feed_mm_min + travel / travel_feed_mm_min + 2 * retract_mm * n_retract / retract_feed_mm_min
    heights = np.concatenate([r.height_mm for r in part.runs if r.shell > 0] or [np.zeros(0)])
    return {
        "layers": part.n_layers,
        "layer_tops_mm": [part.layer_tops_mm[0], part.layer_tops_mm[-1]] if part.n_layers else [],
        "shells": part.n_shells,
        "runs": len(part.runs),
        "features": part.by_feature(nozzle),
        "extruded_length_mm": extrude,
        "travel_length_mm": travel,
        "filament_mm": part.filament_mm(nozzle),
        "moves": {"extruding": moves_extruding, "travel": moves_travel, "total": moves_extruding + moves_travel},
        "retractions": n_retract,
        "est_print_time_s": 60.0 * t_min,
        "shell_bead_height_mm": ({"min": float(heights.min()), "max": float(heights.max()),
                                  "median": float(np.median(heights))} if heights.size else None),
        "clamped_segments": part.clamped_segments,
        "raised_segments": part.raised_segments,
        "printable": part.printable,
        "unreachable_fraction": part.unreachable_fraction,
        "safe_z_mm": part.safe_z_mm,
    }


