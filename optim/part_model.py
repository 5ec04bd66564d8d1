"""The whole-part tuner's geometric program: layer height, shell beads, top gap and tol; one DPP problem, re-solved.

Decision variables (all positive, mm):

* ``body_layer_mm`` h_b: the planar body's layer height;
* ``skin_mm`` h_s: the shells' bead height (every shell's thickness);
* ``max_bead_mm`` m: the thickest bead of the lowest shell (it fills the body's stair steps);
* ``top_gap_mm`` g: the top shell's largest streamline gap (its smallest is g / 2);
* ``top_tol_mm`` t: the top shell's chord and line-check tolerance;
* ``inner_spacing_mm`` s: the inner shells' raster spacing;
* ``lambda_max_mm`` l: the shells' largest step.

Objective, the predicted print time (s) under the printer's motion model, calibrated on a reference slice of the
same part (:mod:`optim.part_time`): each share of the reference time scales with the count of what it prints:

    time = A / h_b + A0 + n_inner * B / s + C / g + E * (t^-1/2 + 1 / l + h_s / 1 mm)

(A: the body's perimeters, sparse infill and their travels at the reference layer height times it: their layer
count goes as 1 / h_b; A0: solid layers, start and end code, which do not change; B: one inner shell's time times
its spacing; C: the top shell's time times its gap; E: a tie-break of a tenth of a second that takes the largest
tolerance and step and the thinnest skin the other constraints leave: the skin then stays within the lowest shell's
bead range, h_s <= h_b < m). Every term is a posynomial: a GP (``gp=True``).

Constraints, each a named group (the names the report and the refusals use):

* ``rms``: the predicted top interior RMS ``rms_floor + k_rms * t`` <= the target (calibrated, :mod:`optim.part_time`);
* ``p99``: the predicted top interior p99 ``p99_floor + k_p99 * t`` <= its bound;
* ``scallop``: the sagitta between neighbouring top paths, kappa * g^2 / 8 <= the scallop bound;
* ``flat_top``: g + h_s <= w (neighbouring top beads' flat tops overlap: no groove between them);
* ``inner_spacing``: s + (1 - pi/4) h_s <= w (PrusaSlicer's bead spacing, the inner shells' raster);
* ``bead_range``: h_b + min_bead <= m (every column of the lowest shell finds a layer top within its bead range);
* ``bead_aspect``: m <= 0.75 d and h_b <= 0.75 d (d the nozzle's bore; PrusaSlicer's largest layer height);
* ``min_layer``: h_b, h_s >= the thinnest layer (PrusaSlicer's ``min_layer_height``);
* ``volumetric_flow``: feed * w * height <= the hotend's flow, for the body layer, the skin and the thickest bead;
* ``segment_rate``: the chord step sqrt(8 t / kappa_max) >= the top's feed / the controller's segments per second;
* ``lambda_cap``: l <= the cap.

The numbers live in ``cp.Parameter`` objects, so the problem is compiled once and re-solved for every shell count
and every recalibration.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from nozzlepath.deposit.bead import SHAPE_LOSS

from .model import InfeasibleError

#: A constraint counts as active when its left side reaches this share of its right side.
ACTIVE_RATIO = 1.0 - 1e-4
#: A solution is accepted while no constraint's left side exceeds its right side by more than this share.
ACCEPT_VIOLATION = 1e-6
#: Weight (s) of the tie-break terms on the tolerance, the step and the skin: a tenth of a second, far below any print
#: time and enough for the solver to see.
TIE_BREAK_S = 0.1
#: Floor for parameters that are zero (no inner shell): a GP needs positive data.
TINY = 1e-9
#: PrusaSlicer's largest layer height as a share of the nozzle's bore (its ``max_layer_height`` default, 75 %).
MAX_LAYER_SHARE = 0.75

CONSTRAINT_GROUPS = ("rms", "p99", "scallop", "flat_top", "inner_spacing", "bead_range", "bead_aspect", "min_layer",
                     "volumetric_flow", "segment_rate", "lambda_cap")


@dataclass(frozen=True)
class PartData:
    """The numbers of one instance (mm, s, mm/s, mm^3/s).

    Attributes
    ----------
    body_var_s, body_fixed_s : float, s
        A and A0 of the objective (A already times the reference layer height: s mm).
    inner_s, top_s : float, s mm
        B and C of the objective (one inner shell's time times its spacing; the top's time times its gap).
    inner_shells : int
        Shells under the top one (>= 0).
    rms_floor_mm, k_rms, p99_floor_mm, k_p99 : float
        The calibrated error models ``floor + k * t`` (mm; k mm of error per mm of top tol).
    rms_mm, p99_mm, scallop_mm : float, mm
        Targets.
    kappa_max_per_mm : float, 1/mm
        Largest curvature of the design's top (the scallop and the segment rate).
    width_mm, nozzle_mm, min_bead_mm, min_layer_mm, lambda_cap_mm : float, mm
    feed_mm_s : float, mm/s
        The fastest extruding feed (for the flow).
    flow_mm3_s : float, mm^3/s
        The hotend's volumetric flow.
    segments_per_s : float
        Segments per second the controller plans.
    top_feed_mm_s : float or None, mm/s
        The top shell's feed (for the segment rate: its chord steps); None: ``feed_mm_s``.
    """

    body_var_s: float
    body_fixed_s: float
    inner_s: float
    top_s: float
    inner_shells: int
    rms_floor_mm: float
    k_rms: float
    p99_floor_mm: float
    k_p99: float
    rms_mm: float
    p99_mm: float
    scallop_mm: float
    kappa_max_per_mm: float
    width_mm: float
    nozzle_mm: float
    min_bead_mm: float
    min_layer_mm: float
    lambda_cap_mm: float
    feed_mm_s: float
    flow_mm3_s: float
    segments_per_s: float
    top_feed_mm_s: float | None = None

    @property
    def min_step_mm(self) -> float:
        top = self.feed_mm_s if self.top_feed_mm_s is None else self.top_feed_mm_s
        return top / self.segments_per_s

    @property
    def min_tol_mm(self) -> float:
        """The tolerance whose chord step at the largest curvature is the segment-rate step (mm)."""
        return self.kappa_max_per_mm * self.min_step_mm**2 / 8.0


@dataclass(frozen=True)
class PartSolution:
    """The GP's optimum: the chosen values (mm), the predicted time (s), RMS and p99 (mm), active constraints."""

    body_layer_mm: float
    skin_mm: float
    max_bead_mm: float
    top_gap_mm: float
    top_tol_mm: float
    inner_spacing_mm: float
    lambda_max_mm: float
    inner_shells: int
    time_s: float
    rms_mm: float
    p99_mm: float
    active: tuple
    status: str
    solve_time_s: float


