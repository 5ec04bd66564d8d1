"""Planning, extrusion and machine parameters, and the planned toolpath: passes of NL-points with their E.

All lengths in mm, angles in degrees, feeds in mm/min. A :class:`Toolpath` is what
:func:`nozzlepath.paths.top.planner.plan` returns: continuous extruding runs (:class:`Pass`) joined by
non-extruding, collision-free travels. It is written as G-code by :mod:`nozzlepath.gcode`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ..checks import number, xy_pair
from ..errors import ParameterError
from ..limits import (
    ANGLE_DEG,
    CLEARANCE_MM,
    FEED_MM_MIN,
    FLOW_FACTOR,
    HEIGHT_MM,
    LENGTH_MM,
    POSITION_MM,
    RETRACT_MM,
    STEP_MM,
    TOLERANCE_MM,
    WIDTH_MM,
)
from ..tolerances import LENGTH_EPS_MM

PATTERNS = ("oneway", "zigzag", "fall-line")
EXTRUSION_MODELS = ("paper", "bead")
#: The quality preset (``plan --quality``, :func:`nozzlepath.paths.top.fall_line.plan_top`'s defaults): fall-line
#: paths of a thin bead (0.1 mm, so gaps up to w - h = 0.35 mm at the default 0.45 mm width) at a 3 um chord
#: tolerance: on the shared surfaces the chord's sag is then the largest error left (README, planner section).
#: Here, beside the parameters, so the CLI reads it without loading the fall-line kernels.
QUALITY = MappingProxyType({"pattern": "fall-line", "tol_mm": 0.003, "bead_height_mm": 0.1})
DEFAULT_BEAD_HEIGHT_MM = 0.2


def _flag(name, value) -> bool:
    """``value`` as a bool; ParameterError for anything but True/False (a string "no" is not False)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ParameterError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def _schedule(value):
    """Validate a pick schedule: a sorted tuple of (v_from_mm >= 0, spacing_mm > 0) pairs."""
    if value is None:
        return None
    try:
        pairs = [tuple(p) for p in value]
    except TypeError:
        raise ParameterError(
            f"pick_schedule_mm must be a sequence of (v_from_mm, spacing_mm) pairs, got {value!r}") from None
    if not pairs:
        raise ParameterError("pick_schedule_mm must hold at least one (v_from_mm, spacing_mm) pair, or be None")
    out = []
    for p in pairs:
        if len(p) != 2:
            raise ParameterError(f"pick_schedule_mm entries must be (v_from_mm, spacing_mm) pairs, got {p!r}")
        out.append((LENGTH_MM.check("pick_schedule v_from_mm", p[0]),
                    STEP_MM.check("pick_schedule spacing_mm", p[1])))
    starts = [p[0] for p in out]
    if any(b <= a for a, b in zip(starts[:-1], starts[1:], strict=True)):
        raise ParameterError(f"pick_schedule_mm must be sorted by strictly increasing v_from_mm, got {starts}")
    return tuple(out)


