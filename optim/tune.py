"""``python -m optim.tune surface.npy``: choose the pick spacing per band and lambda_max for a surface.

Pipeline: surface and nozzle (the ``nozzlepath`` flags) -> NL-surface -> printability (exit 3 unless
``--allow-unprintable``) -> per-band geometry at each candidate raster angle (:mod:`optim.geometry`)
-> the GP (:mod:`optim.model`), compiled once, re-solved per angle -> the cheapest feasible angle ->
the predicted planner output (:mod:`optim.predict`) -> a table, ``--json``, and with ``--plan`` the
real planner's G-code and the check of prediction and tolerances (:mod:`optim.verify`).
"""

from __future__ import annotations

import sys

if __name__ == "__main__":  # ``python -m optim.tune``: a Ctrl-C while the modules below load is one line, exit 130
    try:
        from optim.tune import main
    except KeyboardInterrupt:
        print("nozzlepath: interrupted", file=sys.stderr)
        sys.exit(130)
    sys.exit(main())

import argparse
import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from nozzlepath.checks import number
from nozzlepath.cspace.nlsurface import NLSurface
from nozzlepath.deposit.bead import bead_height_mm
from nozzlepath.errors import ParameterError
from nozzlepath.limits import (
    ANGLE_DEG,
    CLEARANCE_MM,
    FEED_MM_MIN,
    HEIGHT_MM,
    SEGMENT_RATE_PER_S,
    STEP_MM,
    TOLERANCE_MM,
    WIDTH_MM,
)
from nozzlepath.paths.extrusion import filament_per_mm
from nozzlepath.paths.toolpath import ExtrusionParams, MachineParams, PlanParams

from .geometry import BandGeometry, PerimeterGeometry, measure_bands, perimeter_geometry, surface_derivatives
from .model import CONSTRAINT_GROUPS, InfeasibleError, ModelData, ModelSolution, TuneModel, min_step_mm
from .predict import Prediction, predict
from .scallop import cusp_mm, max_spacing_for_scallop

__all__ = ["CONSTRAINT_GROUPS", "TuneParams", "TuneResult", "main", "tune"]

DEFAULT_SCALLOP_MM = 0.1
#: Exit status of ``--plan`` when the planned output misses a tolerance (its G-code and JSON are still written).
EXIT_TOLERANCES_NOT_MET = 4
#: Bounds on the model's size: the GP grows with bands x bins (100 bands took 40 s and 2.6 GB; 40 take 4 s).
MAX_BANDS, MAX_BINS, MAX_BAND_BINS = 50, 50, 500
#: Finest --angle-step (degrees): 180 candidate angles, about 0.1 s each.
MIN_ANGLE_STEP_DEG = 1.0
DEFAULT_ANGLE_STEP_DEG = 15.0
#: Each band's cusp is held under --scallop at this percentile of its cross-slope: the simulator's scallop
#: is a median over the part, and a band's steepest tenth is where its cusps peak.
DEFAULT_SCALLOP_PERCENTILE = 90.0
#: The simulator measures the scallop in a window of two bead widths: the chords' error along the feed within it
#: adds to the cusp across the passes (:func:`optim.geometry.chord_peak_to_valley`).
SCALLOP_WINDOW_WIDTHS = 2.0


