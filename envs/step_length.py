"""StepLengthEnv: choose the length of each NL-line of the paper's XY-parallel planner."""

from __future__ import annotations

import math
from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from nozzlepath.checks import number
from nozzlepath.cspace.field import SAMPLE_CELLS
from nozzlepath.cspace.nlsurface import nl_surface
from nozzlepath.cspace.nozzle import Nozzle
from nozzlepath.errors import NozzlePathError, ParameterError
from nozzlepath.paths.raster import pass_segments, raster_frame
from nozzlepath.paths.toolpath import PlanParams
from nozzlepath.paths.top.steps import MIN_STEP_CELLS, step_rule
from nozzlepath.surface.zmap import ZMap

from .actions import StepActions, parse_fractions
from .common import checked_nozzle, checked_render_mode, checked_surfaces, render_figure, rgb_frame
from .profile import (
    advance,
    greedy_end,
    height_uv,
    nl_line_deviation,
    point_uv,
    profile_features,
    segment_profile,
)
from .surfaces import SurfaceSpec, random_surface

DEFAULT_STEP_FRACTIONS = (0.0625, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1.0)
DEFAULT_LOOKAHEAD_FRACTIONS = (*DEFAULT_STEP_FRACTIONS, 1.25)  # the ladder's rungs and one beyond
SLOPE_SCALE = 2.0  # mean slopes are divided by this (63 deg) before clipping to [-1, 1]
SAG_SCALE_TOL = 4.0  # chord sags are squashed by tanh(sag / (4 tol))
LOG10_RADIUS_SCALE = 3.0  # radius feature: log10(R / 1 mm) / 3, clipped to [-1, 1]
_N_EXTRA = 6  # alpha_f, alpha_p, radius, rule step, progress, remaining
LINE_CHECKS = ("samples", "planner")
RESET_OPTIONS = ("surface_index",)


def _number(name: str, value, low: float, high: float = math.inf, *, low_open: bool = True) -> float:
    """``value`` as a finite float in (low, high] (or [low, high]); ParameterError naming the range otherwise."""
    return number(name, value, low=low, low_open=low_open, high=None if high == math.inf else high)


