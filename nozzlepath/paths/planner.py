"""The XY-parallel planner (paper, pseudocode after Figure 9): raster frame, step rule, passes, plan().

Passes run along the feed direction u of a :class:`RasterFrame` at pick coordinates v. On each
pass the planner starts at the edge of the part and repeats the paper's rule at every NL-point:

* fit a circle through the NL-surface in the feed-forward direction (radius R_f);
  lambda = min(lambda_max, 2 * sqrt(2 * tol * R_f)); flat: R_f = inf, lambda = lambda_max;
* inclinations alpha_f (feed) and alpha_p (pick); u += lambda * cos(alpha_f);
  dv = min(dv, w * cos(alpha_p)) (capped by ``PlanParams.pick_schedule_mm``);

until the opposite edge; the next pass is at v + dv. Where the nozzle does not reach the design
the pick rule is local (:mod:`nozzlepath.paths.pick`: those points do not set dv, fill lines cover
them), and runs shorter than w are left out (counted). Every NL-point's XY is on the G-code's
lattice (:mod:`nozzlepath.paths.rounding`) and its height is ``NLSurface.height_at`` there.
Beyond the paper, every NL-line is checked against the NL-surface (:func:`line_deviation`);
where it gouges or floats by more than tol the step is shortened
(the sagitta grows with the square of the step, so by sqrt(tol / deviation)), down to a
quarter of the grid spacing; a line still off by more than tol at that length crosses a jump
of the C-space (a post entering the cone's rim or the block, where the Lipschitz bound between
samples does not hold) and is not printed: the run breaks there and a travel lifts over it.
Runs also break where the part ends (NaN) and resume after a travel. Beyond the paper too, the
part's boundary loops are printed first as perimeters (:func:`perimeter_loops`): raster passes
that end on a slanted edge leave the edge between their ends uncovered.
"""

from __future__ import annotations

import math
import sys
from typing import NamedTuple

import numba
import numpy as np
from tqdm import tqdm

from ..cspace import field as nlfield
from ..cspace.nlsurface import NLSurface, nl_surface
from ..cspace.nozzle import Nozzle
from ..cspace.printability import check_printability
from ..errors import ParameterError, SurfaceError, UnprintableError
from ..surface.zmap import ZMap
from ..tolerances import LENGTH_EPS_MM, PICK_SNAP_MM
from .bead import bead_height_mm, max_bead_area_mm2
from .extrusion import extruder_positions, filament_per_mm
from .pick import fill_lines, need_intervals, point_need_mm
from .printed import printed_surface
from .raster import RasterFrame, pass_segments, perimeter_loops, raster_frame
from .rounding import snap
from .toolpath import ExtrusionParams, Pass, PlanParams, Toolpath
from .travel import approach, lift_off, route_between

# Shortest step (grid spacings) the line check shortens to before it calls a line a jump.
MIN_STEP_CELLS = 0.25
# Step shortening: new = old * max(SHRINK_FLOOR, SHRINK_MARGIN * sqrt(tol / deviation)).
SHRINK_MARGIN = 0.98
SHRINK_FLOOR = 0.25
# Most raster lines a plan may need (a 200 mm part at 2 um spacing); more is a unit slip, not a plan.
MAX_RASTER_LINES = 100_000


class StepRule(NamedTuple):
    """The paper's rule at one NL-point: step length, feed-forward radius, inclinations."""

    lambda_mm: float
    radius_mm: float
    alpha_f_deg: float
    alpha_p_deg: float


@numba.njit(cache=True)
def _checked_end(fld, x, y, z, x1, y1, tol):
    """The step from NL-point (x, y, z) to XY (x1, y1) as it will be written: the end snapped to the G-code's
    lattice, its height, the line's gouge and float (mm). Returns (x1, y1, z1, gouge, float)."""
    x1, y1 = snap(x1), snap(y1)
    z1 = nlfield.height(fld, x1, y1)
    g, f = nlfield.line_dev(fld, x, y, z, x1, y1, z1, tol)
    return x1, y1, z1, g, f