@dataclass(frozen=True)
class TuneParams:
    """What the tuner must meet and may choose (mm, mm/min, degrees).

    Parameters
    ----------
    width_mm : float
        Path (bead) width w, > 0; the spacing's cap is w * cos(alpha_p).
    tol_mm : float
        Chord tolerance (the planner's tol), > 0.
    scallop_mm : float
        Largest predicted cusp between neighbouring beads, > 0.
    scallop_percentile : float
        The cusp is held under ``scallop_mm`` at this percentile (0, 100] of each band's cross-slope
        and cross-curvature (100: everywhere; 50: the band's median, as the simulator's metric).
    min_spacing_mm : float or None
        Smallest pick spacing, > 0; None: half the width.
    lambda_cap_mm : float
        Largest lambda_max the tuner may choose, > 0; also the span of the planner's circle fit
        used for the curvature it cannot see.
    feed_mm_min, travel_feed_mm_min : float
        Print and travel feeds, > 0 (the planner's G-code feeds).
    max_segments_per_s : float
        Segments per second the controller plans, > 0: every step >= feed / this.
    max_spacing_ratio : float
        Largest ratio of neighbouring bands' spacings, >= 1.
    n_bands, n_bins : int
        Bands across the passes and curvature bins per band, >= 1.
    pass_weight : float
        Cost of one pass in NL-points (its travel), >= 0.
    angle_deg : float or None
        Feed direction; None: every ``angle_step_deg`` in [0, 180), the cheapest feasible.
    angle_step_deg : float
        Step of the candidate angles, in (0, 180].
    bead_height_mm : float or None
        Bead height for the scallop model, > 0; None: from the planner's extrusion (paper eq. 2) as the
        simulator infers it (the extruded cross-section at the bead width).
    clearance_mm : float
        The planner's travel clearance (for the print-time estimate), >= 0.
    perimeters : bool
        Whether the planner prints the part's boundary loops first (its default).
    """

    width_mm: float = 0.45
    tol_mm: float = 0.01
    scallop_mm: float = DEFAULT_SCALLOP_MM
    scallop_percentile: float = DEFAULT_SCALLOP_PERCENTILE
    min_spacing_mm: float | None = None
    lambda_cap_mm: float = 2.0
    feed_mm_min: float = 1200.0
    travel_feed_mm_min: float = 6000.0
    max_segments_per_s: float = 200.0
    max_spacing_ratio: float = 1.25
    n_bands: int = 8
    n_bins: int = 6
    pass_weight: float = 10.0
    angle_deg: float | None = 0.0
    angle_step_deg: float = DEFAULT_ANGLE_STEP_DEG
    bead_height_mm: float | None = None
    clearance_mm: float = 1.0
    perimeters: bool = True

    def __post_init__(self):
        s = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        # the ranges of nozzlepath.limits, which say why: they keep the model's numbers in floating point too
        for name, bounds in (("width_mm", WIDTH_MM), ("tol_mm", TOLERANCE_MM), ("scallop_mm", TOLERANCE_MM),
                             ("lambda_cap_mm", STEP_MM), ("max_segments_per_s", SEGMENT_RATE_PER_S),
                             ("feed_mm_min", FEED_MM_MIN), ("travel_feed_mm_min", FEED_MM_MIN)):
            s(name, bounds.check(name, getattr(self, name)))
        for name, bounds in (("min_spacing_mm", WIDTH_MM), ("bead_height_mm", HEIGHT_MM)):
            if getattr(self, name) is not None:
                s(name, bounds.check(name, getattr(self, name)))
        if self.min_spacing_mm is None:
            s("min_spacing_mm", self.width_mm / 2.0)
        if self.min_spacing_mm > self.width_mm:
            raise ParameterError(f"min_spacing_mm must be <= width_mm = {self.width_mm}, got {self.min_spacing_mm}")
        q = number("scallop_percentile", self.scallop_percentile, low=0.0, low_open=True)
        if q > 100.0:
            raise ParameterError(f"scallop_percentile must be in (0, 100], got {q}")
        s("scallop_percentile", q)
        s("max_spacing_ratio", number("max_spacing_ratio", self.max_spacing_ratio, low=1.0))
        s("n_bands", number("n_bands", self.n_bands, low=1, high=MAX_BANDS, integer=True))
        s("n_bins", number("n_bins", self.n_bins, low=1, high=MAX_BINS, integer=True))
        if self.n_bands * self.n_bins > MAX_BAND_BINS:
            raise ParameterError(f"n_bands x n_bins must be at most {MAX_BAND_BINS} (the GP's size), got "
                                 f"{self.n_bands} x {self.n_bins}")
        s("pass_weight", number("pass_weight", self.pass_weight, low=0.0, high=1e6))
        if self.angle_deg is not None:
            s("angle_deg", ANGLE_DEG.check("angle_deg", self.angle_deg))
        s("angle_step_deg", number("angle_step_deg", self.angle_step_deg, low=MIN_ANGLE_STEP_DEG, high=180.0))
        s("clearance_mm", CLEARANCE_MM.check("clearance_mm", self.clearance_mm))
        if not isinstance(self.perimeters, (bool, np.bool_)):
            raise ParameterError(f"perimeters must be True or False, got {self.perimeters!r}")
        s("perimeters", bool(self.perimeters))

    def candidate_angles(self) -> np.ndarray:
        """The raster angles to evaluate (degrees): the fixed one, or every step in [0, 180)."""
        if self.angle_deg is not None:
            return np.array([self.angle_deg])
        return np.arange(0.0, 180.0 - 1e-9, self.angle_step_deg)

    def machine(self) -> MachineParams:
        return MachineParams(feed_mm_min=self.feed_mm_min, travel_feed_mm_min=self.travel_feed_mm_min)


