"""The XY-parallel planner (paper, pseudocode after Figure 9): passes, the pick rule, plan().

Passes run along the feed direction u of a :class:`~nozzlepath.paths.raster.RasterFrame` at pick coordinates v.
On each pass the planner starts at the edge of the part and walks to the opposite edge with the paper's step rule
and the line check (:mod:`nozzlepath.paths.top.steps`), and keeps the pick spacing

* dv = min(dv, w * cos(alpha_p)) (capped by ``PlanParams.pick_schedule_mm``);

the next pass is at v + dv. Where the nozzle does not reach the design the pick rule is local
(:mod:`nozzlepath.paths.top.pick`: those points do not set dv, fill lines cover them), and runs shorter than w are
left out (counted). Where a line crosses a jump of the C-space the run breaks and a travel lifts over it; runs
also break where the part ends (NaN) and resume after a travel. Beyond the paper too, the part's boundary loops
are printed first as perimeters (:func:`~nozzlepath.paths.raster.perimeter_loops`): raster passes that end on a
slanted edge leave the edge between their ends uncovered. ``pattern="fall-line"`` plans the fall-line top
(:func:`nozzlepath.paths.top.fall_line.plan_top`) instead.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from tqdm import tqdm

from ...cspace.nozzle import Nozzle
from ...cspace.printability import require_printable
from ...deposit.bead import bead_height_mm, max_bead_area_mm2
from ...errors import ParameterError, SurfaceError
from ...tolerances import LENGTH_EPS_MM, PICK_SNAP_MM
from ..extrusion import extruder_positions, filament_per_mm
from ..printed import printed_surface
from ..raster import pass_segments, perimeter_loops, raster_frame
from ..toolpath import ExtrusionParams, Pass, PlanParams, Toolpath
from ..travel import approach, lift_off, route_between
from .fall_line import plan_top
from .pick import fill_lines, need_intervals, point_need_mm
from .steps import Walker, resolve_surface, split_runs

# Most raster lines a plan may need (a 200 mm part at 2 um spacing); more is a unit slip, not a plan.
MAX_RASTER_LINES = 100_000


def _check_line_count(params: PlanParams, v_max_mm: float) -> None:
    """ParameterError when the pick spacing allowed (w, capped by the schedule) needs over MAX_RASTER_LINES lines."""
    edges = [0.0] + [v for v, _ in params.pick_schedule_mm or () if 0.0 < v < v_max_mm] + [v_max_mm]
    lines = sum((b - a) / min(params.width_mm, params.pick_cap_mm(a)) for a, b in zip(edges[:-1], edges[1:],
                                                                                       strict=True))
    if lines > MAX_RASTER_LINES:
        by_schedule = any(params.pick_cap_mm(a) < params.width_mm for a in edges[:-1])
        given = f"pick_schedule_mm {params.pick_schedule_mm}" if by_schedule else f"width_mm = {params.width_mm:g}"
        raise ParameterError(f"{given} needs at least {lines:.3g} raster lines over the part's "
                             f"{v_max_mm:g} mm; at most {MAX_RASTER_LINES} are planned (pick spacings are in mm)")


def plan(surface, nozzle: Nozzle | None = None, params: PlanParams | None = None, *,
         extrusion: ExtrusionParams | None = None, progress: bool = False) -> Toolpath:
    """Plan collision-free XY-parallel toolpaths on the NL-surface of ``surface``.

    Perimeters first (``params.perimeters``: the part's boundary loops, so the edges between
    pass ends are covered), then the raster passes, joined by collision-free travels.
    ``params.pattern == "fall-line"`` plans :func:`nozzlepath.paths.top.fall_line.plan_top` instead.

    Parameters
    ----------
    surface : ZMap or NLSurface
        The design surface (its NL-surface is computed for ``nozzle``), or an NL-surface already made.
    nozzle : Nozzle, optional
        Default ``Nozzle()``; with an NLSurface it must be None or the surface's own.
    params : PlanParams, optional
    extrusion : ExtrusionParams, optional
        E per mm of NL-line (paper eq. 2 by default).
    progress : bool
        Show a tqdm bar on stderr (only when stderr is a terminal).

    Returns
    -------
    Toolpath

    Raises
    ------
    UnprintableError
        The nozzle cannot reach the surface within ``params.reach_tolerance_mm`` and ``allow_unprintable``
        is False;
        carries the :class:`~nozzlepath.cspace.printability.PrintabilityReport`.
    """
    params = params or PlanParams()
    if params.pattern == "fall-line":
        return plan_top(surface, params, extrusion=extrusion, nozzle=nozzle, progress=progress)
    extrusion = extrusion or ExtrusionParams()
    nls = resolve_surface(surface, nozzle)
    zm = nls.zmap
    loops = perimeter_loops(zm)
    frame, _, v_max = raster_frame(zm, params.angle_deg, loops=loops)
    _check_line_count(params, v_max)
    unreachable = require_printable(nls, params.reach_tolerance_mm, params.allow_unprintable)
    fld = frame.field(nls)
    walker = Walker(nls, params)
    runs = []  # (points, v_mm, line_index, kind)
    if not params.perimeters:
        loops = []
    for k, loop in enumerate(loops):
        runs += [(r, math.nan, -1 - k, "perimeter") for r in walker.perimeter(loop)]

    min_dv = math.inf
    v, line = 0.0, 0
    half_angle = nls.nozzle.half_angle_deg
    prev = None  # (v, need intervals, backwards) of the last main line, for the fill lines after it
    n_fill = 0
    bar = tqdm(total=round(v_max, 3), unit="mm", desc="plan", file=sys.stderr,
               disable=not (progress and sys.stderr.isatty()))
    while True:
        segs = pass_segments(nls, frame, v)
        backwards = params.pattern == "zigzag" and line % 2 == 1
        main_need, intervals, line_runs = math.inf, [], []
        for a, b in (reversed(segs) if backwards else segs):
            start, dirn = (b, -1.0) if backwards else (a, 1.0)
            pts, brk, u, c, ok = walker.walk_needs(fld, start, b - a, v, dirn)
            need = point_need_mm(c, params.width_mm, half_angle)
            if ok.any():
                main_need = min(main_need, float(need[ok].min()))
            intervals.append(need_intervals(u, np.where(ok, np.inf, need)))  # reached: the main spacing holds
            line_runs += [(r, v, line, "raster") for r in split_runs(pts, brk)]
        if prev is not None:
            fills = fill_lines(np.concatenate(prev[1] + intervals), v - prev[0], params.width_mm)
            for frac, u0, u1 in fills:
                vf = prev[0] + frac * (v - prev[0])
                min_dv = min(min_dv, vf - prev[0] if frac <= 0.5 else v - vf)
                pieces = [(max(a, u0), min(b, u1)) for a, b in pass_segments(nls, frame, vf)]
                for a, b in (reversed(pieces) if prev[2] else pieces):
                    if b - a >= params.width_mm:
                        n_fill += 1
                        pts, brk, _ = walker.walk(fld, b if prev[2] else a, b - a, vf, -1.0 if prev[2] else 1.0)
                        runs += [(r, vf, line - 1, "raster") for r in split_runs(pts, brk)]
        runs += line_runs
        prev = (v, intervals, backwards)
        line += 1
        if v >= v_max - LENGTH_EPS_MM:
            break
        dv = min(main_need if math.isfinite(main_need) else params.width_mm, params.pick_cap_mm(v))
        v_next = v + dv if v + dv < v_max - PICK_SNAP_MM else v_max
        min_dv = min(min_dv, v_next - v)
        bar.update(round(v_next, 3) - round(v, 3))
        v = v_next
    bar.close()
    kept, short = [], []
    for r in runs:  # no run shorter than a bead is printed on its own
        (kept if np.hypot(*np.diff(r[0][:, :2], axis=0).T).sum() >= params.width_mm else short).append(r)
    runs = kept
    if not runs:
        raise SurfaceError("no pass crosses the part: nothing to print")

    rate = filament_per_mm(nls.nozzle, params.width_mm, extrusion)
    area = min(rate * math.pi * nls.nozzle.filament_diameter_mm**2 / 4, max_bead_area_mm2(params.width_mm))
    height = float(bead_height_mm(area, params.width_mm))  # the bead this E per mm lays (G-code annotation)
    passes, e = [], 0.0
    for r, pv, pl, kind in runs:
        ev = extruder_positions(r, rate, e)
        passes.append(Pass(r, ev, float(pv), int(pl), kind, width_mm=params.width_mm, height_mm=height))
        e = float(ev[-1])
    safe_z = float(np.nanmax(nls.z_nl)) + params.clearance_mm
    beads = printed_surface(nls, [(p.points, p.width_mm) for p in passes], params.reach_tolerance_mm)
    travels = [approach(passes[0].points[0], safe_z)]
    for p, q in zip(passes[:-1], passes[1:], strict=True):
        travels.append(route_between(nls, p.points[-1], q.points[0], params.clearance_mm,
                                     z_weight=params.travel_z_weight, leg_mm=params.travel_leg_mm,
                                     printed=beads))
    travels.append(lift_off(passes[-1].points[-1], safe_z))
    return Toolpath(
        passes=tuple(passes), travels=tuple(travels), params=params, extrusion=extrusion,
        origin_mm=zm.origin_mm, safe_z_mm=safe_z, max_gouge_mm=float(walker.gouge),
        max_float_mm=float(walker.float), printable=unreachable == 0,
        unreachable_fraction=unreachable, n_lines=line, n_perimeters=len(loops),
        n_splits=int(walker.splits), n_breaks=int(walker.breaks),
        min_pick_spacing_mm=float(min_dv) if math.isfinite(min_dv) else 0.0,
        n_fill_lines=n_fill, n_short_runs=len(short),
        short_run_length_mm=float(sum(np.linalg.norm(np.diff(r[0], axis=0), axis=1).sum() for r in short)),
    )