@numba.njit(cache=True)
def _shorter(ds, step_min, tol, dev):
    """The next step to try (mm) after one that deviates by ``dev`` > tol: the sagitta grows with the square of
    the step, so by sqrt(tol / dev) with a margin, at most a factor SHRINK_FLOOR, never below ``step_min``."""
    return max(step_min, ds * max(SHRINK_FLOOR, SHRINK_MARGIN * math.sqrt(tol / dev)))


@numba.njit(cache=True)
def _circle_radius(d, z0, z1, z2):
    """Radius of the circle through (0, z0), (d, z1), (2d, z2); inf when they are collinear."""
    az = z1 - z0
    bz = z2 - z0
    cross = d * bz - az * 2.0 * d
    if cross == 0.0 or not cross == cross:
        return np.inf
    a = math.hypot(d, az)
    b = math.hypot(d, z2 - z1)
    c = math.hypot(2.0 * d, bz)
    return a * b * c / (2.0 * abs(cross))


@numba.njit(cache=True)
def _rule(fld, u, v, dirn, remaining, lam_max, tol, width):
    """(lambda, R_f, alpha_f, alpha_p) at (u, v); radians; probes stay within ``remaining`` of the feed."""
    h = fld.geo.h
    d = max(min(0.5 * lam_max, 0.5 * remaining), 0.5 * h)
    x, y = nlfield.frame_xy(fld, u, v)
    z0 = nlfield.height(fld, x, y)
    x1, y1 = nlfield.frame_xy(fld, u + dirn * d, v)
    x2, y2 = nlfield.frame_xy(fld, u + 2.0 * dirn * d, v)
    r = _circle_radius(d, z0, nlfield.height(fld, x1, y1), nlfield.height(fld, x2, y2))
    lam = lam_max if r == np.inf else min(lam_max, 2.0 * math.sqrt(2.0 * tol * r))
    xf, yf = nlfield.frame_xy(fld, u + dirn * lam, v)
    zf = nlfield.height(fld, xf, yf)
    af = math.atan2(zf - z0, lam) if zf == zf and z0 == z0 else 0.0
    # Pick inclination: central difference over +-w/2 where both probes are on the part, else one-sided.
    xp, yp = nlfield.frame_xy(fld, u, v + 0.5 * width)
    xm, ym = nlfield.frame_xy(fld, u, v - 0.5 * width)
    inp = nlfield.in_material(fld, xp, yp)
    inm = nlfield.in_material(fld, xm, ym)
    slope = 0.0
    if inp and inm:
        slope = (nlfield.height(fld, xp, yp) - nlfield.height(fld, xm, ym)) / width
    elif inp:
        slope = (nlfield.height(fld, xp, yp) - z0) / (0.5 * width)
    elif inm:
        slope = (z0 - nlfield.height(fld, xm, ym)) / (0.5 * width)
    ap = math.atan(abs(slope)) if slope == slope else 0.0
    return lam, r, af, ap


def step_rule(nls: NLSurface, frame: RasterFrame, u_mm, v_mm, params: PlanParams, *,
              direction: int = 1, remaining_mm: float = math.inf) -> StepRule:
    """The paper's rule at frame point (u, v): lambda = min(lambda_max, 2 sqrt(2 tol R_f)), alpha_f, alpha_p.

    The circle is fitted through the NL-surface at u, u + d, u + 2d along the feed
    (d = lambda_max / 2, at most half of ``remaining_mm``, at least h / 2); alpha_f is the
    inclination of the chord to u + lambda, alpha_p the pick slope over +-w/2 (degrees).
    ``direction`` -1 fits backwards (zigzag's return passes).
    """
    if direction not in (1, -1):
        raise ParameterError(f"direction must be 1 or -1, got {direction!r}")
    lam, r, af, ap = _rule(frame.field(nls), float(u_mm), float(v_mm), float(direction), float(remaining_mm),
                           params.lambda_max_mm, params.tol_mm, params.width_mm)
    return StepRule(float(lam), float(r), math.degrees(af), math.degrees(ap))