def _refuse(name: str, text: str):
    raise InfeasibleError(f"{name}: {text}", name)


def check_feasible(d: PartData) -> None:
    """Raise :class:`InfeasibleError` naming the constraint (with its numbers) that cannot be met, before any solve.

    Each variable's interval is checked on its own (its bounds are monomials of the data or of one other
    variable at its own bound), so an empty interval names the pair of constraints that close it.
    """
    t_min = d.min_tol_mm
    for name, target, c, k in (("rms", d.rms_mm, d.rms_floor_mm, d.k_rms),
                               ("p99", d.p99_mm, d.p99_floor_mm, d.k_p99)):
        if target <= c:
            _refuse(name, f"the top interior {name} target {target:g} mm is at or below what this part leaves at any "
                          f"top tol ({c:.4g} mm: predicted {name} = {c:.4g} + {k:.4g} x tol); raise the target")
        t_max = (target - c) / k
        if t_max < t_min:
            _refuse(name, f"the top interior {name} target {target:g} mm needs a top tol <= {t_max:.4g} mm "
                          f"(predicted {name} {c:.4g} + {k:.4g} x tol), but the segment rate needs a top tol >= "
                          f"{t_min:.4g} mm (steps >= the top's feed {d.min_step_mm * d.segments_per_s:g} mm/s / "
                          f"{d.segments_per_s:g} segments/s at "
                          f"the top's curvature {d.kappa_max_per_mm:.4g} /mm); raise the target or lower the feed")
    h_cap = MAX_LAYER_SHARE * d.nozzle_mm
    h_flow = d.flow_mm3_s / (d.feed_mm_s * d.width_mm)
    if h_flow < d.min_layer_mm:
        _refuse("volumetric_flow", f"at the feed {d.feed_mm_s:g} mm/s a {d.width_mm:g} mm bead may be at most "
                                   f"{h_flow:.4g} mm tall for the hotend's {d.flow_mm3_s:g} mm^3/s, below the thinnest "
                                   f"layer {d.min_layer_mm:g} mm; lower the feed")
    if min(h_cap, h_flow) < d.min_layer_mm + d.min_bead_mm:
        _refuse("bead_range", f"the lowest shell's thickest bead may be at most {min(h_cap, h_flow):.4g} mm "
                              f"(0.75 x the {d.nozzle_mm:g} mm bore, and the flow), less than the thinnest layer "
                              f"{d.min_layer_mm:g} mm plus the thinnest bead {d.min_bead_mm:g} mm")
    if d.width_mm - d.min_layer_mm <= 0:
        _refuse("flat_top", f"a {d.min_layer_mm:g} mm skin leaves no top gap in a {d.width_mm:g} mm bead")


