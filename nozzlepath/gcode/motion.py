"""Motion model: how long a firmware needs for G-code, and feeds that no axis has to slow down.

The planner is Klipper's (``klippy/toolhead.py``, v0.13), move for move: every move's speed is
capped by the toolhead's ``max_velocity``, each axis's maximum speed and acceleration (for
Z: ``max_z_velocity``, ``max_z_accel``; extrude-only moves and retractions by the extruder's
limits), junction speeds by the "approximated centripetal velocity" of junction deviation
(from the square corner velocity and the acceleration) and by the extruder's instantaneous
corner velocity; then a look-ahead over the whole file gives each move a trapezoidal speed
profile (accelerate, cruise, decelerate) with the ``minimum_cruise_ratio`` rule. Marlin's
planner is the same model without that rule (``minimum_cruise_ratio`` 0). Homing (``G28``)
and heating waits take no time here (a firmware's time for them depends on the machine, not on
the file), but end the look-ahead like ``G4`` dwells, which add their time.

Units: mm, s (feeds in the G-code are mm/min).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass

import numpy as np

from ..tolerances import REL_EPS
from .printer import MotionLimits
from .read import Moves, parse_gcode

#: Klipper's speed before any F word (gcode_move.py), mm/s.
DEFAULT_SPEED_MM_S = 25.0
#: Acceleration of an extrude-only move before the extruder's limit (toolhead.py), mm/s^2.
_EXTRUDE_ONLY_ACCEL = 99999999.9
#: Commands after which the firmware's look-ahead starts again from standstill.
_STOP_CODES = ("G4", "G28", "M109", "M190", "M116", "M400", "M84", "M18")
_COMMAND = re.compile(r"(?:N\d+\s*)?([GM])0*(\d+)(?![\d.])")


def axis_limited_feed_mm_min(delta_mm, de_mm, feed_mm_min, limits: MotionLimits) -> np.ndarray:
    """Feeds (mm/min) lowered so that no axis of a move exceeds its maximum speed.

    ``delta_mm`` (n, 3) XYZ of each move, ``de_mm`` (n,) its filament, ``feed_mm_min`` (n,) the
    programmed feeds. A move that needs no limit keeps its feed exactly; a limited one gets the
    limit rounded down to a whole mm/min (G-code writes F as an integer), so the written feed
    respects every axis. E per mm is not touched: only the feed falls. Extrude-only moves
    (no XYZ) are limited by the extruder's maximum speed.
    """
    d = np.asarray(delta_mm, float).reshape(-1, 3)
    de = np.asarray(de_mm, float).reshape(-1)
    feed = np.asarray(feed_mm_min, float).reshape(-1)
    length = np.linalg.norm(d, axis=1)
    kinematic = length > 1e-9
    path = np.where(kinematic, length, np.abs(de))
    cap = np.where(kinematic, 60.0 * limits.max_velocity_mm_s, np.inf)
    axes = np.column_stack((np.where(kinematic[:, None], np.abs(d), 0.0), np.abs(de)))  # an E-only move: E alone
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        per_axis = 60.0 * np.asarray(limits.max_feed_mm_s) * path[:, None] / axes
    cap = np.minimum(cap, np.nanmin(np.where(axes > 0, per_axis, np.inf), axis=1))
    # A cap a float rounding below a whole feed (60 * 25 * 1.5e-186 / 1.5e-186 = 1499.9999999999998) keeps it.
    cap = cap * (1.0 + REL_EPS)
    return np.where(feed > cap, np.floor(cap), feed)


@dataclass(frozen=True)
class MotionEstimate:
    """Time the firmware's planner needs for each move of a parsed file.

    ``move_time_s`` (n,): time of each row of the :class:`~nozzlepath.gcode.read.Moves`
    (0 for homing); ``line`` (n,): their 1-based G-code lines; ``dwell_s``: dwells (``G4``) in all;
    ``total_s``: the sum of both.
    """

    move_time_s: np.ndarray
    line: np.ndarray
    dwell_s: float
    dwell_lines: tuple = ()

    @property
    def total_s(self) -> float:
        return float(self.move_time_s.sum() + self.dwell_s)

    def elapsed_before_line_s(self, lines) -> np.ndarray:
        """Time (s) spent before each given 1-based line starts (moves and dwells of earlier lines)."""
        lines = np.asarray(lines)
        cum = np.concatenate(([0.0], np.cumsum(self.move_time_s)))
        t = cum[np.searchsorted(self.line, lines, side="left")]
        for ln, dt in self.dwell_lines:
            t = t + np.where(lines > ln, dt, 0.0)
        return t


class _Move:
    """One move as Klipper's toolhead.Move holds it (velocities squared, distances, accelerations)."""

    __slots__ = ("kin", "d", "r", "er", "accel", "cruise2", "delta2", "mcr_delta2", "start2", "mcr_start2", "jd",
                 "ecv")

    def __init__(self, d3, de, speed, lim: MotionLimits, mcr_accel):
        self.jd = lim.junction_deviation_mm
        self.ecv = lim.extruder_corner_velocity_mm_s
        move_d = math.sqrt(d3[0] * d3[0] + d3[1] * d3[1] + d3[2] * d3[2])
        accel = lim.accel_mm_s2
        if move_d < 1e-9:  # extrude-only
            self.kin = False
            move_d = abs(de)
            self.r = (0.0, 0.0, 0.0)
            self.er = math.copysign(1.0, de)
            accel = _EXTRUDE_ONLY_ACCEL
            velocity = speed
        else:
            self.kin = True
            self.r = (d3[0] / move_d, d3[1] / move_d, d3[2] / move_d)
            self.er = de / move_d
            velocity = min(speed, lim.max_velocity_mm_s)
        self.d = move_d
        self.accel = accel
        self.cruise2 = velocity * velocity
        self.delta2 = 2.0 * move_d * accel
        self.mcr_delta2 = 2.0 * move_d * mcr_accel
        for k in range(3):  # per-axis limits (cartesian check_move: Z; Marlin: every axis)
            rk = abs(self.r[k])
            if rk > 0.0:
                self.limit(lim.max_feed_mm_s[k] / rk, lim.max_accel_mm_s2[k] / rk)
        er = abs(self.er)
        if er > 0.0:
            extrude_only = not self.kin or (self.r[0] == 0.0 and self.r[1] == 0.0) or self.er < 0.0
            if extrude_only:  # extruder.check_move: extrude-only moves and retractions
                self.limit(lim.max_feed_mm_s[3] / er, lim.max_accel_mm_s2[3] / er)
            else:
                self.limit(lim.max_feed_mm_s[3] / er, math.inf)
        self.start2 = 0.0
        self.mcr_start2 = 0.0

    def limit(self, speed, accel):
        if speed * speed < self.cruise2:
            self.cruise2 = speed * speed
        self.accel = min(self.accel, accel)
        self.delta2 = 2.0 * self.d * self.accel
        self.mcr_delta2 = min(self.mcr_delta2, self.delta2)

    def junction(self, prev: _Move):
        """Klipper's Move.calc_junction: the largest start speed squared after ``prev``."""
        if not self.kin or not prev.kin:
            return
        diff_r = self.er - prev.er
        ea2 = (self.ecv / abs(diff_r)) ** 2 if diff_r else self.cruise2
        start2 = min(self.cruise2, prev.cruise2, prev.start2 + prev.delta2, ea2)
        a, b = self.r, prev.r
        cos_theta = -(a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
        sin_d2 = math.sqrt(max(0.5 * (1.0 - cos_theta), 0.0))
        cos_d2 = math.sqrt(max(0.5 * (1.0 + cos_theta), 0.0))
        one_minus = 1.0 - sin_d2
        if one_minus > 0.0 and cos_d2 > 0.0:
            r_jd = sin_d2 / one_minus
            quarter_tan = 0.25 * sin_d2 / cos_d2
            start2 = min(start2, r_jd * self.jd * self.accel, r_jd * prev.jd * prev.accel,
                         self.delta2 * quarter_tan, prev.delta2 * quarter_tan)
        self.start2 = start2
        self.mcr_start2 = min(start2, prev.mcr_start2 + prev.mcr_delta2)


def _flush(queue: list, out: np.ndarray, first: int) -> None:
    """Klipper's LookAheadQueue.flush over a whole queue ending at standstill; move times into ``out``."""
    n = len(queue)
    info = [None] * n
    next_start2 = next_mcr2 = peak2 = 0.0
    pending = 0
    for i in range(n - 1, -1, -1):
        m = queue[i]
        reachable2 = next_start2 + m.delta2
        start2 = min(m.start2, reachable2)
        cruise2 = None
        pending += 1
        reach_mcr2 = next_mcr2 + m.mcr_delta2
        mcr2 = min(m.mcr_start2, reach_mcr2)
        if mcr2 < reach_mcr2:
            if mcr2 + m.mcr_delta2 > next_mcr2 or pending > 1:
                peak2 = (mcr2 + reach_mcr2) * 0.5
            cruise2 = min((start2 + reachable2) * 0.5, m.cruise2, peak2)
            pending = 0
        info[i] = (start2, cruise2, next_start2)
        next_start2, next_mcr2 = start2, mcr2
    prev_cruise2 = 0.0
    for i in range(n):
        start2, cruise2, end2 = info[i]
        if cruise2 is None:
            cruise2 = min(prev_cruise2, start2)
        out[first + i] = _trapezoid_time(queue[i].d, queue[i].accel, min(start2, cruise2), cruise2,
                                         min(end2, cruise2))
        prev_cruise2 = cruise2


def _trapezoid_time(d, accel, start2, cruise2, end2) -> float:
    """Time (s) of a move of length ``d``: accelerate sqrt(start2) -> sqrt(cruise2), decelerate to sqrt(end2)."""
    half_inv = 0.5 / accel
    accel_d = (cruise2 - start2) * half_inv
    decel_d = (cruise2 - end2) * half_inv
    v0, vc, v1 = math.sqrt(start2), math.sqrt(cruise2), math.sqrt(end2)
    return accel_d / (0.5 * (v0 + vc)) + (d - accel_d - decel_d) / vc + decel_d / (0.5 * (v1 + vc))


def estimate_moves(moves: Moves, limits: MotionLimits, *, stop_before=(), no_time=(), changes=()) -> np.ndarray:
    """(n,) time (s) of each move under ``limits`` (Klipper's planner over the whole file).

    ``stop_before``: row indices where the look-ahead restarts from standstill (after a dwell,
    a heating wait, homing); ``no_time``: rows that take no time (homing moves); ``changes``:
    (row index, MotionLimits) from which on other limits hold (the file's ``M204``).
    """
    n = len(moves)
    out = np.zeros(n)
    pending = sorted(changes, key=lambda c: c[0])
    d_all = (moves.end_mm - moves.start_mm).tolist()
    de_all = moves.e_mm.tolist()
    feed = moves.feed_mm_min.tolist()
    stops, skip = set(stop_before), set(no_time)
    queue: list = []
    first = 0
    for i in range(n):
        if i in stops or i in skip:
            if queue:
                _flush(queue, out, first)
            queue = []
        while pending and pending[0][0] <= i:
            limits = pending.pop(0)[1]
        if i in skip:
            continue
        speed = feed[i] / 60.0 if feed[i] > 0 else DEFAULT_SPEED_MM_S
        m = _Move(d_all[i], de_all[i], speed, limits, limits.accel_mm_s2 * (1.0 - limits.minimum_cruise_ratio))
        if queue:
            m.junction(queue[-1])
        else:
            first = i
        queue.append(m)
    if queue:
        _flush(queue, out, first)
    return out


def _dwell_s(code: str) -> float:
    """Seconds of a ``G4`` line's P (ms) or S (s) word; 0 when it has neither."""
    words = dict((w[0], w[1:]) for w in code.split()[1:] if len(w) > 1)
    try:
        if "S" in words:
            return max(float(words["S"]), 0.0)
        if "P" in words:
            return max(float(words["P"]), 0.0) / 1000.0
    except ValueError:
        return 0.0
    return 0.0


def _words(raw: str) -> dict:
    """{NAME: float} of a command's KEY=value (Klipper) or letter-number (M204 S500) words; bad numbers skipped."""
    out = {}
    for word in raw.split(";", 1)[0].split()[1:]:
        key, value = word.split("=", 1) if "=" in word else (word[:1], word[1:])
        try:
            out[key.upper()] = float(value)
        except ValueError:
            continue
    return out


def _limits_command(raw: str, limits: MotionLimits) -> MotionLimits:
    """``limits`` after an ``M204`` (S, or the smaller of P and T, as Klipper takes it) or ``SET_VELOCITY_LIMIT``."""
    w = {k: v for k, v in _words(raw).items() if math.isfinite(v) and v >= 0}
    change = {}
    if raw.lstrip().upper().startswith("SET_VELOCITY_LIMIT"):
        for key, field in (("VELOCITY", "max_velocity_mm_s"), ("ACCEL", "accel_mm_s2"),
                           ("SQUARE_CORNER_VELOCITY", "square_corner_velocity_mm_s"),
                           ("MINIMUM_CRUISE_RATIO", "minimum_cruise_ratio")):
            if key in w and (w[key] > 0 or key in ("SQUARE_CORNER_VELOCITY", "MINIMUM_CRUISE_RATIO")):
                change[field] = w[key]
        if change.get("minimum_cruise_ratio", 0.0) >= 1.0:
            change.pop("minimum_cruise_ratio")
    elif w.get("S", 0) > 0:
        change["accel_mm_s2"] = w["S"]
    elif w.get("P", 0) > 0 and w.get("T", 0) > 0:
        change["accel_mm_s2"] = min(w["P"], w["T"])
    return dataclasses.replace(limits, **change) if change else limits


def _command(raw: str) -> str:
    """'G4', 'M109', ... of a G-code line (leading zeros and a line number dropped); '' for anything else."""
    m = _COMMAND.match(raw.split(";", 1)[0].strip().upper())
    return f"{m.group(1)}{int(m.group(2))}" if m else ""


def estimate_gcode(text: str, limits: MotionLimits, *, source: str = "<string>") -> MotionEstimate:
    """Print time of G-code ``text`` under ``limits``: every move, plus dwells; no homing or heating.

    ``M204`` and ``SET_VELOCITY_LIMIT`` in the file change the limits from their line on, as in Klipper.
    """
    first_limits = limits
    moves = parse_gcode(text, source=source)
    stop_lines, home_lines, dwells, change_lines = [], [], [], []
    for k, raw in enumerate(text.splitlines(), start=1):
        head = _command(raw)
        if head == "M204" or raw.lstrip().upper().startswith("SET_VELOCITY_LIMIT"):
            new = _limits_command(raw, limits)
            if new is not limits:
                change_lines.append((k, new))
                limits = new
        if head in _STOP_CODES:
            stop_lines.append(k)
            if head == "G28":
                home_lines.append(k)
            elif head == "G4":
                dwells.append((k, _dwell_s(raw.split(";", 1)[0].upper())))
    row_line = moves.line
    stop_rows = np.searchsorted(row_line, np.asarray(stop_lines, dtype=np.int64), side="right")
    no_time = np.nonzero(np.isin(row_line, np.asarray(home_lines, dtype=np.int64)))[0]
    changes = [(int(np.searchsorted(row_line, k, side="right")), lim) for k, lim in change_lines]
    t = estimate_moves(moves, first_limits, stop_before=stop_rows.tolist(), no_time=no_time.tolist(),
                       changes=changes)
    return MotionEstimate(move_time_s=t, line=row_line.copy(), dwell_s=float(sum(d for _, d in dwells)),
                          dwell_lines=tuple(dwells))


def format_dhms(seconds: float) -> str:
    """PrusaSlicer's time text: '1h 2m 3s', leading zero units left out ('45s', '2d 0h 1m 0s').

    >>> format_dhms(3723.4)
    '1h 2m 3s'
    >>> format_dhms(59.6)
    '1m 0s'
    """
    s = int(round(seconds))
    d, s = divmod(s, 86400)
    h, s = divmod(s, 3600)
    m, s = divmod(s, 60)
    if d:
        return f"{d}d {h}h {m}m {s}s"
    if h:
        return f"{h}h {m}m {s}s"
    if m:
        return f"{m}m {s}s"
    return f"{s}s"