def line_deviation(nls: NLSurface, p0_mm, p1_mm, *, stop_mm: float = 0.0) -> tuple[float, float]:
    """(gouge_mm, float_mm): how far the straight NL-line p0 -> p1 dips below / floats above the NL-surface.

    Sampled at most h/2 apart; each gap between samples adds the exact supremum of the C-space minus
    the line over it wherever that beats ``stop_mm`` and the largest gouge so far (0: the exact gouge of
    the whole line; the planner passes its tol, which is faster). Never under-reports a gouge; both
    values are >= 0 (mm).
    """
    (x0, y0, z0), (x1, y1, z1) = (tuple(float(c) for c in p) for p in (p0_mm, p1_mm))
    g, f = nlfield.line_dev(nlfield.field(nls), x0, y0, z0, x1, y1, z1, float(stop_mm))
    return float(g), float(f)


@numba.njit(cache=True)
def _reached(fld, far, u, v, width):
    """Whether the nozzle reaches the design at frame point (u, v) and both pick probes (v +- w/2).

    ``far`` (ny, nx) bool: nodes where the NL-surface stands above the design by more than the reach
    tolerance; a point is reached unless a node of its cell is far.
    """
    geo = fld.geo
    ny, nx = far.shape
    for dv in (0.0, 0.5 * width, -0.5 * width):
        x, y = nlfield.frame_xy(fld, u, v + dv)
        i = min(max(int(math.floor((y - geo.y0) / geo.h)), 0), ny - 2)
        j = min(max(int(math.floor((x - geo.x0) / geo.h)), 0), nx - 2)
        if far[i, j] or far[i + 1, j] or far[i, j + 1] or far[i + 1, j + 1]:
            return False
    return True


@numba.njit(cache=True)
def _march(fld, u_start, length, v, dirn, lam_max, tol, width, step_min, far, out_s, out_x, out_y, out_z,
           out_brk, out_c, out_ok):
    """Walk one segment with the step rule and the line check; returns counts and extremes.

    Work stays bounded where the C-space jumps densely (a steep dome's rim with ``allow_unprintable``):
    after a jump, and wherever the nozzle does not reach the design, a step is at most twice the one
    before (not the full rule's step, shrunk again at every point), and where two
    jumps are closer than the width w the next w/2 is left out unchecked (a run there would be
    shorter than a bead; such runs are not printed anyway).

    Fills ``out_s`` (distance along the feed from the start), ``out_x``, ``out_y`` (the NL-point's XY
    on the G-code's lattice, :mod:`nozzlepath.paths.rounding`: lines are checked as they will be
    written), ``out_z`` (NL height), ``out_brk``
    (True: the line from this point to the next is a jump, not printed), ``out_c`` (cos(alpha_p) at
    the point) and ``out_ok`` (the nozzle reaches the design there and at both pick probes:
    :func:`_reached`). Returns (n_points, min cos(alpha_p), n_splits, n_breaks, max gouge, max float)
    of the printed lines.
    """
    s = 0.0
    x, y = nlfield.frame_xy(fld, u_start, v)
    x, y = snap(x), snap(y)
    z = nlfield.height(fld, x, y)
    out_s[0] = 0.0
    out_x[0] = x
    out_y[0] = y
    out_z[0] = z
    out_brk[0] = False
    out_c[0] = 1.0
    out_ok[0] = True
    n = 1
    cmin = 1.0
    splits = 0
    breaks = 0
    gmax = 0.0
    fmax = 0.0
    run = 0.0  # length of the run since the last jump
    cap = np.inf  # after a jump, steps grow from the shortest again, doubling
    skip = False
    while length - s > LENGTH_EPS_MM:
        if skip:  # jumps closer than w: whatever lies between is shorter than a bead and is not printed
            ds = min(0.5 * width, length - s)
            s1 = s + ds
            x1, y1 = nlfield.frame_xy(fld, u_start + dirn * s1, v)
            x1, y1 = snap(x1), snap(y1)
            z1 = nlfield.height(fld, x1, y1)
            out_brk[n - 1] = True
            breaks += 1
            skip, run, cap = False, 0.0, 2.0 * step_min
            out_s[n], out_x[n], out_y[n], out_z[n], out_brk[n] = s1, x1, y1, z1, False
            out_c[n], out_ok[n] = out_c[n - 1], out_ok[n - 1]
            n += 1
            s, x, y, z = s1, x1, y1, z1
            continue
        lam, _, af, ap = _rule(fld, u_start + dirn * s, v, dirn, length - s, lam_max, tol, width)
        cmin = min(cmin, math.cos(ap))
        out_c[n - 1] = math.cos(ap)
        out_ok[n - 1] = _reached(fld, far, u_start + dirn * s, v, width)
        ds = max(min(lam * math.cos(af), cap), step_min)
        if length - (s + ds) < step_min:
            ds = length - s
        broken = False
        while True:
            s1 = s + ds
            x1, y1 = nlfield.frame_xy(fld, u_start + dirn * s1, v)
            x1, y1, z1, g, f = _checked_end(fld, x, y, z, x1, y1, tol)
            dev = max(g, f)
            if dev <= tol:
                break
            if ds <= step_min * (1.0 + LENGTH_EPS_MM):
                broken = True  # still off by more than tol at the shortest step: a jump of the C-space
                break
            splits += 1
            ds = _shorter(ds, step_min, tol, dev)
        out_brk[n - 1] = broken
        if broken:
            breaks += 1
            skip = run < width
            run, cap = 0.0, 2.0 * step_min
        else:
            gmax = max(gmax, g)
            fmax = max(fmax, f)
            run += ds
            cap = 2.0 * (cap if out_ok[n - 1] else ds)  # off the design (rough C-space): grow from this step
        out_s[n], out_x[n], out_y[n], out_z[n], out_brk[n] = s1, x1, y1, z1, False
        out_c[n], out_ok[n] = out_c[n - 1], out_ok[n - 1]
        n += 1
        s, x, y, z = s1, x1, y1, z1
    return n, cmin, splits, breaks, gmax, fmax