def default_bead_height_mm(nls: NLSurface, width_mm: float) -> float:
    """Bead height (mm) the simulator infers from the planner's default extrusion (paper eq. 2) at ``width_mm``."""
    df = nls.nozzle.filament_diameter_mm
    area = filament_per_mm(nls.nozzle, width_mm, ExtrusionParams()) * math.pi * df * df / 4.0
    return float(bead_height_mm(area, width_mm))


def _chords_leave_room(geom: BandGeometry, params: TuneParams) -> None:
    """InfeasibleError where the chords' error along the feed alone takes a band's whole scallop budget."""
    over = np.flatnonzero(geom.has_part & (_chord_pv(geom) >= params.scallop_mm))
    if over.size:
        b = int(over[0])
        raise InfeasibleError(
            f"scallop: in band {b} the chords along the feed alone leave {_chord_pv(geom)[b]:.4f} mm (the planner's "
            f"--tol {params.tol_mm:g} mm on either side of a surface whose curvature changes sign within two bead "
            f"widths), at least the --scallop {params.scallop_mm:g} mm asked at any pick spacing; raise --scallop or "
            f"lower --tol", "scallop")


def _chord_pv(geom: BandGeometry) -> np.ndarray:
    """(n_bands,) mm of the scallop that the chords along the feed take (none where not measured)."""
    return np.zeros(geom.n_bands) if geom.feed_chord_pv_mm is None else geom.feed_chord_pv_mm


def model_data(geom: BandGeometry, perim: PerimeterGeometry, params: TuneParams, bead_h_mm: float) -> ModelData:
    """The GP's numbers for one raster angle."""
    cos_p = np.cos(np.arctan(geom.tan_pick))
    return ModelData(
        band_width_mm=geom.width_mm,
        arc_mm=geom.arc_mm,
        kappa_feed=geom.kappa_feed,
        kappa_unseen=geom.kappa_unseen,
        runs=geom.runs,
        perimeter_arc_mm=perim.arc_mm if params.perimeters else 0.0,
        has_part=geom.has_part,
        coverage_mm=params.width_mm * cos_p,
        scallop_spacing_mm=max_spacing_for_scallop(params.scallop_mm - _chord_pv(geom), params.width_mm, bead_h_mm,
                                                   geom.tan_pick_scallop, geom.kappa_pick,
                                                   floor_mm=params.min_spacing_mm),
        min_spacing_mm=params.min_spacing_mm,
        lambda_cap_mm=params.lambda_cap_mm,
        min_step_mm=min_step_mm(params.feed_mm_min, params.max_segments_per_s),
        tol_mm=params.tol_mm,
        max_ratio=params.max_spacing_ratio,
        pass_weight=params.pass_weight,
    )


@dataclass(frozen=True)
class Candidate:
    """One evaluated raster angle: its GP objective, or the constraint that made it infeasible."""

    angle_deg: float
    objective: float | None
    infeasible: str | None
    message: str | None