@dataclass(frozen=True)
class PlanParams:
    """Parameters of the XY-parallel planner (the paper's w, lambda_max, tol) and its extensions.

    Parameters
    ----------
    width_mm : float
        Path width w (> 0): the largest pick spacing; the paper's rule gives w * cos(alpha_p).
    lambda_max_mm : float
        Largest step length between NL-points (> 0).
    tol_mm : float
        Manufacturing tolerance (> 0): chord sagitta of the step rule, split threshold of NL-lines.
    angle_deg : float
        Feed direction in the XY plane, degrees counter-clockwise from +x.
    pattern : {"oneway", "zigzag", "fall-line"}
        Every pass along +feed (the paper's), alternating direction, or paths along the NL-surface's
        gradient (:mod:`nozzlepath.paths.top.fall_line`; ``angle_deg`` and ``pick_schedule_mm`` do not apply).
    pick_schedule_mm : tuple of (v_from_mm, spacing_mm) or None
        From pick coordinate ``v_from_mm`` on (measured from the first pass) the pick spacing is
        at most ``spacing_mm``, still capped by the paper's w * cos(alpha_p). None: the paper's rule alone.
    allow_unprintable : bool
        Plan on the NL-surface even where the nozzle cannot reach the design (still collision-free).
    clearance_mm : float
        Height (>= 0) added above everything a travel passes.
    reach_tol_mm : float or None
        Largest gap between tip and design for the printability check (> 0); None: ``tol_mm``.
        A bead fills gaps much larger than a machine's resolution, so a flat-tipped nozzle on
        gentle slopes may want a larger reach tolerance than the chord's.
    perimeters : bool
        Print the part's boundary loops first, so every reachable point of the part lies within
        w/2 of an extruding line (pass ends alone leave the edges between them uncovered).
    travel_z_weight : float
        Cost of 1 mm of Z travel in mm of XY travel (>= 0; a printer's XY speed over its Z speed):
        a travel goes around the part instead of over it where that is cheaper
        (:func:`nozzlepath.paths.travel.route_between`). 0: always straight over.
    travel_leg_mm : float
        Cost of starting and stopping each straight piece of a travel, in mm of XY travel (>= 0; a
        printer's v^2 / a), so that a route of many short legs is not taken for a small saving.
    """

    width_mm: float = 0.45
    lambda_max_mm: float = 2.0
    tol_mm: float = 0.01
    angle_deg: float = 0.0
    pattern: str = "oneway"
    pick_schedule_mm: tuple | None = None
    allow_unprintable: bool = False
    clearance_mm: float = 1.0
    reach_tol_mm: float | None = None
    perimeters: bool = True
    travel_z_weight: float = 0.0
    travel_leg_mm: float = 0.0

    def __post_init__(self):
        s = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        s("width_mm", WIDTH_MM.check("width_mm", self.width_mm))
        s("lambda_max_mm", STEP_MM.check("lambda_max_mm", self.lambda_max_mm))
        s("tol_mm", TOLERANCE_MM.check("tol_mm", self.tol_mm))
        s("angle_deg", ANGLE_DEG.check("angle_deg", self.angle_deg))
        if self.pattern not in PATTERNS:
            raise ParameterError(f"pattern must be one of {PATTERNS}, got {self.pattern!r}")
        s("pick_schedule_mm", _schedule(self.pick_schedule_mm))
        s("allow_unprintable", _flag("allow_unprintable", self.allow_unprintable))
        s("perimeters", _flag("perimeters", self.perimeters))
        s("travel_z_weight", number("travel_z_weight", self.travel_z_weight, low=0.0))
        s("travel_leg_mm", number("travel_leg_mm", self.travel_leg_mm, low=0.0))
        s("clearance_mm", CLEARANCE_MM.check("clearance_mm", self.clearance_mm))
        if self.reach_tol_mm is not None:
            s("reach_tol_mm", TOLERANCE_MM.check("reach_tol_mm", self.reach_tol_mm))

    @property
    def reach_tolerance_mm(self) -> float:
        """The printability check's tolerance: ``reach_tol_mm``, or ``tol_mm`` when that is None."""
        return self.tol_mm if self.reach_tol_mm is None else self.reach_tol_mm

    def pick_cap_mm(self, v_mm: float) -> float:
        """Largest pick spacing the schedule allows at pick coordinate ``v_mm`` (inf without a schedule)."""
        cap = math.inf
        for v_from, spacing in self.pick_schedule_mm or ():
            if v_mm >= v_from - LENGTH_EPS_MM:  # float sums of spacings land a hair short of a round v_from
                cap = spacing
        return cap


@dataclass(frozen=True)
class ExtrusionParams:
    """How much filament each mm of NL-line takes (see :mod:`nozzlepath.paths.extrusion`).

    Parameters
    ----------
    model : {"paper", "bead"}
        ``paper``: eq. 2, dE = dl * d_n^2 / d_f^2. ``bead``: dE = w * h_bead * dl / (pi * d_f^2 / 4).
    flow : float
        Multiplier (> 0) on every dE.
    bead_height_mm : float or None
        Bead height of the ``bead`` model (> 0, default 0.2); must be None for ``paper``.
    """

    model: str = "paper"
    flow: float = 1.0
    bead_height_mm: float | None = None

    def __post_init__(self):
        if self.model not in EXTRUSION_MODELS:
            raise ParameterError(f"extrusion model must be one of {EXTRUSION_MODELS}, got {self.model!r}")
        object.__setattr__(self, "flow", FLOW_FACTOR.check("flow", self.flow))
        if self.model == "paper":
            if self.bead_height_mm is not None:
                raise ParameterError("bead_height applies to the 'bead' extrusion model only (got model 'paper')")
        else:
            h = DEFAULT_BEAD_HEIGHT_MM if self.bead_height_mm is None else self.bead_height_mm
            object.__setattr__(self, "bead_height_mm", HEIGHT_MM.check("bead_height_mm", h))