def _runs(points: np.ndarray, brk: np.ndarray) -> list[np.ndarray]:
    """Split a segment's NL-points at the jump lines; runs of a single point print nothing and are dropped."""
    cuts = np.nonzero(brk[:-1])[0] + 1
    return [r for r in np.split(points, cuts) if r.shape[0] >= 2]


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


def _resolve(surface, nozzle):
    if isinstance(surface, NLSurface):
        if nozzle is not None and nozzle != surface.nozzle:
            raise ParameterError("plan() got an NLSurface and a different nozzle; pass the NLSurface alone")
        return surface
    if not isinstance(surface, ZMap):
        raise ParameterError(f"plan() needs a ZMap or an NLSurface, got {type(surface).__name__}")
    return nl_surface(surface, nozzle if nozzle is not None else Nozzle())


class _Walker:
    """Runs the march kernel for one planning job and keeps its counts and extremes."""

    def __init__(self, nls: NLSurface, params: PlanParams):
        self.nls, self.p = nls, params
        self.step_min = MIN_STEP_CELLS * nls.zmap.spacing_mm
        with np.errstate(invalid="ignore"):
            self.far = np.ascontiguousarray(nls.z_nl - nls.zmap.z > params.reach_tolerance_mm)
        self.splits = self.breaks = 0
        self.gouge = self.float = 0.0

    def walk(self, fld, start: float, length: float, v: float, dirn: float):
        """NL-points (n, 3) of one line piece, its jump flags (n,) and min cos(alpha_p)."""
        pts, brk, _, c, _ = self.walk_needs(fld, start, length, v, dirn)
        return pts, brk, float(c[:-1].min()) if len(c) > 1 else 1.0

    def walk_needs(self, fld, start: float, length: float, v: float, dirn: float):
        """As :meth:`walk`, with each point's u (mm), cos(alpha_p) and whether the nozzle reaches the design there.

        Returns (points (n, 3), jump flags (n,), u (n,), cos(alpha_p) (n,), reached (n,) bool).
        """
        cap = int(math.ceil(length / self.step_min)) + 3
        out_s, out_x, out_y, out_z = np.empty(cap), np.empty(cap), np.empty(cap), np.empty(cap)
        out_brk, out_c, out_ok = np.zeros(cap, np.bool_), np.empty(cap), np.zeros(cap, np.bool_)
        p = self.p
        n, _, ns, nb, g, f = _march(fld, start, length, v, dirn, p.lambda_max_mm, p.tol_mm, p.width_mm,
                                    self.step_min, self.far, out_s, out_x, out_y, out_z, out_brk, out_c, out_ok)
        self.splits, self.breaks = self.splits + ns, self.breaks + nb
        self.gouge, self.float = max(self.gouge, g), max(self.float, f)
        pts = np.column_stack((out_x[:n], out_y[:n], out_z[:n]))
        return pts, out_brk[:n], start + dirn * out_s[:n], out_c[:n], out_ok[:n]

    def perimeter(self, loop: np.ndarray) -> list[np.ndarray]:
        """Runs of NL-points along one boundary loop (each straight edge walked with the step rule)."""
        pts, brk = [], []
        for a, b in zip(loop[:-1], loop[1:], strict=True):
            d = b - a
            fld = nlfield.field(self.nls, (float(a[0]), float(a[1])), math.degrees(math.atan2(d[1], d[0])))
            q, k, _ = self.walk(fld, 0.0, float(np.hypot(*d)), 0.0, 1.0)
            pts.append(q[:-1])  # the next edge starts at this edge's end
            brk.append(k[:-1])
        pts.append(q[-1:])
        brk.append(np.zeros(1, np.bool_))
        return _runs(np.concatenate(pts), np.concatenate(brk))


