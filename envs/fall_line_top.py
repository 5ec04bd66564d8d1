"""FallLineTopEnv: choose the step length along the fall-line planner's streamlines, rewarded by the printed top."""

from __future__ import annotations

import math
from collections.abc import Sequence

import gymnasium as gym
import numba
import numpy as np
from gymnasium import spaces

from nozzlepath.checks import number
from nozzlepath.cspace import field as nlfield
from nozzlepath.cspace.nlsurface import nl_surface
from nozzlepath.cspace.nozzle import Nozzle
from nozzlepath.errors import NozzlePathError, ParameterError
from nozzlepath.gcode.printer import MotionLimits
from nozzlepath.paths.extrusion import filament_per_mm
from nozzlepath.paths.rounding import snap
from nozzlepath.paths.toolpath import QUALITY, ExtrusionParams, MachineParams, PlanParams
from nozzlepath.paths.top.fall_line import (
    FallLineParams,
    checked_step,
    fall_line_paths,
    laid_bead_height_mm,
    polyline_at,
    rule_step,
    top_from_runs,
)
from nozzlepath.paths.top.steps import MIN_STEP_CELLS, Walker, checked_end
from nozzlepath.surface.zmap import ZMap
from nozzlepath.tolerances import LENGTH_EPS_MM

from .actions import StepActions, parse_fractions
from .common import checked_nozzle, checked_render_mode, checked_surfaces, render_figure, rgb_frame
from .outcome import PrintedTop, run_time_s
from .tops import TopSpec, random_top

DEFAULT_STEP_FRACTIONS = (0.0625, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1.0)
DEFAULT_LOOKAHEAD_FRACTIONS = (*DEFAULT_STEP_FRACTIONS, 1.25)
SLOPE_SCALE = 2.0  # mean slopes are divided by this (63 deg) before clipping to [-1, 1]
DEV_SCALE_TOL = 2.0  # a line's deviation enters as tanh(dev / (2 tol))
LOG10_RADIUS_SCALE = 3.0  # radius: log10(R / 1 mm) / 3, clipped to [-1, 1]
_N_EXTRA = 6  # rule step, radius, alpha_f, remaining, progress along the line, lines done
RESET_OPTIONS = ("surface_index",)
GREEDY_BISECTIONS = 12
UM_PER_MM = 1000.0


@numba.njit(cache=True)
def _observe(fld, xs, ys, cum, s, z, look, tol, out):
    """Fill out[0:2K] with the slopes and the signed chord deviations of the NL-lines to the K points ``look`` ahead.

    The NL-surface is sampled along the polyline every half grid spacing from s (heights ``field.height``);
    a line's deviation is line - NL-surface at the sample strictly inside it where that is largest in magnitude
    (> 0: the line floats, as over a concave stretch; < 0: it gouges, as over a convex one). The planner's line
    check samples as densely and also bisects between samples, which a feature need not.
    """
    length = cum[-1]
    k_n = look.shape[0]
    dh = 0.5 * fld.geo.h
    reach = min(look[k_n - 1], length - s)
    n = int(reach / dh) + 1
    zs = np.empty(n)
    for j in range(n):
        xj, yj = polyline_at(xs, ys, cum, s + j * dh)
        zs[j] = nlfield.height(fld, xj, yj)
    for k in range(k_n):
        d = min(look[k], length - s)
        if d <= LENGTH_EPS_MM:
            out[k], out[k_n + k] = 0.0, 0.0
            continue
        x1, y1 = polyline_at(xs, ys, cum, s + d)
        z1 = nlfield.height(fld, x1, y1)
        dev = 0.0
        for j in range(1, n):
            t = j * dh / d
            if t >= 1.0:
                break
            e = (z + t * (z1 - z)) - zs[j]
            if abs(e) > abs(dev):
                dev = e
        out[k] = min(1.0, max(-1.0, (z1 - z) / d / SLOPE_SCALE))
        out[k_n + k] = math.tanh(dev / (DEV_SCALE_TOL * tol))


