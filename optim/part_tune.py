"""The whole-part tuner: the parameters of ``slice`` for a part and a printer, from a top RMS target, verified.

:func:`tune_part` slices the part once at ``slice``'s defaults (the reference, :func:`optim.part_time.measure`),
calibrates :mod:`optim.part_model` on it (time shares, top RMS and p99), solves the GP for every shell count in
``shells`` with the one compiled problem and takes the fastest; where the prior error model (shares measured on the
shipped dome) leaves no top tol for the target, the reference is sliced again at a finer top tol
(:data:`FINE_TOL_SHARE`) and the line through this part's two slices decides. :func:`verify_part` slices, times
and simulates that choice; where the measured top misses a target or its RMS is more than
:data:`PREDICTION_TOLERANCE` off the prediction, the error model of that kind of top (one shell on the body's
stair steps, or two and more) is refitted to this part's measured slices (:func:`fit_error`: the line through the
reference and the verified slice, later the last two verified) and the GP re-solved (:data:`RECALIBRATIONS`); the
report gives the last verified choice that met the targets (its prediction the best informed; else the last one).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from nozzlepath.checks import number
from nozzlepath.cspace.nozzle import Nozzle
from nozzlepath.deposit.bead import extrusion_spacing_mm
from nozzlepath.errors import ParameterError
from nozzlepath.gcode.printer import PrinterProfile
from nozzlepath.limits import TOLERANCE_MM
from nozzlepath.paths.part.slice_params import QUALITY_RMS_MM, LayerPlan, SliceParams, Staircase
from nozzlepath.paths.toolpath import MachineParams
from nozzlepath.surface.zmap import ZMap

from .model import InfeasibleError
from .part_model import CONSTRAINT_GROUPS, PartData, PartModel, PartSolution
from .part_time import Measured, measure

__all__ = ["CONSTRAINT_GROUPS", "QUALITY_RMS_MM", "PartTuneParams", "PartTuneResult", "tune_part", "verify_part"]

#: Shares of the reference's RMS and p99 that do not shrink with the top tol: measured on the shipped dome at top
#: tol 0.003 and 0.006 mm (3 shells: RMS 0.0024 and 0.0037 mm, p99 0.0028 and 0.0054 mm); the first solve's prior,
#: recalibrated on the verified slice.
RMS_FLOOR_SHARE, P99_FLOOR_SHARE = 0.46, 0.05
#: The p99 of a single shell laid straight on the body's stair steps against two or more (same dome, 0.25 mm
#: layers, top tol 0.005: 0.0079 against 0.0045 mm; RMS 0.0034 against 0.0032).
ONE_SHELL_P99_FACTOR, ONE_SHELL_RMS_FACTOR = 1.75, 1.05
#: Re-solves after a verified slice misses a target or its predicted RMS.
RECALIBRATIONS = 3
#: A verified slice whose top RMS is further than this share from the prediction refits the error model (the
#: issue's bound on the prediction).
PREDICTION_TOLERANCE = 0.10
#: Two slices' top tols closer than this share of the larger one do not fix a slope: the prior's is kept.
MIN_TOL_SPREAD = 0.2
#: Where the prior leaves no top tol for the target, the reference is sliced again at this share of its top tol.
FINE_TOL_SHARE = 1.0 / 3.0
#: The hotend's volumetric flow when the printer profile gives none (mm^3/s): E3D's figure for a V6 with PLA.
DEFAULT_FLOW_MM3_S = 11.0
#: Curvature (1/mm) of the design taken at this percentile of its nodes (a crease's single row is left out).
CURVATURE_PERCENTILE = 99.0


@dataclass(frozen=True)
class PartTuneParams:
    """What the whole-part tuner must meet and the limits it works in (mm, mm/s, mm^3/s).

    Parameters
    ----------
    rms_mm : float
        Top interior RMS target (> 0).
    p99_mm, scallop_mm : float or None
        Top interior p99 bound and the sagitta bound between neighbouring top paths; None: 2.5 x and 1 x ``rms_mm``.
    width_mm, nozzle_mm : float
        Bead width and the nozzle's bore.
    min_layer_mm : float
        Thinnest layer and skin (PrusaSlicer's ``min_layer_height`` default, 0.07 mm).
    lambda_cap_mm : float
        Largest step on the shells.
    flow_mm3_s : float
        The hotend's volumetric flow.
    segments_per_s : float
        Segments per second the controller plans.
    shells : tuple of int
        Shell counts to try.
    """

    rms_mm: float = QUALITY_RMS_MM["normal"]
    p99_mm: float | None = None
    scallop_mm: float | None = None
    width_mm: float = LayerPlan().width_mm
    nozzle_mm: float = 0.4
    min_layer_mm: float = 0.07
    lambda_cap_mm: float = 2.0
    flow_mm3_s: float = DEFAULT_FLOW_MM3_S
    segments_per_s: float = 200.0
    shells: tuple = (1, 2, 3, 4)

    @classmethod
    def for_printer(cls, printer: PrinterProfile, rms_mm: float | None = None) -> PartTuneParams:
        """The defaults with ``printer``'s hotend flow (where its profile gives one) and the RMS target."""
        changes = {} if rms_mm is None else {"rms_mm": rms_mm}
        if printer.max_flow_mm3_s is not None:
            changes["flow_mm3_s"] = printer.max_flow_mm3_s
        return cls(**changes)

    def __post_init__(self):
        s = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        s("rms_mm", TOLERANCE_MM.check("rms_mm", self.rms_mm))
        s("p99_mm", TOLERANCE_MM.check("p99_mm", 2.5 * self.rms_mm if self.p99_mm is None else self.p99_mm))
        s("scallop_mm", TOLERANCE_MM.check("scallop_mm", self.rms_mm if self.scallop_mm is None else self.scallop_mm))
        for name in ("width_mm", "nozzle_mm", "min_layer_mm", "lambda_cap_mm", "flow_mm3_s", "segments_per_s"):
            s(name, number(name, getattr(self, name), low=0.0, low_open=True, high=1e6))
        shells = tuple(self.shells)
        if not shells or any(not isinstance(n, int) or isinstance(n, bool) or not 1 <= n <= 10 for n in shells):
            raise ParameterError(f"shells must be shell counts in 1..10, got {self.shells!r}")
        s("shells", tuple(sorted(set(shells))))


@dataclass(frozen=True)
class Calibration:
    """The reference slice's numbers the model is fitted to."""

    params: SliceParams
    measured: Measured
    kappa_max_per_mm: float


@dataclass(frozen=True)
class PartTuneResult:
    """The tuner's choice: the solution, the SliceParams it maps to, every shell count's outcome, and the timings."""

    params: PartTuneParams
    solution: PartSolution
    slice_params: SliceParams
    candidates: tuple
    calibration: Calibration
    data: PartData
    solve_time_s: float
    wall_time_s: float
    observed: tuple = ()

    def to_dict(self) -> dict:
        sol, ref = self.solution, self.calibration.measured
        return {
            "choice": {"layer_height_mm": sol.body_layer_mm, "skin_layers": sol.inner_shells + 1,
                       "skin_height_mm": sol.skin_mm, "max_bead_height_mm": sol.max_bead_mm,
                       "top_gap_mm": sol.top_gap_mm, "top_tol_mm": sol.top_tol_mm, "lambda_max_mm": sol.lambda_max_mm,
                       "inner_spacing_mm": sol.inner_spacing_mm},
            "predicted": {"print_time_s": sol.time_s, "top_rms_mm": sol.rms_mm, "top_p99_mm": sol.p99_mm},
            "targets": {"top_rms_mm": self.params.rms_mm, "top_p99_mm": self.params.p99_mm,
                        "scallop_mm": self.params.scallop_mm},
            "active_constraints": list(sol.active),
            "candidates": [dict(c) for c in self.candidates],
            "reference": {"print_time_s": ref.time_s, "top_rms_mm": ref.rms_mm, "top_p99_mm": ref.p99_mm,
                          "shares_s": dataclasses.asdict(ref.shares)},
            "status": sol.status,
        }

    def table(self) -> str:
        sol, ref = self.solution, self.calibration.measured
        lines = [
            f"choice: {sol.inner_shells + 1} shells of {sol.skin_mm:.3f} mm (lowest up to {sol.max_bead_mm:.3f} mm),"
            f" body layers {sol.body_layer_mm:.3f} mm, top gap {sol.top_gap_mm:.3f} mm, "
            f"top tol {sol.top_tol_mm:.4f} mm, lambda_max {sol.lambda_max_mm:.2f} mm",
            f"predicted: print time {sol.time_s:.0f} s, top RMS {sol.rms_mm:.4f} mm, p99 {sol.p99_mm:.4f} mm "
            f"(reference slice at the defaults: {ref.time_s:.0f} s, RMS {ref.rms_mm:.4f}, p99 {ref.p99_mm:.4f})",
            f"active: {', '.join(sol.active) or '-'}",
            "shells: " + ", ".join(f"{c['shells']}:{c['time_s']:.0f} s" if c["time_s"] is not None
                                   else f"{c['shells']}:{c['infeasible']}" for c in self.candidates),
            f"solve {1e3 * self.solve_time_s:.1f} ms over {len(self.candidates)} shell count(s), "
            f"tune {self.wall_time_s:.1f} s in all",
        ]
        return "\n".join(lines)


def design_curvature_per_mm(zmap: ZMap) -> float:
    """The design's largest curvature (1/mm): ``|z_xx| + |z_yy|`` at :data:`CURVATURE_PERCENTILE` of its nodes."""
    h = zmap.spacing_mm
    zy, zx = np.gradient(zmap.z, h)
    zyy = np.gradient(zy, h, axis=0)
    zxx = np.gradient(zx, h, axis=1)
    k = np.abs(zxx) + np.abs(zyy)
    k = k[np.isfinite(k)]
    return float(np.percentile(k, CURVATURE_PERCENTILE)) if k.size else 0.0


def choice_params(base: SliceParams, sol: PartSolution) -> SliceParams:
    """``base`` with the solution's layer height, shells, beads, top gap and tol, and lambda_max."""
    stair = dataclasses.replace(base.stair, layer_mm=sol.body_layer_mm, skin_layers=sol.inner_shells + 1,
                                skin_mm=sol.skin_mm, max_bead_mm=sol.max_bead_mm)
    return dataclasses.replace(base, stair=stair, top_gap_mm=sol.top_gap_mm, top_tol_mm=sol.top_tol_mm,
                               lambda_max_mm=sol.lambda_max_mm)


def fit_error(prior: tuple, points: list) -> tuple[float, float]:
    """(floor, slope) of ``error = floor + slope * tol`` through this part's two latest slices.

    ``prior`` is (floor, slope) of the first solve; ``points`` the (top tol, measured error) of the slices of one
    kind of top, oldest first (the reference slice first). With one point the prior stands; with two or more the
    line runs through the last two (slope >= 0), or, where their tols are closer than :data:`MIN_TOL_SPREAD`, with
    the prior's slope through the last one. A line that would cross zero above tol 0 goes through the origin.

    >>> fit_error((0.001, 0.5), [(0.003, 0.0024), (0.008, 0.0034)])
    (0.0018, 0.2)
    """
    floor, slope = prior
    if len(points) < 2:
        return floor, slope
    (t1, m1), (t2, m2) = points[-2], points[-1]
    if abs(t1 - t2) >= MIN_TOL_SPREAD * max(t1, t2):
        slope = max(0.0, (m2 - m1) / (t2 - t1))
    floor = m2 - slope * t2
    if floor < 0.0:
        floor, slope = 0.0, m2 / t2
    return round(floor, 12), round(slope, 12)


def _data(cal: Calibration, p: PartTuneParams, machine: MachineParams, inner: int, seen=None) -> PartData:
    """The GP's numbers for ``inner`` inner shells. ``seen``: {one shell (bool): [(top tol, RMS, p99), ...]} measured
    on verified slices of that kind of top; with any, the error model is :func:`fit_error` through the reference
    slice (for one shell scaled by the one-shell factors) and those."""
    ref, sp = cal.measured, cal.params
    w, h_s = sp.layers.width_mm, sp.stair.skin_mm
    inner_ref = float(np.mean(ref.shares.inner_s)) if ref.shares.inner_s else 0.0
    one = inner == 0
    t_ref = sp.top_tol_mm
    obs = (seen or {}).get(one, [])
    fits = []
    for k, (share, factor) in enumerate(((RMS_FLOOR_SHARE, ONE_SHELL_RMS_FACTOR),
                                         (P99_FLOOR_SHARE, ONE_SHELL_P99_FACTOR))):
        e = (ref.rms_mm, ref.p99_mm)[k] * (factor if one else 1.0)
        floor, slope = fit_error((share * e, (1.0 - share) * e / t_ref), [(t_ref, e)] + [(o[0], o[1 + k]) for o in obs])
        fits.append((floor, max(slope, 1e-6)))
    (rms_floor, k_rms), (p99_floor, k_p99) = fits
    return PartData(
        body_var_s=ref.shares.body_var_s * sp.stair.layer_mm, body_fixed_s=ref.shares.body_fixed_s,
        inner_s=inner_ref * float(extrusion_spacing_mm(w, h_s)), top_s=ref.shares.top_s * (w - h_s),
        inner_shells=inner, rms_floor_mm=rms_floor, k_rms=k_rms, p99_floor_mm=p99_floor, k_p99=k_p99,
        rms_mm=p.rms_mm, p99_mm=p.p99_mm, scallop_mm=p.scallop_mm, kappa_max_per_mm=cal.kappa_max_per_mm,
        width_mm=w, nozzle_mm=p.nozzle_mm, min_bead_mm=sp.stair.min_bead_mm, min_layer_mm=p.min_layer_mm,
        lambda_cap_mm=p.lambda_cap_mm, feed_mm_s=fastest_feed_mm_min(machine) / 60.0, flow_mm3_s=p.flow_mm3_s,
        segments_per_s=p.segments_per_s,
        top_feed_mm_s=dict(machine.feature_feeds_mm_min).get("top_skin", machine.feed_mm_min) / 60.0)


def fastest_feed_mm_min(machine: MachineParams) -> float:
    """The fastest extruding feed ``machine`` prints at (mm/min): the print feed or a feature's."""
    return max([machine.feed_mm_min, *(f for _, f in machine.feature_feeds_mm_min)])


def calibrate(zmap: ZMap, nozzle: Nozzle, printer: PrinterProfile, machine: MachineParams,
              base: SliceParams) -> Calibration:
    """Slice, time and simulate ``base`` (the reference the model scales from)."""
    ref = base if base.stair.skin_layers >= 2 else dataclasses.replace(
        base, stair=dataclasses.replace(base.stair, skin_layers=Staircase().skin_layers))
    return Calibration(ref, measure(zmap, nozzle, ref, machine, printer), design_curvature_per_mm(zmap))


def solve_all(model: PartModel, cal: Calibration, params: PartTuneParams, machine: MachineParams,
              seen=None) -> tuple[PartSolution, PartData, tuple, float]:
    """Solve for every shell count; (the fastest, its data, every count's outcome, solve seconds)."""
    best, candidates, solve_s, last = None, [], 0.0, None
    for n in params.shells:
        data = _data(cal, params, machine, n - 1, seen)
        try:
            sol = model.solve(data)
        except InfeasibleError as exc:
            candidates.append({"shells": n, "time_s": None, "infeasible": exc.constraint, "message": str(exc)})
            last = exc
            continue
        solve_s += sol.solve_time_s
        candidates.append({"shells": n, "time_s": sol.time_s, "infeasible": None, "message": None})
        if best is None or sol.time_s < best[0].time_s - 1e-9:
            best = (sol, data)
    if best is None:
        raise last
    return best[0], best[1], tuple(candidates), solve_s


def tune_part(zmap: ZMap, nozzle: Nozzle, printer: PrinterProfile, machine: MachineParams,
              params: PartTuneParams | None = None, *, base: SliceParams | None = None,
              calibration: Calibration | None = None, model: PartModel | None = None) -> PartTuneResult:
    """Choose ``slice``'s parameters for ``zmap`` on ``printer``: the fastest that the model predicts to meet the
    targets. ``base``: the parameters the choice leaves alone (default ``slice``'s, with the printer's z-hop).

    Raises
    ------
    InfeasibleError
        No shell count meets every constraint; names the constraint and its numbers.
    """
    t0 = time.perf_counter()
    params = params or PartTuneParams()
    base = base or SliceParams(z_hop_mm=printer.z_hop_mm)
    cal = calibration or calibrate(zmap, nozzle, printer, machine, base)
    model = model or PartModel()
    observed = ()
    try:
        sol, data, candidates, solve_s = solve_all(model, cal, params, machine)
    except InfeasibleError as exc:
        if exc.constraint not in ("rms", "p99"):
            raise
        # The prior's floor (a share of the reference's error, measured on the dome) leaves no top tol for the
        # target: this part's own second point, the reference at a finer top tol, fixes its line.
        fine = dataclasses.replace(cal.params, top_tol_mm=FINE_TOL_SHARE * cal.params.top_tol_mm)
        m = measure(zmap, nozzle, fine, machine, printer)
        observed = ((cal.params.stair.skin_layers == 1, fine.top_tol_mm, m.rms_mm, m.p99_mm),)
        sol, data, candidates, solve_s = solve_all(model, cal, params, machine, seen_of(observed))
    return PartTuneResult(params, sol, choice_params(base, sol), candidates, cal, data, solve_s,
                          time.perf_counter() - t0, observed)


def seen_of(observed) -> dict:
    """{one shell (bool): [(top tol, RMS, p99), ...]} of ``observed`` ((one shell, tol, RMS, p99), ...), in order."""
    seen = {}
    for one, *point in observed:
        seen.setdefault(one, []).append(tuple(point))
    return seen


@dataclass(frozen=True)
class PartVerification:
    """The tuner's reported choice measured: predicted beside measured, the targets met or missed, and every
    verified round (``history``: one dict per slice, first solve first)."""

    result: PartTuneResult
    measured: Measured
    rounds: int
    history: tuple = ()

    def errors(self) -> dict:
        sol, m = self.result.solution, self.measured
        return {"print_time": abs(sol.time_s - m.time_s) / m.time_s,
                "top_rms": abs(sol.rms_mm - m.rms_mm) / m.rms_mm if m.rms_mm > 0 else float("inf")}

    def missed(self) -> list[str]:
        return missed_targets(self.result.params, self.measured)

    def to_dict(self) -> dict:
        m, err = self.measured, self.errors()
        return {"measured": {"print_time_s": m.time_s, "top_rms_mm": m.rms_mm, "top_p99_mm": m.p99_mm,
                             "uncovered_share": m.uncovered_share, "runs": m.runs, "z_travel_mm": m.z_travel_mm,
                             "shares_s": dataclasses.asdict(m.shares), "features": m.report["features"]},
                "prediction_error": err, "prediction_within_10_percent": all(e <= 0.10 for e in err.values()),
                "recalibrations": self.rounds, "targets_met": not self.missed(), "missed": self.missed(),
                "rounds": [dict(r) for r in self.history]}

    def table(self) -> str:
        sol, m, err = self.result.solution, self.measured, self.errors()
        return "\n".join([
            "verified (sliced, timed with the printer's motion model, top simulated):",
            f"  print time  predicted {sol.time_s:8.0f} s   measured {m.time_s:8.0f} s   "
            f"error {100 * err['print_time']:5.1f} %",
            f"  top RMS     predicted {sol.rms_mm:8.4f} mm  measured {m.rms_mm:8.4f} mm  "
            f"error {100 * err['top_rms']:5.1f} %",
            f"  top p99     predicted {sol.p99_mm:8.4f} mm  measured {m.p99_mm:8.4f} mm",
            f"  targets: {'met' if not self.missed() else 'NOT MET: ' + '; '.join(self.missed())}"
            + (f" (after {self.rounds} recalibration)" if self.rounds else ""),
        ])


def missed_targets(params: PartTuneParams, m: Measured) -> list[str]:
    """The targets of ``params`` that the measured slice ``m`` misses, each as a sentence (empty: all met)."""
    out = []
    if m.rms_mm > params.rms_mm:
        out.append(f"top interior RMS {m.rms_mm:.4f} mm over the target {params.rms_mm:g} mm")
    if m.p99_mm > params.p99_mm:
        out.append(f"top interior p99 {m.p99_mm:.4f} mm over the bound {params.p99_mm:g} mm")
    return out


def _round(sol: PartSolution, m: Measured) -> dict:
    return {"skin_layers": sol.inner_shells + 1, "top_tol_mm": sol.top_tol_mm, "predicted_time_s": sol.time_s,
            "measured_time_s": m.time_s, "predicted_rms_mm": sol.rms_mm, "measured_rms_mm": m.rms_mm,
            "predicted_p99_mm": sol.p99_mm, "measured_p99_mm": m.p99_mm}


def verify_part(result: PartTuneResult, zmap: ZMap, nozzle: Nozzle, printer: PrinterProfile,
                machine: MachineParams, *, model: PartModel | None = None) -> PartVerification:
    """Slice, time and simulate ``result``'s choice; refit the error model and re-solve where it misses a target
    or its predicted RMS (:data:`PREDICTION_TOLERANCE`), up to :data:`RECALIBRATIONS` times; the last verified
    choice that met the targets (else the last) is the one returned."""
    model = model or PartModel()
    tried = [(result, measure(zmap, nozzle, result.slice_params, machine, printer))]
    seen = seen_of(result.observed)
    while len(tried) <= RECALIBRATIONS:
        result, measured = tried[-1]
        sol = result.solution
        off = abs(sol.rms_mm - measured.rms_mm) > PREDICTION_TOLERANCE * measured.rms_mm
        if not (off or missed_targets(result.params, measured)):
            break
        seen.setdefault(sol.inner_shells == 0, []).append((sol.top_tol_mm, measured.rms_mm, measured.p99_mm))
        t0 = time.perf_counter()
        new, data, candidates, solve_s = solve_all(model, result.calibration, result.params, machine, seen)
        result = dataclasses.replace(result, solution=new, data=data, candidates=candidates,
                                     slice_params=choice_params(result.slice_params, new),
                                     solve_time_s=result.solve_time_s + solve_s,
                                     wall_time_s=result.wall_time_s + time.perf_counter() - t0)
        if result.slice_params == tried[-1][0].slice_params:
            break
        tried.append((result, measure(zmap, nozzle, result.slice_params, machine, printer)))
    met = [rm for rm in tried if not missed_targets(rm[0].params, rm[1])]
    result, measured = (met or tried)[-1]
    return PartVerification(result, measured, len(tried) - 1, tuple(_round(r.solution, m) for r, m in tried))