def plan(surface, nozzle: Nozzle | None = None, params: PlanParams | None = None, *,
         extrusion: ExtrusionParams | None = None, progress: bool = False) -> Toolpath:
    """Plan collision-free XY-parallel toolpaths on the NL-surface of ``surface``.

    Perimeters first (``params.perimeters``: the part's boundary loops, so the edges between
    pass ends are covered), then the raster passes, joined by collision-free travels.
    ``params.pattern == "fall-line"`` plans :func:`nozzlepath.paths.fall_line.plan_top` instead.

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
        from .fall_line import plan_top  # imports this module

        return plan_top(surface, params, extrusion=extrusion, nozzle=nozzle, progress=progress)
    extrusion = extrusion or ExtrusionParams()
    nls = _resolve(surface, nozzle)
    zm = nls.zmap
    loops = perimeter_loops(zm)
    frame, _, v_max = raster_frame(zm, params.angle_deg, loops=loops)
    _check_line_count(params, v_max)
    report = check_printability(nls, params.reach_tolerance_mm, suggest_nozzle=False)
    if not report.printable and not params.allow_unprintable:
        raise UnprintableError(report.summary(), report)
    fld = frame.field(nls)
    walker = _Walker(nls, params)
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
            line_runs += [(r, v, line, "raster") for r in _runs(pts, brk)]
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
                        runs += [(r, vf, line - 1, "raster") for r in _runs(pts, brk)]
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
    beads = printed_surface(nls, [p.points for p in passes], params.width_mm, params.reach_tolerance_mm)
    travels = [approach(passes[0].points[0], safe_z)]
    for p, q in zip(passes[:-1], passes[1:], strict=True):
        travels.append(route_between(nls, p.points[-1], q.points[0], params.clearance_mm,
                                     z_weight=params.travel_z_weight, leg_mm=params.travel_leg_mm,
                                     printed=beads))
    travels.append(lift_off(passes[-1].points[-1], safe_z))
    return Toolpath(
        passes=tuple(passes), travels=tuple(travels), params=params, extrusion=extrusion,
        origin_mm=zm.origin_mm, safe_z_mm=safe_z, max_gouge_mm=float(walker.gouge),
        max_float_mm=float(walker.float), printable=bool(report.printable),
        unreachable_fraction=float(report.unreachable_fraction), n_lines=line, n_perimeters=len(loops),
        n_splits=int(walker.splits), n_breaks=int(walker.breaks),
        min_pick_spacing_mm=float(min_dv) if math.isfinite(min_dv) else 0.0,
        n_fill_lines=n_fill, n_short_runs=len(short),
        short_run_length_mm=float(sum(np.linalg.norm(np.diff(r[0], axis=0), axis=1).sum() for r in short)),
    )
