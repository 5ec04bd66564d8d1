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

import numba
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
#: Line starts that hold no command the planner acts on (moves, comments): skipped before the command is read.
_NO_COMMAND_PREFIXES = ("G0 ", "G1 ", ";")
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


#: Columns of the limits table the planner kernel reads (one row per set of limits in force).
_LIMIT_COLUMNS = 13


def _limits_row(lim: MotionLimits) -> list:
    """One row of the kernel's limits table: path velocity, acceleration, cruise-ratio acceleration, junction
    deviation, extruder corner velocity, per-axis feeds (X, Y, Z, E) and accelerations (X, Y, Z, E)."""
    return [lim.max_velocity_mm_s, lim.accel_mm_s2, lim.accel_mm_s2 * (1.0 - lim.minimum_cruise_ratio),
            lim.junction_deviation_mm, lim.extruder_corner_velocity_mm_s, *lim.max_feed_mm_s, *lim.max_accel_mm_s2]


@numba.njit(cache=True)
def _limit(mv, i, speed, accel):
    """Klipper's Move.limit_speed on row ``i`` of the move table ``mv`` (cruise2, accel, delta2, mcr_delta2, d)."""
    if speed * speed < mv[i, 0]:
        mv[i, 0] = speed * speed
    mv[i, 1] = min(mv[i, 1], accel)
    mv[i, 2] = 2.0 * mv[i, 4] * mv[i, 1]
    mv[i, 3] = min(mv[i, 3], mv[i, 2])


@numba.njit(cache=True)
def _trapezoid_time(d, accel, start2, cruise2, end2):
    """Time (s) of a move of length ``d``: accelerate sqrt(start2) -> sqrt(cruise2), decelerate to sqrt(end2)."""
    half_inv = 0.5 / accel
    accel_d = (cruise2 - start2) * half_inv
    decel_d = (cruise2 - end2) * half_inv
    v0, vc, v1 = math.sqrt(start2), math.sqrt(cruise2), math.sqrt(end2)
    return accel_d / (0.5 * (v0 + vc)) + (d - accel_d - decel_d) / vc + decel_d / (0.5 * (v1 + vc))


@numba.njit(cache=True)
def _flush(mv, out, first, last):
    """Klipper's LookAheadQueue.flush over the queue of rows ``first``..``last - 1`` ending at standstill."""
    n = last - first
    info = np.empty((n, 4))  # start2, cruise2 (or not yet known), end2, known
    next_start2 = next_mcr2 = peak2 = 0.0
    pending = 0
    for j in range(n - 1, -1, -1):
        i = first + j
        reachable2 = next_start2 + mv[i, 2]
        start2 = min(mv[i, 5], reachable2)
        pending += 1
        reach_mcr2 = next_mcr2 + mv[i, 3]
        mcr2 = min(mv[i, 6], reach_mcr2)
        info[j, 0], info[j, 2], info[j, 3] = start2, next_start2, 0.0
        if mcr2 < reach_mcr2:
            if mcr2 + mv[i, 3] > next_mcr2 or pending > 1:
                peak2 = (mcr2 + reach_mcr2) * 0.5
            info[j, 1] = min((start2 + reachable2) * 0.5, mv[i, 0], peak2)
            info[j, 3] = 1.0
            pending = 0
        next_start2, next_mcr2 = start2, mcr2
    prev_cruise2 = 0.0
    for j in range(n):
        start2, end2 = info[j, 0], info[j, 2]
        cruise2 = info[j, 1] if info[j, 3] else min(prev_cruise2, start2)
        i = first + j
        out[i] = _trapezoid_time(mv[i, 4], mv[i, 1], min(start2, cruise2), cruise2, min(end2, cruise2))
        prev_cruise2 = cruise2