@dataclass(frozen=True)
class TuneResult:
    """The tuner's choice for one surface, with the model's view of it.

    ``solution`` is the GP optimum at ``angle_deg``; ``prediction`` the planner output predicted for it;
    ``scallop_pred_mm`` (n_bands,) the scallop model at the chosen spacings.
    """

    params: TuneParams
    angle_deg: float
    geometry: BandGeometry
    solution: ModelSolution
    prediction: Prediction
    candidates: tuple
    bead_height_mm: float
    scallop_pred_mm: np.ndarray
    solve_time_s: float
    wall_time_s: float

    @property
    def lambda_max_mm(self) -> float:
        return self.solution.lambda_max_mm

    @property
    def pick_schedule_mm(self) -> tuple:
        """((v_from_mm, spacing_mm), ...) per band, for ``PlanParams.pick_schedule_mm``."""
        return tuple((float(v), float(s)) for v, s in zip(self.geometry.v_from_mm, self.solution.pick_spacing_mm,
                                                                   strict=True))

    def plan_params(self, **changes) -> PlanParams:
        """The planner's parameters with the chosen angle, lambda_max and pick schedule."""
        p = self.params
        values = dict(width_mm=p.width_mm, lambda_max_mm=self.lambda_max_mm, tol_mm=p.tol_mm,
                      angle_deg=self.angle_deg, pick_schedule_mm=self.pick_schedule_mm, clearance_mm=p.clearance_mm,
                      perimeters=p.perimeters)
        values.update(changes)
        return PlanParams(**values)

    def to_dict(self) -> dict:
        """The ``--json`` keys (README, section tune); no timings, so equal inputs give equal bytes."""
        g, sol, p = self.geometry, self.solution, self.params
        bands = []
        for b in range(g.n_bands):
            bands.append({
                "v_from_mm": float(g.v_from_mm[b]),
                "v_to_mm": float(g.v_from_mm[b] + g.width_mm[b]),
                "spacing_mm": float(sol.pick_spacing_mm[b]),
                "has_part": bool(g.has_part[b]),
                "tan_alpha_p_max": float(g.tan_pick[b]),
                "tan_alpha_p_scallop": float(g.tan_pick_scallop[b]),
                "kappa_pick_per_mm": float(g.kappa_pick[b]),
                "kappa_feed_max_per_mm": float(g.kappa_feed[b].max()),
                "kappa_unseen_per_mm": float(g.kappa_unseen[b]),
                "scallop_pred_mm": float(self.scallop_pred_mm[b]),
                "feed_chord_pv_mm": float(_chord_pv(g)[b]),
                "active": sorted(name for name, where in sol.active.items()
                                 if name not in ("lambda_cap", "chord_unseen") and b in where),
            })
        pred = self.prediction
        return {
            "angle_deg": self.angle_deg,
            "lambda_max_mm": self.lambda_max_mm,
            "pick_schedule_mm": [list(pair) for pair in self.pick_schedule_mm],
            "bands": bands,
            "active_constraints": {k: v for k, v in sol.active.items()},
            "objective": sol.objective,
            "model_passes": sol.passes,
            "model_nl_points": sol.nl_points,
            "predicted_passes": pred.lines,
            "predicted_runs": pred.runs,
            "predicted_nl_points": pred.nl_points,
            "predicted_extrude_length_mm": pred.extrude_length_mm,
            "predicted_print_time_s": pred.print_time_s,
            "bead_height_mm": self.bead_height_mm,
            "candidates": [{"angle_deg": c.angle_deg, "objective": c.objective, "infeasible": c.infeasible}
                           for c in self.candidates],
            "status": sol.status,
            "params": {
                "width_mm": p.width_mm, "tol_mm": p.tol_mm, "scallop_mm": p.scallop_mm,
                "scallop_percentile": p.scallop_percentile,
                "min_spacing_mm": p.min_spacing_mm, "lambda_cap_mm": p.lambda_cap_mm, "feed_mm_min": p.feed_mm_min,
                "max_segments_per_s": p.max_segments_per_s, "max_spacing_ratio": p.max_spacing_ratio,
                "n_bands": p.n_bands, "n_bins": p.n_bins, "pass_weight": p.pass_weight,
            },
        }

    def table(self) -> str:
        """The readable report: chosen values per band, active constraints, predictions."""
        sol = self.solution
        lines = [
            f"raster angle {self.angle_deg:g} deg, lambda_max {self.lambda_max_mm:.4f} mm, "
            f"bead {self.params.width_mm:g} x {self.bead_height_mm:.3f} mm",
            f"{'band':>4} {'v from':>8} {'v to':>8} {'spacing':>8} {'tan ap':>7} {'k_pick':>8} {'k_feed':>8} "
            f"{'scallop':>8}  active",
        ]
        d = self.to_dict()
        for b, band in enumerate(d["bands"]):
            lines.append(
                f"{b:>4} {band['v_from_mm']:>8.3f} {band['v_to_mm']:>8.3f} {band['spacing_mm']:>8.4f} "
                f"{band['tan_alpha_p_max']:>7.4f} {band['kappa_pick_per_mm']:>8.5f} "
                f"{band['kappa_feed_max_per_mm']:>8.5f} "
                f"{band['scallop_pred_mm']:>8.4f}  {', '.join(band['active']) or '-'}"
                + ("" if band["has_part"] else "  (no material)")
            )
        lam_active = [name for name in ("lambda_cap", "chord_unseen") if name in sol.active]
        lines.append(f"lambda_max limited by: {', '.join(lam_active) or 'nothing (the chord rule sets the steps)'}")
        lines.append(
            f"predicted: {self.prediction.lines} passes, {self.prediction.runs} NL-lines, "
            f"{self.prediction.nl_points} NL-points, print time {self.prediction.print_time_s:.0f} s "
            f"(model: {sol.passes:.1f} passes, {sol.nl_points:.0f} NL-points, objective {sol.objective:.0f})"
        )
        feasible = [c for c in self.candidates if c.objective is not None]
        if len(self.candidates) > 1:
            lines.append("angles: " + ", ".join(
                f"{c.angle_deg:g}:{c.objective:.0f}" if c.objective is not None else f"{c.angle_deg:g}:{c.infeasible}"
                for c in self.candidates) + f" ({len(feasible)} feasible)")
        lines.append(f"solve {1e3 * self.solve_time_s:.1f} ms over {len(self.candidates)} angle(s), "
                     f"tune {self.wall_time_s:.2f} s in all")
        return "\n".join(lines)