@dataclass(frozen=True)
class MachineParams:
    """The machine side of the G-code: feeds, retraction, E mode, placement, header and footer.

    Parameters
    ----------
    feed_mm_min, travel_feed_mm_min, retract_feed_mm_min : float
        Print (G1), travel (G0) and retraction feed rates (> 0, mm/min).
    retract_mm : float
        Filament retracted (>= 0) before each travel and restored after it.
    retract_min_travel_mm : float
        Travels shorter than this in XY (>= 0 mm) are not retracted (PrusaSlicer's ``retract_before_travel``).
    relative_e : bool
        M83 (each line's E is its dE) instead of the default M82 (absolute E).
    offset_mm : (float, float)
        G-code X, Y of grid node (0, 0).
    z_offset_mm : float
        Added to every Z.
    header, footer : str or None
        Machine-specific text placed before the generic header / after the generic footer.
    feature_feeds_mm_min : tuple of (str, float)
        (run feature, feed mm/min) pairs: runs of those features print at their own feed, every other run at
        ``feed_mm_min`` (empty: every run at it).
    """

    feed_mm_min: float = 1200.0
    travel_feed_mm_min: float = 6000.0
    retract_mm: float = 0.0
    retract_feed_mm_min: float = 1800.0
    retract_min_travel_mm: float = 0.0
    relative_e: bool = False
    offset_mm: tuple[float, float] = (0.0, 0.0)
    z_offset_mm: float = 0.0
    header: str | None = None
    footer: str | None = None
    feature_feeds_mm_min: tuple = ()

    def __post_init__(self):
        s = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        for name in ("feed_mm_min", "travel_feed_mm_min", "retract_feed_mm_min"):
            s(name, FEED_MM_MIN.check(name, getattr(self, name)))
        try:
            pairs = tuple((f, v) for f, v in self.feature_feeds_mm_min)
        except (TypeError, ValueError):
            raise ParameterError("feature_feeds_mm_min must be (feature, feed) pairs, got "
                                 f"{self.feature_feeds_mm_min!r}") from None
        if any(not isinstance(f, str) for f, _ in pairs):
            raise ParameterError(f"feature_feeds_mm_min: features must be names, got {self.feature_feeds_mm_min!r}")
        s("feature_feeds_mm_min", tuple((f, FEED_MM_MIN.check(f"feature_feeds_mm_min[{f!r}]", v)) for f, v in pairs))
        s("retract_mm", RETRACT_MM.check("retract_mm", self.retract_mm))
        s("retract_min_travel_mm", LENGTH_MM.check("retract_min_travel_mm", self.retract_min_travel_mm))
        s("offset_mm", tuple(POSITION_MM.check("offset_mm", v) for v in xy_pair("offset_mm", self.offset_mm)))
        s("z_offset_mm", POSITION_MM.check("z_offset_mm", self.z_offset_mm))
        s("relative_e", _flag("relative_e", self.relative_e))
        for name in ("header", "footer"):
            text = getattr(self, name)
            if text is not None and not isinstance(text, str):
                raise ParameterError(f"{name} must be text or None, got {type(text).__name__}")


def _readonly(a) -> np.ndarray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class Pass:
    """One continuous extruding run along a raster line or a perimeter.

    ``points`` : (n, 3) float64, mm: NL-points (x, y, z) in the design grid's XY, n >= 2.
    ``e`` : (n,) float64, mm of filament: absolute extruder position at each point (eq. 1).
    ``v_mm`` : pick coordinate of its raster line (NaN for a perimeter); ``line_index`` : which
    raster line (0 = first; perimeters -1, -2, ...); ``kind`` : "raster" or "perimeter".

    What the G-code writer annotates (:mod:`nozzlepath.gcode.write`; any object with these
    attributes, ``points`` and ``e`` can be written, e.g. a whole-part slicer's runs):
    ``feature`` : one of :data:`nozzlepath.paths.part.runs.FEATURES`, "" = from ``kind`` (a perimeter
    is the shell's ``skin_perimeter``, a raster pass its ``top_skin``); ``layer`` : planar layer
    index (0 = first), -1 on a non-planar shell; ``shell`` : shell index (1 = lowest), 0 on a
    planar layer; a layer-change marker is written where (layer, shell) changes;
    ``width_mm`` : bead width, ``height_mm`` : bead height, one value or (n - 1,) per segment
    (NaN: not annotated).
    """

    points: np.ndarray
    e: np.ndarray
    v_mm: float
    line_index: int
    kind: str = "raster"
    feature: str = ""
    layer: int = -1
    shell: int = 1
    width_mm: float = math.nan
    height_mm: float | np.ndarray = math.nan

    def __post_init__(self):
        pts, e = _readonly(self.points), _readonly(self.e)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 2 or e.shape != (pts.shape[0],):
            raise ParameterError(f"a pass needs (n >= 2, 3) points and (n,) E values, got {pts.shape} and {e.shape}")
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "e", e)

    @property
    def de(self) -> np.ndarray:
        """(n - 1,) filament per NL-line (eq. 2), mm."""
        return np.diff(self.e)

    @property
    def length_mm(self) -> float:
        return float(np.linalg.norm(np.diff(self.points, axis=0), axis=1).sum())