@numba.njit(cache=True)
def _plan(d3, de, feed, lim_row, limits, restart, skip, two, out):
    """Klipper's toolhead planner over every row: build each move (its own limits), its junction with the move
    before, and flush the look-ahead at every restart and at the end; times into ``out``.

    ``two`` is 2.0, passed in so that squares are the C library's ``pow(x, 2)`` (Python's ``x ** 2``), which
    differs from ``x * x`` in the last bit of about one square in a thousand, as the scalar planner had it.
    """
    n = de.shape[0]
    # per move: cruise2, accel, delta2, mcr_delta2, d, start2, mcr_start2, r (3), er, kinematic
    mv = np.zeros((n, 12))
    first, prev = 0, -1
    for i in range(n):
        if restart[i] or skip[i]:
            if prev >= 0:
                _flush(mv, out, first, prev + 1)
            prev = -1
        if skip[i]:
            continue
        lim = limits[lim_row[i]]
        speed = feed[i] / 60.0 if feed[i] > 0 else DEFAULT_SPEED_MM_S
        move_d = math.sqrt(d3[i, 0] * d3[i, 0] + d3[i, 1] * d3[i, 1] + d3[i, 2] * d3[i, 2])
        accel = lim[1]
        if move_d < 1e-9:  # extrude-only
            kin = False
            move_d = abs(de[i])
            er = math.copysign(1.0, de[i])
            accel = _EXTRUDE_ONLY_ACCEL
            velocity = speed
        else:
            kin = True
            for k in range(3):
                mv[i, 7 + k] = d3[i, k] / move_d
            er = de[i] / move_d
            velocity = min(speed, lim[0])
        mv[i, 4], mv[i, 1], mv[i, 10], mv[i, 11] = move_d, accel, er, 1.0 if kin else 0.0
        mv[i, 0] = velocity * velocity
        mv[i, 2] = 2.0 * move_d * accel
        mv[i, 3] = 2.0 * move_d * lim[2]
        for k in range(3):  # per-axis limits (cartesian check_move: Z; Marlin: every axis)
            rk = abs(mv[i, 7 + k])
            if rk > 0.0:
                _limit(mv, i, lim[5 + k] / rk, lim[9 + k] / rk)
        er_abs = abs(er)
        if er_abs > 0.0:
            if not kin or (mv[i, 7] == 0.0 and mv[i, 8] == 0.0) or er < 0.0:  # extrude-only, retraction
                _limit(mv, i, lim[8] / er_abs, lim[12] / er_abs)
            else:
                _limit(mv, i, lim[8] / er_abs, math.inf)
        if prev >= 0 and kin and mv[prev, 11]:  # Klipper's Move.calc_junction
            diff_r = er - mv[prev, 10]
            ea2 = (lim[4] / abs(diff_r)) ** two if diff_r else mv[i, 0]
            start2 = min(mv[i, 0], mv[prev, 0], mv[prev, 5] + mv[prev, 2], ea2)
            cos_theta = -(mv[i, 7] * mv[prev, 7] + mv[i, 8] * mv[prev, 8] + mv[i, 9] * mv[prev, 9])
            sin_d2 = math.sqrt(max(0.5 * (1.0 - cos_theta), 0.0))
            cos_d2 = math.sqrt(max(0.5 * (1.0 + cos_theta), 0.0))
            one_minus = 1.0 - sin_d2
            if one_minus > 0.0 and cos_d2 > 0.0:
                r_jd = sin_d2 / one_minus
                quarter_tan = 0.25 * sin_d2 / cos_d2
                start2 = min(start2, r_jd * lim[3] * mv[i, 1], r_jd * limits[lim_row[prev]][3] * mv[prev, 1],
                             mv[i, 2] * quarter_tan, mv[prev, 2] * quarter_tan)
            mv[i, 5] = start2
            mv[i, 6] = min(start2, mv[prev, 6] + mv[prev, 3])
        if prev < 0:
            first = i
        prev = i
    if prev >= 0:
        _flush(mv, out, first, prev + 1)


def estimate_moves(moves: Moves, limits: MotionLimits, *, stop_before=(), no_time=(), changes=()) -> np.ndarray:
    """(n,) time (s) of each move under ``limits`` (Klipper's planner over the whole file).

    ``stop_before``: row indices where the look-ahead restarts from standstill (after a dwell,
    a heating wait, homing); ``no_time``: rows that take no time (homing moves); ``changes``:
    (row index, MotionLimits) from which on other limits hold (the file's ``M204``).
    """
    n = len(moves)
    pending = sorted(changes, key=lambda c: c[0])
    table = np.array([_limits_row(limits)] + [_limits_row(lim) for _, lim in pending], dtype=np.float64)
    lim_row = np.searchsorted(np.array([c[0] for c in pending], dtype=np.int64), np.arange(n), side="right")
    restart, skip = np.zeros(n, dtype=np.bool_), np.zeros(n, dtype=np.bool_)
    restart[[i for i in stop_before if 0 <= i < n]] = True
    skip[[i for i in no_time if 0 <= i < n]] = True
    out = np.zeros(n)
    _plan(np.ascontiguousarray(moves.end_mm - moves.start_mm), np.ascontiguousarray(moves.e_mm, dtype=np.float64),
          np.ascontiguousarray(moves.feed_mm_min, dtype=np.float64), lim_row.astype(np.int64), table, restart, skip,
          2.0, out)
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


def estimate_gcode(text: str, limits: MotionLimits, *, source: str = "<string>",
                   moves: Moves | None = None) -> MotionEstimate:
    """Print time of G-code ``text`` under ``limits``: every move, plus dwells; no homing or heating.

    ``M204`` and ``SET_VELOCITY_LIMIT`` in the file change the limits from their line on, as in Klipper.
    ``moves``: ``parse_gcode(text)`` where the caller has read it already (else it is read here).
    """
    first_limits = limits
    if moves is None:
        moves = parse_gcode(text, source=source)
    stop_lines, home_lines, dwells, change_lines = [], [], [], []
    for k, raw in enumerate(text.splitlines(), start=1):
        if raw.startswith(_NO_COMMAND_PREFIXES):
            continue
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