def tune(nls: NLSurface, params: TuneParams | None = None, *, progress: bool = False) -> TuneResult:
    """Choose the raster angle, lambda_max and pick spacing per band for ``nls``.

    ``progress`` shows a tqdm bar over the candidate angles on stderr (only when it is a terminal).

    Raises
    ------
    InfeasibleError
        No candidate angle meets every constraint; names the constraint (from the fixed angle, or the
        angle that failed last among all).
    """
    t0 = time.perf_counter()
    params = params or TuneParams()
    bead_h = params.bead_height_mm or default_bead_height_mm(nls, params.width_mm)
    if bead_h > params.width_mm:
        raise ParameterError(f"bead height must be <= the width {params.width_mm} mm, got {bead_h} mm")
    deriv = surface_derivatives(nls)
    perim = perimeter_geometry(nls)
    model = TuneModel(params.n_bands, params.n_bins)
    candidates, best, solve_s = [], None, 0.0
    last_error = None
    from tqdm import tqdm

    angles = params.candidate_angles()
    for angle in tqdm(angles, desc="tune", unit="angle", file=sys.stderr,
                      disable=not (progress and len(angles) > 1 and sys.stderr.isatty())):
        geom = measure_bands(deriv, float(angle), params.n_bands, params.n_bins, params.lambda_cap_mm,
                             params.scallop_percentile, tol_mm=params.tol_mm,
                             scallop_window_mm=SCALLOP_WINDOW_WIDTHS * params.width_mm)
        try:
            _chords_leave_room(geom, params)
            sol = model.solve(model_data(geom, perim, params, bead_h))
        except InfeasibleError as exc:
            candidates.append(Candidate(float(angle), None, exc.constraint, str(exc)))
            last_error = exc
            continue
        solve_s += sol.solve_time_s
        candidates.append(Candidate(float(angle), sol.objective, None, None))
        if best is None or sol.objective < best[1].objective - 1e-9:
            best = (geom, sol)
    if best is None:
        if len(candidates) == 1:
            raise last_error
        raise InfeasibleError(
            f"no raster angle meets the tolerances; at {candidates[-1].angle_deg:g} deg: {last_error}",
            last_error.constraint,
        )
    geom, sol = best
    result_angle = geom.angle_deg
    schedule = tuple((float(v), float(s)) for v, s in zip(geom.v_from_mm, sol.pick_spacing_mm, strict=True))
    plan_p = PlanParams(width_mm=params.width_mm, lambda_max_mm=sol.lambda_max_mm, tol_mm=params.tol_mm,
                        angle_deg=result_angle, pick_schedule_mm=schedule, perimeters=params.perimeters)
    pred = predict(deriv, perim, plan_p, feed_mm_min=params.feed_mm_min, travel_feed_mm_min=params.travel_feed_mm_min,
                   lift_mm=params.clearance_mm, fit_window_mm=params.lambda_cap_mm)
    scallop = cusp_mm(sol.pick_spacing_mm, params.width_mm, bead_h, geom.tan_pick_scallop, geom.kappa_pick) \
        + _chord_pv(geom)
    return TuneResult(params, result_angle, geom, sol, pred, tuple(candidates), float(bead_h), scallop, solve_s,
                      time.perf_counter() - t0)