class PartModel:
    """The whole-part GP, compiled once, re-solved for each :class:`PartData`."""

    def __init__(self):
        v = {name: cp.Variable(pos=True, name=name) for name in (
            "body_layer_mm", "skin_mm", "max_bead_mm", "top_gap_mm", "top_tol_mm", "inner_spacing_mm",
            "lambda_max_mm")}
        self._v = v
        names = ("body_var_s", "body_fixed_s", "inner_total_s", "top_s", "rms_floor_mm", "k_rms", "p99_floor_mm",
                 "k_p99", "rms_mm", "p99_mm",
                 "kappa_over_8_scallop", "width_mm", "max_layer_mm", "min_bead_mm", "min_layer_mm", "lambda_cap_mm",
                 "flow_height_mm", "min_tol_mm")
        par = {name: cp.Parameter(pos=True, name=name) for name in names}
        self._par = par
        hb, hs, mb, g, t, s, lam = (v[k] for k in ("body_layer_mm", "skin_mm", "max_bead_mm", "top_gap_mm",
                                                  "top_tol_mm", "inner_spacing_mm", "lambda_max_mm"))
        self._time = par["body_var_s"] / hb + par["body_fixed_s"] + par["inner_total_s"] / s + par["top_s"] / g
        cons = {
            "rms": [par["rms_floor_mm"] + par["k_rms"] * t <= par["rms_mm"]],
            "p99": [par["p99_floor_mm"] + par["k_p99"] * t <= par["p99_mm"]],
            "scallop": [par["kappa_over_8_scallop"] * g**2 <= 1.0],
            "flat_top": [g + hs <= par["width_mm"]],
            "inner_spacing": [s + SHAPE_LOSS * hs <= par["width_mm"]],
            "bead_range": [hb + par["min_bead_mm"] <= mb],
            "bead_aspect": [mb <= par["max_layer_mm"], hb <= par["max_layer_mm"]],
            "min_layer": [par["min_layer_mm"] <= hb, par["min_layer_mm"] <= hs],
            "volumetric_flow": [hb <= par["flow_height_mm"], hs <= par["flow_height_mm"],
                                mb <= par["flow_height_mm"]],
            "segment_rate": [par["min_tol_mm"] <= t],
            "lambda_cap": [lam <= par["lambda_cap_mm"]],
        }
        self._cons = cons
        objective = self._time + TIE_BREAK_S * (t**-0.5 + lam**-1 + hs)
        problem = cp.Problem(cp.Minimize(objective), [c for group in cons.values() for c in group])
        if not problem.is_dgp(dpp=True):
            raise RuntimeError("the whole-part model is not a DPP geometric program")
        self.problem = problem

    def _set(self, d: PartData) -> None:
        p = self._par
        p["body_var_s"].value = max(d.body_var_s, TINY)
        p["body_fixed_s"].value = max(d.body_fixed_s, TINY)
        p["inner_total_s"].value = max(d.inner_shells * d.inner_s, TINY)
        p["top_s"].value = max(d.top_s, TINY)
        p["rms_floor_mm"].value = max(d.rms_floor_mm, TINY)
        p["k_rms"].value = d.k_rms
        p["p99_floor_mm"].value = max(d.p99_floor_mm, TINY)
        p["k_p99"].value = d.k_p99
        p["rms_mm"].value = d.rms_mm
        p["p99_mm"].value = d.p99_mm
        p["kappa_over_8_scallop"].value = max(d.kappa_max_per_mm, TINY) / (8.0 * d.scallop_mm)
        p["width_mm"].value = d.width_mm
        p["max_layer_mm"].value = MAX_LAYER_SHARE * d.nozzle_mm
        p["min_bead_mm"].value = d.min_bead_mm
        p["min_layer_mm"].value = d.min_layer_mm
        p["lambda_cap_mm"].value = d.lambda_cap_mm
        p["flow_height_mm"].value = d.flow_mm3_s / (d.feed_mm_s * d.width_mm)
        p["min_tol_mm"].value = max(d.min_tol_mm, TINY)

    def solve(self, d: PartData) -> PartSolution:
        """Solve for ``d``; :class:`InfeasibleError` naming the constraint if it cannot be met."""
        check_feasible(d)
        self._set(d)
        t0 = time.perf_counter()
        status, worst = None, math.inf
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Solution may be inaccurate", category=UserWarning)
            try:
                self.problem.solve(gp=True, solver=cp.CLARABEL, max_iter=1000)
                status = self.problem.status
            except cp.error.SolverError as exc:
                raise InfeasibleError(f"the GP solver failed ({exc}); constraints: {', '.join(CONSTRAINT_GROUPS)}",
                                      "solver") from None
        if status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            worst = self.worst_violation()
        if worst > ACCEPT_VIOLATION:
            raise InfeasibleError(f"the whole-part problem is {status} (worst constraint violated by {worst:.3g} of "
                                  f"its bound); constraints: {', '.join(CONSTRAINT_GROUPS)}", "solver")
        val = {k: float(x.value) for k, x in self._v.items()}
        err = val["top_tol_mm"]
        return PartSolution(
            body_layer_mm=val["body_layer_mm"], skin_mm=val["skin_mm"], max_bead_mm=val["max_bead_mm"],
            top_gap_mm=val["top_gap_mm"], top_tol_mm=val["top_tol_mm"], inner_spacing_mm=val["inner_spacing_mm"],
            lambda_max_mm=val["lambda_max_mm"], inner_shells=int(d.inner_shells), time_s=float(self._time.value),
            rms_mm=d.rms_floor_mm + d.k_rms * err, p99_mm=d.p99_floor_mm + d.k_p99 * err, active=self.active(),
            status=status, solve_time_s=time.perf_counter() - t0)

    def _sides(self):
        for name, group in self._cons.items():
            for con in group:
                yield name, np.asarray(con.args[0].value, float), np.asarray(con.args[1].value, float)

    def worst_violation(self) -> float:
        """Largest relative excess of a constraint's left side over its right (0: none)."""
        return max(float(np.max(lhs / rhs - 1.0, initial=0.0)) for _, lhs, rhs in self._sides())

    def active(self) -> tuple:
        """Names of the constraint groups active at the current solution, in :data:`CONSTRAINT_GROUPS` order."""
        hit = {name for name, lhs, rhs in self._sides() if np.any(lhs >= ACTIVE_RATIO * rhs)}
        return tuple(n for n in CONSTRAINT_GROUPS if n in hit)