@dataclass(frozen=True)
class Toolpath:
    """A planned toolpath: extruding runs and the collision-free travels between them.

    ``travels[0]`` approaches the first pass from the safe height above it, ``travels[k]`` joins
    pass k-1 to pass k (lift, move, descend), ``travels[-1]`` lifts off the last pass: each an
    (m, 3) float64 polyline in mm that starts where the previous pass ends and ends where the
    next one starts. Deviations are of the NL-lines from the NL-surface (``NLSurface.height_at``).
    """

    passes: tuple
    travels: tuple
    params: PlanParams
    extrusion: ExtrusionParams
    origin_mm: tuple[float, float]
    safe_z_mm: float
    max_gouge_mm: float
    max_float_mm: float
    printable: bool
    unreachable_fraction: float
    n_lines: int
    n_perimeters: int
    n_splits: int
    n_breaks: int
    min_pick_spacing_mm: float
    n_fill_lines: int = 0
    n_short_runs: int = 0
    short_run_length_mm: float = 0.0

    @property
    def n_passes(self) -> int:
        return len(self.passes)

    @property
    def n_points(self) -> int:
        return sum(p.points.shape[0] for p in self.passes)

    @property
    def extrude_length_mm(self) -> float:
        return float(sum(p.length_mm for p in self.passes))

    @property
    def travel_length_mm(self) -> float:
        return float(sum(np.linalg.norm(np.diff(t, axis=0), axis=1).sum() for t in self.travels))

    @property
    def e_total(self) -> float:
        """Filament extruded over the whole toolpath, mm."""
        return float(self.passes[-1].e[-1] - self.passes[0].e[0]) if self.passes else 0.0

    @property
    def max_deviation_mm(self) -> float:
        return max(self.max_gouge_mm, self.max_float_mm)

    def est_print_time_s(self, machine: MachineParams | None = None) -> float:
        """Time at the programmed feeds (no acceleration): extrusion, travel and retractions."""
        m = machine or MachineParams()
        t_min = self.extrude_length_mm / m.feed_mm_min + self.travel_length_mm / m.travel_feed_mm_min
        t_min += 2 * m.retract_mm * max(self.n_passes - 1, 0) / m.retract_feed_mm_min
        return 60.0 * t_min

    def report(self, machine: MachineParams | None = None) -> dict:
        """The documented JSON keys (README, section planner); plain Python values."""
        p = self.params
        return {
            "n_passes": self.n_passes,
            "n_lines": self.n_lines,
            "n_perimeters": self.n_perimeters,
            "n_points": self.n_points,
            "n_splits": self.n_splits,
            "n_breaks": self.n_breaks,
            "extrude_length_mm": self.extrude_length_mm,
            "travel_length_mm": self.travel_length_mm,
            "e_total": self.e_total,
            "max_deviation_mm": self.max_deviation_mm,
            "max_gouge_mm": self.max_gouge_mm,
            "max_float_mm": self.max_float_mm,
            "min_pick_spacing_mm": self.min_pick_spacing_mm,
            "n_fill_lines": self.n_fill_lines,
            "n_short_runs": self.n_short_runs,
            "short_run_length_mm": self.short_run_length_mm,
            "est_print_time_s": self.est_print_time_s(machine),
            "printable": self.printable,
            "unreachable_fraction": self.unreachable_fraction,
            "safe_z_mm": self.safe_z_mm,
            "width_mm": p.width_mm,
            "lambda_max_mm": p.lambda_max_mm,
            "tol_mm": p.tol_mm,
            "reach_tol_mm": p.reach_tolerance_mm,
            "angle_deg": p.angle_deg,
            "pattern": p.pattern,
            "clearance_mm": p.clearance_mm,
            "perimeters": p.perimeters,
            "extrusion_model": self.extrusion.model,
            "flow": self.extrusion.flow,
        }