def build_parser() -> argparse.ArgumentParser:
    from nozzlepath.cli.common import add_nozzle_args, add_surface_args
    from nozzlepath.cli.tuned import add_target_args

    d = TuneParams()
    p = argparse.ArgumentParser(
        prog="python -m optim.tune",
        description="Choose pick spacing per band and lambda_max for a surface (a cvxpy geometric program), "
                    "and check the choice against the real planner with --plan.",
    )
    add_surface_args(p)
    add_nozzle_args(p)
    g = p.add_argument_group("tolerances and limits (mm, mm/min)")
    g.add_argument("--width", type=float, default=d.width_mm, metavar="MM", help=f"path width w (default {d.width_mm})")
    g.add_argument("--tol", type=float, default=d.tol_mm, metavar="MM", help=f"chord tolerance (default {d.tol_mm})")
    g.add_argument("--scallop", type=float, default=d.scallop_mm, metavar="MM",
                   help=f"largest cusp between neighbouring beads (default {d.scallop_mm})")
    g.add_argument("--scallop-percentile", type=float, default=d.scallop_percentile, metavar="Q",
                   help="hold each band's cusp under --scallop at this percentile of its cross-slope "
                        f"(default {d.scallop_percentile:g}; 100 = everywhere)")
    g.add_argument("--min-spacing", type=float, default=None, metavar="MM",
                   help="smallest pick spacing (default half the width)")
    g.add_argument("--lambda-cap", type=float, default=d.lambda_cap_mm, metavar="MM",
                   help=f"largest lambda_max to choose (default {d.lambda_cap_mm})")
    g.add_argument("--feed", type=float, default=None, metavar="MM_MIN",
                   help=f"print feed (default {d.feed_mm_min:g}; with --slice, slice's)")
    g.add_argument("--travel-feed", type=float, default=d.travel_feed_mm_min, metavar="MM_MIN",
                   help=f"travel feed (default {d.travel_feed_mm_min:g})")
    g.add_argument("--max-segments-per-s", type=float, default=d.max_segments_per_s, metavar="N",
                   help=f"segments per second the controller plans: steps >= feed / N "
                        f"(default {d.max_segments_per_s:g})")
    g.add_argument("--max-ratio", type=float, default=d.max_spacing_ratio, metavar="R",
                   help=f"largest ratio of neighbouring bands' spacings (default {d.max_spacing_ratio:g})")
    g.add_argument("--bead-height", type=float, default=None, metavar="MM",
                   help="bead height for the scallop model (default: from the planner's extrusion)")
    g.add_argument("--clearance", type=float, default=d.clearance_mm, metavar="MM",
                   help=f"the planner's travel clearance (default {d.clearance_mm:g})")
    m = p.add_argument_group("model")
    m.add_argument("--angle", default="0", metavar="DEG|auto",
                   help="feed direction in degrees, or 'auto': every --angle-step in [0, 180), "
                        "the cheapest (default 0)")
    m.add_argument("--angle-step", type=float, default=d.angle_step_deg, metavar="DEG",
                   help=f"step of the candidate angles for --angle auto (default {d.angle_step_deg:g})")
    m.add_argument("--bands", type=int, default=d.n_bands, metavar="N",
                   help=f"bands across the passes (default {d.n_bands})")
    m.add_argument("--bins", type=int, default=d.n_bins, metavar="N",
                   help=f"curvature bins per band for the step count (default {d.n_bins})")
    m.add_argument("--pass-weight", type=float, default=d.pass_weight, metavar="N",
                   help=f"cost of one pass in NL-points (default {d.pass_weight:g})")
    o = p.add_argument_group("output")
    o.add_argument("--no-perimeters", action="store_true",
                   help="the planner prints no boundary loops (PlanParams.perimeters = False)")
    o.add_argument("--allow-unprintable", action="store_true",
                   help="tune on the NL-surface even where the nozzle cannot reach the design")
    o.add_argument("--json", metavar="OUT.json", help="write the result under the documented keys")
    o.add_argument("--plan", metavar="OUT.gcode",
                   help="run the planner with the chosen values, write its G-code, check prediction and tolerances")
    o.add_argument("--quiet", action="store_true", help="no progress bars")
    w = p.add_argument_group("whole part (--slice): the parameters of `nozzlepath slice` for a printer")
    w.add_argument("--slice", action="store_true",
                   help="choose the whole part's parameters (layer height, shells and their beads, the top's gap and "
                        "tol, lambda_max) for --printer at the fastest predicted print time that meets the top "
                        "target; slice, time and simulate the choice; exit 4 naming a missed target")
    add_target_args(w)
    w.add_argument("--printer", default=None, metavar="NAME|FILE.toml",
                   help="printer profile for --slice (default generic-marlin)")
    w.add_argument("--gcode", metavar="OUT.gcode", help="with --slice: write the verified choice's G-code")
    return p