class FallLineTopEnv(StepActions, gym.Env):
    """Choose the NL-line lengths of the fall-line top (``nozzlepath.paths.top.fall_line``), scored as printed.

    ## Description

    An episode is the top shell of one surface as ``plan_top`` lays it out (without perimeters): the
    streamlines of the NL-surface's gradient and the flat regions' rasters (``fall_line_paths``), each an XY
    polyline walked from its start. At every NL-point the agent asks for the step to the next one, a length
    along the polyline; the planner's own machinery does the rest exactly as ``plan_top`` does: the step is at
    least ``MIN_STEP_CELLS`` grid spacings, runs to the line's end when less than that would be left, its end
    is snapped to the G-code's lattice at ``NLSurface.height_at``, and it is shortened (``steps.shorter``)
    until its NL-line is within tol (``checked_step``), so every top the agent makes is one the planner could
    write (no gouge beyond tol); a line still off at the shortest step is a jump, where the run breaks. The
    paper's rule as a policy (:meth:`rule_action`, continuous) reproduces ``plan_top``'s runs point for point.

    Each step's bead is laid by the simulator's deposit kernel (``envs.outcome.PrintedTop``) as soon as the
    next step fixes its joint (a run's last bead at the run's end); a run shorter than the bead width is
    taken back (``plan_top`` does not print it). At each run's end its time comes from the motion model
    (Klipper's planner, ``estimate_moves``) at ``feed_mm_min`` under ``limits``, from standstill to
    standstill.

    ## Action Space

    ``FallLineTop-v0``: ``Discrete(len(step_fractions))``; action k asks for ``step_fractions[k] * lambda_max_mm``
    of feed. ``FallLineTopContinuous-v0``: ``Box(-1, 1, (1,), float32)``, a maps to the fraction
    ``min_fraction + (a + 1) / 2 * (1 - min_fraction)`` (a clipped to [-1, 1]). An action outside the space
    raises ParameterError.

    ## Observation Space

    ``Box(-1, 1, (2 K + 6,), float32)``, K = ``len(lookahead_fractions)``, what the planner evaluates ahead of
    the tip on the NL-surface, along the current polyline, d_k = ``lookahead_fractions[k] * lambda_max_mm`` ahead
    (held at the line's end):

    =======  =======================================================================  ==============================
    index    observation                                                              unit / scaling
    =======  =======================================================================  ==============================
    0..K-1   mean slope (z(d_k) - z0) / d_k of the NL-line to d_k                     / 2, clipped to [-1, 1]
    K..2K-1  its signed largest deviation line - NL-surface (samples h/2 apart)       tanh(dev / (2 tol))
    2K       the paper's first try ds (``rule_step``)                                 / lambda_max, clipped [0, 1]
    2K+1     its circle-fit radius R_f                                                log10(R / 1 mm) / 3, clipped
    2K+2     its feed inclination alpha_f                                             radians / (pi / 2)
    2K+3     distance left to the polyline's end                                      / lambda_max, clipped [0, 1]
    2K+4     progress along the polyline                                              s / length
    2K+5     polylines done                                                           share of the episode's
    =======  =======================================================================  ==============================

    ## Rewards

    Per step, with SSE_t the sum of (H - S)^2 (mm^2) over the covered interior nodes after the beads laid so
    far (the simulator's deposit), N the interior's node count, T the motion model's time (s) of a run that
    ended at this step (0 otherwise):

        reward = -w_rms * 1000 * (SSE_t - SSE_{t-1}) / (2 N rms_ref_mm)   (error: per um of RMS, linearised)
                 - w_time * T                                          (time: per s)
                 - w_point                                             (point: per NL-point, a G-code move)

    and at the step that finishes the top the error term also carries the correction that makes the episode's
    error terms add up to exactly -w_rms * 1000 * RMS of the finished top (the simulator's interior RMS of H -
    S over the covered nodes, for these beads as written). The per-step term is what the step's bead adds to
    the squared error (d RMS = d SSE / (2 N RMS) near RMS = ``rms_ref_mm``), so a step is charged for its own
    bead; the correction is the difference between that linearisation and the true RMS. ``info["reward_terms"]``
    holds the three terms; the reward is their sum. The time terms add up to the runs' print time (travels between runs
    excluded: the same lines are joined whatever the steps). So the return of a complete top is
    -(w_rms * RMS_um + w_time * T_s + w_point * n_points), and of two tops the one better in RMS and time has
    the higher return. ``info`` also carries ``rms_mm``, ``time_s`` (runs so far) and ``n_points``.

    ## Starting State

    ``reset`` draws a surface (``top_spec``'s seeded tops: smooth, terrain, mesh; or one of the fixed
    ``surfaces``), from ``np_random``, computes its NL-surface and the polylines, and starts at the first
    polyline's start. ``options={"surface_index": k}`` picks fixed surface k.

    ## Episode End

    Termination: every polyline is walked. Truncation: ``max_episode_steps`` at registration (4000).

    ## Arguments

    ===================  =====================  ====================================================
    argument             default                meaning
    ===================  =====================  ====================================================
    surfaces             None                   fixed ZMaps (None: seeded tops from top_spec)
    top_spec             TopSpec()              the seeded tops' parameters (``envs.tops``)
    nozzle               Nozzle()               a point tip (a flat face squeezes beads in order)
    width_mm             0.45                   bead width, mm
    lambda_max_mm        2.0                    longest step, mm
    tol_mm               0.003                  line tolerance (the quality preset's), mm
    bead_height_mm       0.1                    the bead model's height (the quality preset's), mm
    feed_mm_min          1200                   print feed (``MachineParams``'), mm/min
    limits               MotionLimits()         the motion model's limits
    continuous           False                  Box action instead of the Discrete ladder
    step_fractions       1/16, 1/8, 1/4 ... 1   the ladder (fractions of lambda_max)
    min_fraction         1/80                   the continuous action's shortest step (h / 4 at 0.1 mm)
    lookahead_fractions  the ladder and 5/4     observation distances (fractions of lambda_max)
    w_rms                1                      weight per um of interior RMS
    w_time               0.1                    weight per s of print time
    w_point              0                      weight per NL-point
    rms_ref_mm           0.003                  the error term's linearisation point, mm
    ===================  =====================  ====================================================

    ## Version History

    * v0: initial version.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}
    continuous_dtype = np.float64  # the baselines' actions give their steps to the last bit (a Box is float32)

    def __init__(
        self,
        *,
        render_mode: str | None = None,
        surfaces: Sequence[ZMap] | None = None,
        top_spec: TopSpec | None = None,
        nozzle: Nozzle | None = None,
        width_mm: float = 0.45,
        lambda_max_mm: float = 2.0,
        tol_mm: float = QUALITY["tol_mm"],
        bead_height_mm: float = QUALITY["bead_height_mm"],
        feed_mm_min: float = MachineParams().feed_mm_min,
        limits: MotionLimits | None = None,
        continuous: bool = False,
        step_fractions: Sequence[float] = DEFAULT_STEP_FRACTIONS,
        min_fraction: float = 0.0125,
        lookahead_fractions: Sequence[float] = DEFAULT_LOOKAHEAD_FRACTIONS,
        w_rms: float = 1.0,
        w_time: float = 0.1,
        w_point: float = 0.0,
        rms_ref_mm: float = 0.003,
    ):
        self.render_mode = checked_render_mode(render_mode, self.metadata["render_modes"])
        self.surfaces = checked_surfaces(surfaces, "seeded tops")
        self.top_spec = TopSpec() if top_spec is None else top_spec
        if not isinstance(self.top_spec, TopSpec):
            raise ParameterError(f"top_spec must be an envs.tops.TopSpec, got {type(top_spec).__name__}")
        self.nozzle = checked_nozzle(nozzle)
        if self.nozzle.tip_diameter_mm > 0:
            raise ParameterError("nozzle must have a point tip (tip_diameter_mm 0): a flat face squeezes each bead "
                                 "by the ones laid after it, and the printed top would depend on the order")
        self.params = PlanParams(pattern="fall-line", width_mm=width_mm, lambda_max_mm=lambda_max_mm, tol_mm=tol_mm,
                                 perimeters=False, allow_unprintable=True)
        self.extrusion = ExtrusionParams(model="bead", bead_height_mm=bead_height_mm)
        self.fall = FallLineParams()
        self.feed_mm_min = number("feed_mm_min", feed_mm_min, low=0.0, low_open=True)
        self.limits = MotionLimits() if limits is None else limits
        if not isinstance(self.limits, MotionLimits):
            raise ParameterError(f"limits must be a nozzlepath MotionLimits, got {type(limits).__name__}")
        if not isinstance(continuous, (bool, np.bool_)):
            raise ParameterError(f"continuous must be True or False, got {continuous!r}")
        self.continuous = bool(continuous)
        self.step_fractions = parse_fractions("step_fractions", step_fractions)
        if self.step_fractions[-1] > 1.0:
            raise ParameterError(f"step_fractions must be <= 1 (fractions of lambda_max), got {step_fractions!r}")
        self.min_fraction = number("min_fraction", min_fraction, low=0.0, low_open=True, high=1.0, high_open=True)
        self.lookahead_mm = parse_fractions("lookahead_fractions", lookahead_fractions) * self.params.lambda_max_mm
        self.w_rms = number("w_rms", w_rms, low=0.0)
        self.w_time = number("w_time", w_time, low=0.0)
        self.w_point = number("w_point", w_point, low=0.0)
        self.rms_ref_mm = number("rms_ref_mm", rms_ref_mm, low=0.0, low_open=True)
        n_obs = 2 * self.lookahead_mm.size + _N_EXTRA
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(n_obs,), dtype=np.float32)
        if self.continuous:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        else:
            self.action_space = spaces.Discrete(self.step_fractions.size)
        self._features = np.zeros(n_obs, dtype=np.float64)
        self._cache: dict[int, tuple] = {}
        self._nls = None
        self._over = False

    # --- episode layout -------------------------------------------------------------------

    def _layout(self, zmap: ZMap) -> tuple:
        """(NL-surface, polylines as (xs, ys, cum, kind, index)) of a design surface."""
        nls = nl_surface(zmap, self.nozzle)
        streams, rasters = fall_line_paths(nls, self.params, self.extrusion, self.fall)
        lines = []
        todo = [(q, "fall-line", k) for k, q in enumerate(streams)]
        todo += [(q, "flat-raster", len(streams) + k) for k, q in enumerate(rasters)]
        for q, kind, k in todo:
            keep = np.concatenate(([True], np.hypot(*np.diff(q, axis=0).T) > 0.0))
            xs, ys = np.ascontiguousarray(q[keep, 0]), np.ascontiguousarray(q[keep, 1])
            if xs.size >= 2:
                lines.append((xs, ys, np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(xs), np.diff(ys))))), kind, k))
        if not lines:
            raise NozzlePathError("the fall-line planner found no path on this surface: nothing to plan")
        return nls, lines, len(streams) + len(rasters)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        unknown = sorted(set(options) - set(RESET_OPTIONS), key=str)
        if unknown:
            raise ParameterError(f"reset options must be among {RESET_OPTIONS}, got {unknown}")
        if self.surfaces is None:
            if "surface_index" in options:
                raise ParameterError("options['surface_index'] needs fixed surfaces (surfaces=...)")
            zmap, self.surface_kind = random_top(self.np_random, self.top_spec)
            self._nls, self._lines, self._n_lines = self._layout(zmap)
        else:
            k = options.get("surface_index")
            if k is None:
                k = int(self.np_random.integers(len(self.surfaces)))
            if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or not 0 <= k < len(self.surfaces):
                raise ParameterError(f"surface_index must be an integer in [0, {len(self.surfaces) - 1}], got {k!r}")
            if k not in self._cache:
                self._cache[k] = self._layout(self.surfaces[k])
            self._nls, self._lines, self._n_lines = self._cache[k]
            self.surface_kind = "fixed"
        zm = self._nls.zmap
        self._fld = nlfield.field(self._nls)
        self._step_min = MIN_STEP_CELLS * zm.spacing_mm
        height = laid_bead_height_mm(self._nls, self.params.width_mm, self.extrusion)
        self._rate = filament_per_mm(self._nls.nozzle, self.params.width_mm, self.extrusion)
        self._shift = np.array([zm.origin_mm[0], zm.origin_mm[1], 0.0])
        self.printed = PrintedTop(zm, self.params.width_mm, height)
        self.runs: list[tuple[np.ndarray, int, str]] = []
        self.walker = Walker(self._nls, self.params)
        self._line = -1
        self._sse = 0.0
        self._error_sum = 0.0
        self._per_sse = self.w_rms * UM_PER_MM / (2.0 * max(int(self.printed.interior.sum()), 1) * self.rms_ref_mm)
        self._time_s = 0.0
        self._n_points = 0
        self._over = False
        self._next_line()
        return self._observation(), self._info()

    def _next_line(self) -> bool:
        """Start the next polyline (False when all are walked)."""
        self._line += 1
        if self._line >= len(self._lines):
            return False
        xs, ys, cum, _, _ = self._lines[self._line]
        self._s = 0.0
        x, y = snap(xs[0]), snap(ys[0])
        self._start_run(np.array([x, y, nlfield.height(self._fld, x, y)]))
        return True

    def _start_run(self, point: np.ndarray) -> None:
        self._run = [point]
        self._undo: list = []
        self._pending = None  # (p0, p1, prev_dir): the last bead, laid once the next step fixes its joint
        self._run_xy_mm = 0.0
        self._n_points += 1

    def _lay(self, next_dir) -> None:
        if self._pending is not None:
            p0, p1, prev = self._pending
            self._undo.append(self.printed.lay(p0 - self._shift, p1 - self._shift, prev, next_dir))

    def _end_run(self) -> float:
        """Lay the run's last bead; keep the run (its time, s) or take it back if shorter than a bead width (0)."""
        self._lay(None)
        self._pending = None
        if len(self._run) < 2:
            return 0.0
        if self._run_xy_mm < self.params.width_mm:
            for record in reversed(self._undo):
                self.printed.undo(record)
            return 0.0
        _, _, _, kind, k = self._lines[self._line]
        points = np.array(self._run)
        self.runs.append((points, k, kind))
        return run_time_s(points, self.feed_mm_min, self._rate, self.limits)

    # --- actions ----------------------------------------------------------------------------


    def _here(self):
        xs, ys, cum, _, _ = self._lines[self._line]
        x, y, z = self._run[-1]
        return xs, ys, cum, x, y, z

    def rule_action(self):
        """The paper's rule as ``plan_top`` takes it (the first try of ``rule_step``) as an action."""
        xs, ys, cum, _, _, z = self._here()
        ds, _, _ = rule_step(self._fld, xs, ys, cum, self._s, z, self.params.lambda_max_mm, self.params.tol_mm)
        return self.action_for_fraction(ds / self.params.lambda_max_mm)

    def greedy_action(self):
        """The greedy line search: the longest step (up to lambda_max) whose NL-line, as written, is within tol.

        The full step if it is; else a bisection (``GREEDY_BISECTIONS``) between the shortest step and it;
        discrete: the largest rung within tol. A baseline, not part of the observation.
        """
        xs, ys, cum, x, y, z = self._here()
        tol, lam = self.params.tol_mm, self.params.lambda_max_mm

        def ok(ds):  # the step as checked_step takes it: at least step_min, to the end if less would be left
            ds = max(ds, self._step_min)
            s1 = cum[-1] if cum[-1] - (self._s + ds) < self._step_min else self._s + ds
            x1, y1 = polyline_at(xs, ys, cum, s1)
            _, _, _, g, f = checked_end(self._fld, x, y, z, x1, y1, tol)
            return max(g, f) <= tol

        if not self.continuous:
            for k in range(self.step_fractions.size - 1, -1, -1):
                if ok(self.step_fractions[k] * lam):
                    return k
            return 0
        if ok(lam):
            return self.action_for_fraction(1.0)
        lo, hi = 0.0, lam
        for _ in range(GREEDY_BISECTIONS):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        return self.action_for_fraction(lo / lam)

    # --- step ------------------------------------------------------------------------------

    def step(self, action):
        if self._nls is None or self._over:
            raise NozzlePathError("the episode is over: call reset() before step()")
        xs, ys, cum, x, y, z = self._here()
        ds = self.fraction_of(action) * self.params.lambda_max_mm
        s1, x1, y1, z1, g, f, broken, splits = checked_step(self._fld, xs, ys, cum, self._s, x, y, z, ds,
                                                            self.params.tol_mm, self._step_min)
        w = self.walker
        w.splits += splits
        p1 = np.array([x1, y1, z1])
        run_time = 0.0
        if broken:  # a jump of the C-space: the run ends here, the next starts at p1
            w.breaks += 1
            run_time += self._end_run()
            self._start_run(p1)
        else:
            w.gouge, w.float = max(w.gouge, g), max(w.float, f)
            p0 = self._run[-1]
            d = p1[:2] - p0[:2]
            length_xy = math.hypot(d[0], d[1])
            direction = d / length_xy if length_xy > 0 else None
            if direction is not None:
                self._lay(direction)
                prev = None if self._pending is None else self._pending_dir
                self._pending, self._pending_dir = (p0, p1, prev), direction
            self._run.append(p1)
            self._run_xy_mm += length_xy
            self._n_points += 1
        self._s = s1
        terminated = False
        if cum[-1] - s1 <= LENGTH_EPS_MM:
            run_time += self._end_run()
            terminated = self._over = not self._next_line()
        sse = self.printed.sse_mm2
        error = -self._per_sse * (sse - self._sse)
        if terminated:  # the episode's error terms add up to the finished top's RMS
            error = -self.w_rms * UM_PER_MM * self.printed.rms_mm - self._error_sum
        self._sse = sse
        self._error_sum += error
        terms = {"error": error, "time": -self.w_time * run_time, "point": -self.w_point}
        self._time_s += run_time
        reward = terms["error"] + terms["time"] + terms["point"]
        info = self._info()
        info.update(reward_terms=terms, broken=bool(broken), splits=int(splits), run_time_s=run_time)
        obs = np.zeros(self.observation_space.shape, np.float32) if self._over else self._observation()
        return obs, float(reward), bool(terminated), False, info

    # --- observation, info, toolpath, render ---------------------------------------------------

    def _observation(self) -> np.ndarray:
        xs, ys, cum, x, y, z = self._here()
        f = self._features
        lam = self.params.lambda_max_mm
        k2 = 2 * self.lookahead_mm.size
        _observe(self._fld, xs, ys, cum, self._s, z, self.lookahead_mm, self.params.tol_mm, f)
        ds, radius, af = rule_step(self._fld, xs, ys, cum, self._s, z, lam, self.params.tol_mm)
        f[k2] = min(1.0, max(0.0, ds / lam))
        f[k2 + 1] = 1.0 if not math.isfinite(radius) else min(1.0, max(-1.0, math.log10(radius) / LOG10_RADIUS_SCALE))
        f[k2 + 2] = af / (0.5 * math.pi)
        f[k2 + 3] = min(1.0, (cum[-1] - self._s) / lam)
        f[k2 + 4] = self._s / cum[-1]
        f[k2 + 5] = self._line / len(self._lines)
        return f.astype(np.float32)

    @property
    def nls(self):
        """The current episode's ``nozzlepath.cspace.NLSurface`` (None before the first reset)."""
        return self._nls

    def _info(self) -> dict:
        return {"n_points": self._n_points, "line_index": self._line, "rms_mm": self.printed.rms_mm,
                "time_s": self._time_s, "surface_kind": self.surface_kind}

    def toolpath(self):
        """The finished episode's top as ``plan_top``'s Toolpath (its runs ordered and joined by travels)."""
        if not self._over:
            raise NozzlePathError("the top is not finished: step until the episode terminates")
        return top_from_runs(self._nls, self.params, self.extrusion, self.fall, [], list(self.runs), self.walker,
                             n_lines=self._n_lines, n_perimeters=0, unreachable=0.0)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._nls is None:
            raise NozzlePathError("nothing to render yet: call reset() before render()")
        fig, canvas = render_figure()
        top, err = fig.subplots(1, 2)
        zm = self._nls.zmap
        x0, x1, y0, y1 = zm.extent_mm
        top.imshow(self._nls.z_nl, origin="lower", extent=(x0, x1, y0, y1), cmap="viridis")
        for xs, ys, _, _, _ in self._lines:
            top.plot(xs, ys, color="white", lw=0.3)
        pts = np.array(self._run)
        top.plot(pts[:, 0], pts[:, 1], ".-", color="tab:red", ms=2, lw=0.8)
        top.set(title="polylines, current run", xlabel="x (mm)", ylabel="y (mm)")
        e = np.where(self.printed.interior, self.printed.height_mm() - zm.z, np.nan)
        err.imshow(e * UM_PER_MM, origin="lower", extent=(x0, x1, y0, y1), cmap="coolwarm", vmin=-30, vmax=30)
        err.set(title=f"H - S (um), RMS {UM_PER_MM * self.printed.rms_mm:.2f} um", xlabel="x (mm)")
        fig.tight_layout()
        return rgb_frame(canvas)