class StepLengthEnv(StepActions, gym.Env):
    """Choose the step length (NL-line length) of the paper's XY-parallel toolpath planner.

    ## Description

    The planner (``nozzlepath.paths.top.planner``) covers a design surface with parallel passes in the
    feed direction (raster angle ``angle_deg``); along a pass it emits NL-points on the
    NL-surface (the nozzle's C-space, ``nozzlepath.cspace``) and joins them with straight
    NL-lines. The paper picks each step as lambda = min(lambda_max, 2 sqrt(2 tol R_f)) from a
    circle fitted ahead; here an agent picks it. The environment runs the real planner around
    that choice: ``pass_segments`` lays out each pass (breaking it where the part ends),
    ``step_rule`` gives the inclinations and the rule's own step at every NL-point, the
    horizontal advance is lambda cos(alpha_f) as in the paper (at least ``MIN_STEP_CELLS``
    grid spacings; an end closer than that to the segment's end snaps to it, as in the
    planner), NL-point heights are the planner's ``nlfield.height``, and the next pass is
    min(w min cos(alpha_p), pick cap) further, the last one at the part's far edge. Unlike
    ``plan``, an NL-line over tol is not split: the agent's step stands and is scored. Passes
    run one way (the paper's pattern).

    Each segment of a pass is sampled once (``envs.profile``, at most half a grid spacing
    apart, heights from ``NLSurface.height_at``); a step costs one ``step_rule`` call, one
    height and a loop over the samples strictly between the line's ends, against which its
    deviation is measured (``line_check="samples"``). ``steps.line_deviation`` also bisects
    between samples: with a point tip the two agree to about 3e-5 mm, but a flat tip face's
    C-space carries ripples about 0.01 mm high between samples that only the bisection sees;
    ``line_check="planner"`` scores every line with the planner's check (exact above tol, about
    ten times slower per step).

    ## Action Space

    ``StepLength-v0``: ``Discrete(len(step_fractions))``; action k asks for the step
    lambda = ``step_fractions[k] * lambda_max_mm`` (mm), advancing lambda cos(alpha_f) along the feed.
    ``StepLengthContinuous-v0``: ``Box(-1, 1, (1,), float32)``; a maps linearly to the
    fraction ``min_fraction + (a + 1) / 2 * (1 - min_fraction)`` of lambda_max (a clipped to
    [-1, 1]). An action outside the space (a rung out of range, a non-integer, NaN) raises
    ParameterError.

    ## Observation Space

    ``Box(-1, 1, (2 K + 6,), float32)``, K = ``len(lookahead_fractions)``, all from the
    NL-surface ahead of the current NL-point (what the planner itself sees):

    =======  ==========================================================  =================================
    index    observation                                                 unit / scaling
    =======  ==========================================================  =================================
    0..K-1   mean slope (z(d_k) - z0) / d_k to the point d_k ahead       / 2, clipped to [-1, 1]
    K..2K-1  chord sag z(d_k / 2) - (z0 + z(d_k)) / 2                    tanh(sag / (4 tol))
    2K       feed inclination alpha_f of the NL-surface (``step_rule``)  degrees / 90
    2K+1     pick inclination alpha_p (``step_rule``)                    degrees / 90
    2K+2     circle-fit radius R_f (``step_rule``)                       log10(R / 1 mm) / 3, clipped
    2K+3     the paper rule's step lambda (``step_rule``)                / lambda_max, in [0, 1]
    2K+4     progress along the pass segment                             (u - u_start) / (u_end - u_start)
    2K+5     distance left to the segment's end                          / lambda_max, clipped to [0, 1]
    =======  ==========================================================  =================================

    with d_k = ``lookahead_fractions[k] * lambda_max_mm`` (held at the segment's end).

    ## Rewards

    For the NL-line from the current NL-point to the next, with horizontal advance du (mm) and
    measured deviation dev = max(gouge, float) (mm) against the NL-surface under it:

        reward = w_progress * du / lambda_max                          (progress)
                 - w_point                                             (point: cost per NL-point)
                 - w_violation * [dev > tol]                           (violation)
                 - w_excess * min((dev - tol) / tol, excess_clip_tol)+  (excess)

    ``info["reward_terms"]`` holds the four terms; the reward is their sum. The progress terms
    of an episode add up to the covered length, whatever the policy, so they only shape the
    signal: the return is maximised by covering the part with the fewest NL-points whose lines
    stay within tol, i.e. the longest steps that stay within tolerance.

    ## Starting State

    ``reset`` draws a surface (a random smooth one from ``surface_spec``, or one of the fixed
    ``surfaces``, both from ``np_random``), computes its NL-surface and starts at the first
    NL-point of the first pass, at the part's edge (v = 0 of ``planner.raster_frame``).
    ``options={"surface_index": k}`` picks fixed surface k (the only option; others are refused).
    Surfaces are not checked for printability: the env plans on the NL-surface, as ``plan`` does
    with ``allow_unprintable``.

    ## Episode End

    Termination: the part is covered (the last pass's last segment is done), or ``n_passes``
    passes are done. Truncation: ``max_episode_steps`` at registration (2000).

    ## Arguments

    ===================  ====================  =====================================================
    argument             default               meaning
    ===================  ====================  =====================================================
    surfaces             None                  fixed ZMaps (None: random surfaces from surface_spec)
    surface_spec         SurfaceSpec()         the random generator's parameters (``envs.surfaces``)
    nozzle               Nozzle()              the nozzle
    width_mm             0.45                  path width w, mm
    lambda_max_mm        2.0                   maximum step, mm
    tol_mm               0.01                  tolerance, mm
    angle_deg            0.0                   raster angle, degrees
    continuous           False                 Box action instead of the Discrete ladder
    step_fractions       1/16, 1/8, 1/4 ... 1  the ladder (fractions of lambda_max, increasing)
    min_fraction         1/16                  the continuous action's shortest step
    lookahead_fractions  the ladder and 5/4    profile distances (fractions of lambda_max)
    n_passes             None                  passes per episode (None: the whole part)
    sample_spacing_mm    None                  profile sample spacing (None: half a grid spacing)
    line_check           "samples"             "samples" or "planner" (``steps.line_deviation``)
    w_progress           1                     reward weight of the progress term
    w_point              0.5                   cost of an NL-point
    w_violation          2                     cost of a line over tol
    w_excess             0.5                   weight of the excess over tol
    excess_clip_tol      10                    the excess's cap, in multiples of tol
    ===================  ====================  =====================================================

    ## Version History

    * v0: initial version.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        *,
        render_mode: str | None = None,
        surfaces: Sequence[ZMap] | None = None,
        surface_spec: SurfaceSpec | None = None,
        nozzle: Nozzle | None = None,
        width_mm: float = 0.45,
        lambda_max_mm: float = 2.0,
        tol_mm: float = 0.01,
        angle_deg: float = 0.0,
        continuous: bool = False,
        step_fractions: Sequence[float] = DEFAULT_STEP_FRACTIONS,
        min_fraction: float = 0.0625,
        lookahead_fractions: Sequence[float] = DEFAULT_LOOKAHEAD_FRACTIONS,
        n_passes: int | None = None,
        sample_spacing_mm: float | None = None,
        line_check: str = "samples",
        w_progress: float = 1.0,
        w_point: float = 0.5,
        w_violation: float = 2.0,
        w_excess: float = 0.5,
        excess_clip_tol: float = 10.0,
    ):
        self.render_mode = checked_render_mode(render_mode, self.metadata["render_modes"])
        self.surfaces = checked_surfaces(surfaces, "random ones")
        self.surface_spec = SurfaceSpec() if surface_spec is None else surface_spec
        if not isinstance(self.surface_spec, SurfaceSpec):
            kind = type(surface_spec).__name__
            raise ParameterError(f"surface_spec must be an envs.surfaces.SurfaceSpec, got {kind}")
        self.nozzle = checked_nozzle(nozzle)
        self.params = PlanParams(width_mm=width_mm, lambda_max_mm=lambda_max_mm, tol_mm=tol_mm, angle_deg=angle_deg)
        if not isinstance(continuous, (bool, np.bool_)):
            raise ParameterError(f"continuous must be True or False, got {continuous!r}")
        self.continuous = bool(continuous)
        self.step_fractions = parse_fractions("step_fractions", step_fractions)
        if self.step_fractions[-1] > 1.0:
            raise ParameterError(f"step_fractions must be <= 1 (fractions of lambda_max), got {step_fractions!r}")
        self.min_fraction = _number("min_fraction", min_fraction, 0.0, 1.0 - 1e-9)
        self.lookahead_mm = parse_fractions("lookahead_fractions", lookahead_fractions) * self.params.lambda_max_mm
        if n_passes is not None and (not isinstance(n_passes, (int, np.integer)) or isinstance(n_passes, bool)
                                     or n_passes < 1):
            raise ParameterError(f"n_passes must be None (the whole part) or an integer >= 1, got {n_passes!r}")
        self.n_passes = None if n_passes is None else int(n_passes)
        self.sample_spacing_mm = None if sample_spacing_mm is None else _number("sample_spacing_mm",
                                                                                 sample_spacing_mm, 0.0)
        if line_check not in LINE_CHECKS:
            raise ParameterError(f"line_check must be one of {LINE_CHECKS}, got {line_check!r}")
        self.line_check = line_check
        self._exact = line_check == "planner"
        self.w_progress = _number("w_progress", w_progress, 0.0, low_open=False)
        self.w_point = _number("w_point", w_point, 0.0, low_open=False)
        self.w_violation = _number("w_violation", w_violation, 0.0, low_open=False)
        self.w_excess = _number("w_excess", w_excess, 0.0, low_open=False)
        self.excess_clip_tol = _number("excess_clip_tol", excess_clip_tol, 0.0)

        n_obs = 2 * self.lookahead_mm.size + _N_EXTRA
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(n_obs,), dtype=np.float32)
        if self.continuous:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        else:
            self.action_space = spaces.Discrete(self.step_fractions.size)
        self._nls_cache: dict[int, object] = {}
        self._nls = None
        self._over = False
        self._features = np.zeros(n_obs, dtype=np.float64)

    # --- episode layout -------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        unknown = sorted(set(options) - set(RESET_OPTIONS), key=str)
        if unknown:
            raise ParameterError(f"reset options must be among {RESET_OPTIONS}, got {unknown}")
        if self.surfaces is None:
            if "surface_index" in options:
                raise ParameterError("options['surface_index'] needs fixed surfaces (surfaces=...)")
            self._nls = nl_surface(random_surface(self.np_random, self.surface_spec), self.nozzle)
        else:
            k = options.get("surface_index")
            if k is None:
                k = int(self.np_random.integers(len(self.surfaces)))
            if not isinstance(k, (int, np.integer)) or not 0 <= k < len(self.surfaces):
                raise ParameterError(f"surface_index must be an integer in [0, {len(self.surfaces) - 1}], got {k!r}")
            if k not in self._nls_cache:
                self._nls_cache[k] = nl_surface(self.surfaces[k], self.nozzle)
            self._nls = self._nls_cache[k]
        zm = self._nls.zmap
        self.frame, _, self._v_max = raster_frame(zm, self.params.angle_deg)
        self._fld = self.frame.field(self._nls)
        self._spacing_mm = self.sample_spacing_mm or zm.spacing_mm * SAMPLE_CELLS
        self._step_min_mm = MIN_STEP_CELLS * zm.spacing_mm
        self._v = 0.0
        self._passes_done = 0
        self._n_points = 0
        self._points_xy: list[tuple[float, float]] = []
        self._over = False
        self._load_pass()
        if not self._next_segment():
            raise NozzlePathError("the planner found no pass segment on this surface: nothing to plan")
        return self._observation(), self._info()

    def _load_pass(self) -> None:
        self._segments = pass_segments(self._nls, self.frame, self._v)
        self._seg_index = -1
        self._cos_p_min = 1.0

    def _next_segment(self) -> bool:
        """Move to the next segment (of this pass or the next ones); False when the episode is over.

        Passes as ``nozzlepath.paths.top.planner.plan`` lays them: v = 0 at the part's edge, then
        v += min(w min cos(alpha_p), pick cap), the last pass at v_max.
        """
        while True:
            self._seg_index += 1
            if self._seg_index < len(self._segments):
                u0, u1 = self._segments[self._seg_index]
                self._profile = segment_profile(self._nls, self.frame, self._v, u0, u1, self._spacing_mm)
                self._s = 0.0
                x, y, self._z = point_uv(self._fld, u0, self._v)
                self._visited = [(0.0, self._z)]
                self._emit_point(x, y)
                return True
            self._passes_done += 1
            if self.n_passes is not None and self._passes_done >= self.n_passes:
                return False
            if self._v >= self._v_max - 1e-9:
                return False
            dv = min(self.params.width_mm * self._cos_p_min, self.params.pick_cap_mm(self._v))
            self._v = self._v + dv if self._v + dv < self._v_max - 1e-6 else self._v_max
            self._load_pass()

    def _emit_point(self, x_mm: float, y_mm: float) -> None:
        """Count the NL-point at the current position and evaluate the planner's rule there.

        The pick inclination of every NL-point a step starts from folds into the pass's pick spacing.
        """
        p = self._profile
        remaining = p.length_mm - self._s
        r = step_rule(self._nls, self.frame, p.u_start_mm + self._s, self._v, self.params, remaining_mm=remaining)
        self._rule = (r.lambda_mm, r.radius_mm, r.alpha_f_deg, r.alpha_p_deg)
        if remaining > 1e-9:
            self._cos_p_min = min(self._cos_p_min, math.cos(math.radians(r.alpha_p_deg)))
        self._n_points += 1
        self._points_xy.append((x_mm, y_mm))

    # --- actions ----------------------------------------------------------------------------


    def _feed_per_fraction(self) -> float:
        """Feed advance (mm) per unit fraction: lambda_max cos(alpha_f), the paper's x += lambda cos(alpha_f)."""
        return self.params.lambda_max_mm * math.cos(math.radians(self._rule[2]))

    def end_of(self, action) -> float:
        """Feed distance (from the segment's start, mm) where a step with ``action`` would end."""
        p = self._profile
        return float(advance(self._s, self.fraction_of(action) * self._feed_per_fraction(), self._step_min_mm,
                             p.length_mm))

    def rule_action(self):
        """The paper's rule as an action: lambda = min(lambda_max, 2 sqrt(2 tol R_f)) (discrete: largest rung <= it)."""
        return self.action_for_fraction(self._rule[0] / self.params.lambda_max_mm)

    def greedy_action(self):
        """The exact greedy line search as an action: the longest step whose measured deviation is within tol.

        Continuous: the farthest sample (or the segment's end) within lambda_max whose line stays
        within tol; discrete: the largest rung whose line does (the shortest rung if none). It
        measures lines ahead, which a planner may do; it is a baseline, not part of the observation.
        """
        p = self._profile
        tol = self.params.tol_mm
        if not self.continuous:
            for k in range(self.step_fractions.size - 1, -1, -1):
                s1 = self.end_of(k)
                z1 = height_uv(self._fld, p.u_start_mm + s1, self._v)
                if max(self._line_check(self._s, self._z, s1, z1)) <= tol:
                    return k
            return 0
        per = self._feed_per_fraction()
        s1 = greedy_end(self._fld, p.z_mm, p.spacing_mm, p.u_start_mm, self._v, self._s, self._z, per,
                        self._step_min_mm, p.length_mm, self._exact, tol)
        return self.action_for_fraction((s1 - self._s) / per)

    # --- step ------------------------------------------------------------------------------

    def _line_check(self, s0: float, z0: float, s1: float, z1: float) -> tuple[float, float]:
        """(gouge_mm, float_mm) of the NL-line s0 -> s1 on the current segment (``line_check`` argument)."""
        p = self._profile
        return nl_line_deviation(self._fld, p.z_mm, p.spacing_mm, p.u_start_mm, self._v, s0, z0, s1, z1, self._exact,
                                 self.params.tol_mm)

    def step(self, action):
        if self._nls is None or self._over:
            raise NozzlePathError("the episode is over: call reset() before step()")
        p = self._profile
        s0, z0 = self._s, self._z
        s1 = self.end_of(action)
        x1, y1, z1 = point_uv(self._fld, p.u_start_mm + s1, self._v)
        gouge, flt = self._line_check(s0, z0, s1, z1)
        deviation = max(gouge, flt)
        du = s1 - s0
        tol = self.params.tol_mm
        over = deviation > tol
        terms = {
            "progress": self.w_progress * du / self.params.lambda_max_mm,
            "point": -self.w_point,
            "violation": -self.w_violation if over else 0.0,
            "excess": -self.w_excess * min((deviation - tol) / tol, self.excess_clip_tol) if over else 0.0,
        }
        reward = terms["progress"] + terms["point"] + terms["violation"] + terms["excess"]
        line = {
            "deviation_mm": deviation,
            "gouge_mm": gouge,
            "float_mm": flt,
            "step_mm": math.hypot(du, z1 - z0),
            "advance_mm": du,
            "line_mm": (*self._points_xy[-1], z0, x1, y1, z1),
        }
        self._s, self._z = s1, z1
        self._visited.append((s1, z1))
        self._emit_point(x1, y1)
        terminated = False
        if s1 >= p.length_mm:
            terminated = self._over = not self._next_segment()
        info = self._info()
        info.update(line, reward_terms=terms)
        return self._observation(), float(reward), bool(terminated), False, info

    # --- observation, info, render -----------------------------------------------------------

    def _observation(self) -> np.ndarray:
        p = self._profile
        lam_max = self.params.lambda_max_mm
        f = self._features
        k2 = 2 * self.lookahead_mm.size
        profile_features(p.z_mm, p.spacing_mm, self._s, self._z, self.lookahead_mm, self.params.tol_mm,
                         SLOPE_SCALE, SAG_SCALE_TOL, f)
        lam, radius, alpha_f, alpha_p = self._rule
        f[k2] = alpha_f / 90.0
        f[k2 + 1] = alpha_p / 90.0
        f[k2 + 2] = 1.0 if not math.isfinite(radius) else min(1.0, max(-1.0, math.log10(radius) / LOG10_RADIUS_SCALE))
        f[k2 + 3] = min(1.0, lam / lam_max)
        f[k2 + 4] = self._s / p.length_mm
        f[k2 + 5] = min(1.0, (p.length_mm - self._s) / lam_max)
        return f.astype(np.float32)

    @property
    def nls(self):
        """The current episode's ``nozzlepath.cspace.NLSurface`` (None before the first reset)."""
        return self._nls

    def _info(self) -> dict:
        return {"n_points": self._n_points, "pass_index": self._passes_done, "v_mm": self._v}

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._nls is None:
            raise NozzlePathError("nothing to render yet: call reset() before render()")
        fig, canvas = render_figure()
        top, side = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.6]})
        zm = self._nls.zmap
        x0, x1, y0, y1 = zm.extent_mm
        top.imshow(self._nls.z_nl, origin="lower", extent=(x0, x1, y0, y1), cmap="viridis")
        pts = np.asarray(self._points_xy)
        top.plot(pts[:, 0], pts[:, 1], ".", color="white", ms=1.5)
        top.set(title="NL-points so far", xlabel="x (mm)", ylabel="y (mm)")
        p = self._profile
        side.plot(p.s_mm, p.z_mm, color="0.6", lw=1, label="NL-surface")
        vis = np.asarray(self._visited)
        side.plot(vis[:, 0], vis[:, 1], "o--", color="tab:red", ms=3, lw=1, label="NL-points / lines")
        side.set(title=f"pass {self._passes_done}, v = {self._v:.2f} mm", xlabel="feed from segment start (mm)",
                 ylabel="z (mm)")
        side.legend(loc="best", fontsize=7)
        fig.tight_layout()
        return rgb_frame(canvas)