# TuneParams field (how its refusals start) -> the flag that sets it.
_FLAGS = {"width_mm": "--width", "tol_mm": "--tol", "scallop_mm": "--scallop",
          "scallop_percentile": "--scallop-percentile", "min_spacing_mm": "--min-spacing",
          "lambda_cap_mm": "--lambda-cap", "feed_mm_min": "--feed", "travel_feed_mm_min": "--travel-feed",
          "max_segments_per_s": "--max-segments-per-s", "max_spacing_ratio": "--max-ratio", "n_bands": "--bands",
          "n_bins": "--bins", "n_bands x n_bins": "--bands/--bins",
          "pass_weight": "--pass-weight", "angle_deg": "--angle", "angle_step_deg": "--angle-step",
          "bead_height_mm": "--bead-height", "bead height": "--bead-height", "clearance_mm": "--clearance"}


def params_from_args(args) -> TuneParams:
    """TuneParams from the parsed flags; ParameterError naming the flag for a bad value (before any work)."""
    from nozzlepath.cli.common import naming_flag

    try:
        return _params(args)
    except ParameterError as exc:
        raise naming_flag(exc, _FLAGS) from None


def _params(args) -> TuneParams:
    d = TuneParams()
    text = str(args.angle).strip().lower()
    if text == "auto":
        angle = None
    else:
        try:
            angle = float(text)
        except ValueError:
            raise ParameterError(f"--angle must be a number of degrees or 'auto', got {args.angle!r}") from None
    return TuneParams(
        width_mm=args.width, tol_mm=args.tol, scallop_mm=args.scallop,
        scallop_percentile=args.scallop_percentile, min_spacing_mm=args.min_spacing,
        lambda_cap_mm=args.lambda_cap,
        feed_mm_min=d.feed_mm_min if args.feed is None else args.feed, travel_feed_mm_min=args.travel_feed,
        max_segments_per_s=args.max_segments_per_s, max_spacing_ratio=args.max_ratio, n_bands=args.bands,
        n_bins=args.bins, pass_weight=args.pass_weight, angle_deg=angle, angle_step_deg=args.angle_step,
        bead_height_mm=args.bead_height, clearance_mm=args.clearance, perimeters=not args.no_perimeters,
    )


def run_part(args) -> int:
    """``--slice``: tune the whole part for ``--printer``, verify, report; exit 0, 4 (a target missed) or raise."""
    from nozzlepath.cli.common import EXIT_OK, nozzle_from_args, surface_from_args, surface_inputs
    from nozzlepath.cli.paths import require_suffix
    from nozzlepath.cli.printer_args import printer_from_args, profile_feeds
    from nozzlepath.cli.slice import DEFAULT_MACHINE
    from nozzlepath.cli.tuned import target_rms_mm
    from nozzlepath.fileio import check_outputs, json_bytes, write_outputs
    from nozzlepath.paths.part.slice_params import SliceParams

    from .part_tune import PartTuneParams, tune_part, verify_part

    if args.plan:
        raise ParameterError("--plan and --slice: give one (--plan checks the top pass alone, --slice the part)")
    printer = printer_from_args(args)
    if printer is None:
        raise ParameterError("--printer: --slice needs a printer (its motion limits time the part), got 'none'")
    rms = target_rms_mm(args)
    params = PartTuneParams.for_printer(printer, rms)
    require_suffix(args.json, ".json", "--json")
    require_suffix(args.gcode, ".gcode", "--gcode")
    inputs = surface_inputs(args)
    check_outputs(inputs, {"--json": args.json, "--gcode": args.gcode})
    if args.feed is None:  # the profile's feeds per feature, as `slice` prints them
        machine = profile_feeds(DEFAULT_MACHINE, printer, SliceParams(z_hop_mm=printer.z_hop_mm))
    else:
        machine = dataclasses.replace(DEFAULT_MACHINE, feed_mm_min=args.feed)
    zmap, nozzle = surface_from_args(args), nozzle_from_args(args)
    result = tune_part(zmap, nozzle, printer, machine, params)
    print(result.table())
    check = verify_part(result, zmap, nozzle, printer, machine)
    print(check.result.table())
    print(check.table())
    out = check.result.to_dict()
    out.update(check.to_dict(), printer=printer.name)
    write_outputs(inputs, {"--json": (args.json, json_bytes(out)) if args.json else None,
                           "--gcode": (args.gcode, check.measured.gcode.encode("utf-8")) if args.gcode else None})
    if check.missed():
        print(f"python -m optim.tune: target not met: {'; '.join(check.missed())}", file=sys.stderr)
        return EXIT_TOLERANCES_NOT_MET
    return EXIT_OK


def run(args) -> int:
    """The CLI's work: exit 0, or raise (``run_guarded`` maps errors to exit 2 and 3)."""
    if args.slice:
        return run_part(args)
    if args.target_rms is not None or args.quality or args.gcode or args.printer:
        raise ParameterError("--target-rms, --quality, --printer and --gcode need --slice")
    from nozzlepath.cli.common import (
        EXIT_OK,
        naming_flag,
        nozzle_from_args,
        require_finite_report,
        surface_from_args,
        surface_inputs,
    )
    from nozzlepath.cli.paths import require_suffix
    from nozzlepath.cspace.nlsurface import nl_surface
    from nozzlepath.cspace.printability import check_printability
    from nozzlepath.errors import UnprintableError
    from nozzlepath.fileio import check_outputs, json_bytes, write_outputs

    params = params_from_args(args)
    require_suffix(args.json, ".json", "--json")
    require_suffix(args.plan, ".gcode", "--plan")
    inputs = surface_inputs(args)
    check_outputs(inputs, {"--json": args.json, "--plan": args.plan})
    nls = nl_surface(surface_from_args(args), nozzle_from_args(args))
    report = check_printability(nls, params.tol_mm, suggest_nozzle=False)
    if not report.printable and not args.allow_unprintable:
        raise UnprintableError(report.summary(), report)
    try:
        result = tune(nls, params, progress=not args.quiet)
    except InfeasibleError:
        raise
    except ParameterError as exc:  # a value only the surface shows to be out of range
        raise naming_flag(exc, _FLAGS) from None
    print(result.table())
    out = result.to_dict()
    out["printable"] = bool(report.printable)
    out["unreachable_fraction"] = float(report.unreachable_fraction)
    check = None
    if args.plan:
        from .verify import verify

        check = verify(result, nls, allow_unprintable=args.allow_unprintable, progress=not args.quiet)
        print(check.table())
        out.update(check.to_dict())
    require_finite_report(out, "--feed, --travel-feed, --clearance, --lambda-cap")
    write_outputs(inputs, {"--json": (args.json, json_bytes(out)) if args.json else None,
                           "--plan": (args.plan, check.measured.gcode.encode("utf-8")) if check else None})
    if check is not None and not check.tolerances_met:
        print(f"python -m optim.tune: {check.failures()}", file=sys.stderr)
        return EXIT_TOLERANCES_NOT_MET
    return EXIT_OK


def main(argv=None) -> int:
    from nozzlepath.cli.common import interrupted, run_guarded

    try:
        args = build_parser().parse_args(argv)
    except KeyboardInterrupt:
        return interrupted()
    return run_guarded(run, args)

