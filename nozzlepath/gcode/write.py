"""The one G-code writer: pure serialisation of a toolpath's typed runs (G0 travel, G1 extrude).

Every file starts with its title (what it holds: a whole part's planar layers and non-planar shells, or a
top alone) and the placement comment (:mod:`nozzlepath.gcode.placement`: where the design's grid lies, which
``nozzlepath simulate`` reads). Bare (``printer=None``, ``--printer none``): then the machine header (the user's
``MachineParams.header`` text, then the generic lines G21, G90, M82 or M83, G92 E0), the moves, and a footer
(lift to the safe height, the user's footer text); nothing else, for splicing and experiments.

With a :class:`~nozzlepath.gcode.printer.PrinterProfile`: a file a printer starts from cold, and
that viewers and hosts read. In order: the estimated printing time (PrusaSlicer's comment), the
object's label (``EXCLUDE_OBJECT_DEFINE`` on Klipper, ``M486 T1`` elsewhere), the profile's start
code (home, heat and wait, prime), the acceleration, the generic lines, ``M73`` progress (where
the flavour has it) at the start of every run whose percent or minutes changed, the part fan, the
runs with PrusaSlicer's annotations (``;LAYER_CHANGE``, ``;Z:``, ``;HEIGHT:`` once per planar
layer and once per non-planar shell; ``;TYPE:``, ``;WIDTH:``, ``;HEIGHT:`` where they change;
:data:`FEATURE_TYPES`), retractions (``G1 E`` or the firmware's ``G10``/``G11``), the final lift
and the end code (retract, lift, park, heaters and motors off). Every move's feed is lowered
where an axis would exceed its maximum speed (:func:`~nozzlepath.gcode.motion.axis_limited_feed_mm_min`;
Z above all: lifts run at the Z limit); E per mm is never changed. The time is the motion
model's (:mod:`nozzlepath.gcode.motion`) for the file as written.

Only G0 and G1 move; XYZ with 3 decimals, E with 5, F as integers; never NaN or inf. XY are
placed with ``offset_mm`` (G-code XY of grid node (0, 0)), its shift taken to the nearest 0.001 mm so
that the planner's points, already on that lattice, are written exactly; Z gets ``z_offset_mm`` and is rounded
*up* to the 0.001 mm grid, so rounding never lowers the nozzle. Absolute E is rounded per line;
relative E is the difference of the rounded absolute values, so the two modes agree.

The moves are gathered run by run into one table (placed XYZ, absolute E, programmed feed per row), then
rounded, limited and written over the whole file at once; each number rounds as the first, one-move-at-a-time
writer rounded it (numpy's rounding for coordinates and a run's E, Python's for retractions and annotations:
:mod:`nozzlepath.gcode.numbers`), so the bytes are the same.

The input is any object with ``passes`` (runs with ``points`` (n, 3) mm and absolute ``e`` (n,),
and optionally the typed fields of :class:`~nozzlepath.paths.toolpath.Pass`: ``feature``,
``layer``, ``shell``, ``width_mm``, ``height_mm``), ``travels`` (one more than the runs) and
``origin_mm``: a planned :class:`~nozzlepath.paths.toolpath.Toolpath` or a whole part's runs.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .._version import __version__
from ..errors import GCodeError, ParameterError
from ..fileio import write_text_atomic
from ..paths.rounding import on_lattice
from ..paths.toolpath import MachineParams
from ..tolerances import ZROUND_SLACK
from .motion import axis_limited_feed_mm_min, estimate_gcode, format_dhms
from .numbers import fixed_text, require_finite, round_decimals
from .placement import placement_comment
from .printer import PrinterProfile
from .read import Moves, parse_gcode

XYZ_DECIMALS = 3
E_DECIMALS = 5
#: Annotation decimals of ;WIDTH: and ;HEIGHT: (a new value is written where the text changes).
ANNOTATION_DECIMALS = 3
#: ;TYPE: names (PrusaSlicer's, which its viewer, OctoPrint plugins and Klipper's tools know) per feature.
FEATURE_TYPES = {
    "perimeter": "Perimeter",
    "external_perimeter": "External perimeter",
    "solid_infill": "Solid infill",
    "infill": "Internal infill",
    "skin_perimeter": "External perimeter",
    "skin": "Solid infill",
    "top_skin": "Top solid infill",
}
#: A plan's pass kinds as features: the planned surface is the top shell of the part.
KIND_FEATURES = {"perimeter": "skin_perimeter", "raster": "top_skin"}
#: Name of the one object a file holds (exclude-object labels).
OBJECT_NAME = "part"


def _z_up(z: np.ndarray) -> np.ndarray:
    """Z rounded up to the 0.001 mm grid (a slack of ZROUND_SLACK thousandths keeps values already on it)."""
    scale = 10**XYZ_DECIMALS
    with np.errstate(over="ignore", invalid="ignore"):  # huge Z become inf, refused by fixed_text
        return np.ceil(z * scale - ZROUND_SLACK) / scale


#: Row kinds of a :class:`_Rows` table: a G0 travel, a G1 extrusion, an E-only G1 (retract or restore) and a
#: firmware retraction (G10/G11, no numbers).
_TRAVEL, _EXTRUDE, _FILAMENT, _FIRMWARE = 0, 1, 2, 3


class _Rows:
    """The file's moves in order, gathered run by run (placed XYZ, absolute E, programmed feed per row), and the
    lines (annotations, progress slots) that go before given rows."""

    def __init__(self):
        self.kind, self.points, self.e, self.feed, self.comment = [], [], [], [], {}
        self.n = 0
        self.notes: list = []  # (row, lines) in row order

    def add(self, kind: int, points, e, feed: float) -> None:
        n = len(points) if points is not None else 1
        self.kind.append(np.full(n, kind, dtype=np.int8))
        self.points.append(np.full((n, 3), np.nan) if points is None else np.asarray(points, dtype=np.float64))
        self.e.append(np.full(n, np.nan) if e is None else np.broadcast_to(np.asarray(e, dtype=np.float64), (n,)))
        self.feed.append(np.full(n, feed, dtype=np.float64))
        self.n += n

    def filament(self, e_abs: float, comment: str, feed: float, firmware: bool) -> None:
        """A retraction (``comment`` 'retract') or restore to absolute E ``e_abs`` (G10/G11 with ``firmware``)."""
        self.comment[self.n] = comment
        self.add(_FIRMWARE if firmware else _FILAMENT, None, e_abs, feed)

    def note(self, lines, row: int | None = None) -> None:
        """``lines`` before row ``row`` (default: the next row added)."""
        if lines:
            self.notes.append((self.n if row is None else row, lines))

    def arrays(self):
        """(kind (n,) int8, points (n, 3), e (n,), feed (n,)) of every row."""
        return (np.concatenate(self.kind), np.concatenate(self.points), np.concatenate(self.e),
                np.concatenate(self.feed))


def _written_rows(rows: _Rows, m: MachineParams, dx: float, dy: float, feed0: float,
                  printer: PrinterProfile | None) -> list[str]:
    """The G-code line of every row, over the whole file at once.

    XYZ are rounded as written (the limits see the move between the written positions), E per line as the
    mode writes it, feeds lowered per axis (with a printer; the first move from the unknown start keeps its feed)
    and written only where they change from the modal feed ``feed0`` on.
    """
    kind, p, e_abs, feed = rows.arrays()
    moving = np.flatnonzero(kind <= _EXTRUDE)
    xyz = np.column_stack((p[moving, 0] + dx, p[moving, 1] + dy, p[moving, 2]))
    require_finite(xyz)
    q = np.round(xyz, XYZ_DECIMALS) + 0.0  # numpy's rounding, as the points are numpy's (gcode.numbers)
    has_e = np.flatnonzero((kind == _EXTRUDE) | (kind == _FILAMENT))
    python = kind[has_e] == _FILAMENT  # a retraction's E is a Python float: Python's rounding
    e = np.where(python, round_decimals(e_abs[has_e], E_DECIMALS), np.round(e_abs[has_e], E_DECIMALS))
    de = np.diff(e, prepend=0.0)  # E since the last E written
    # A word is a rounded E, which either rounding keeps, or the difference of two, a whole number of 1e-5 mm up
    # to float error, never near a half: the two roundings agree on both (for E below 4e10 mm).
    word = np.round(de if m.relative_e else e, E_DECIMALS) + 0.0
    if printer is not None:
        delta = np.zeros((kind.size, 3))
        delta[moving[1:]] = np.diff(q, axis=0)
        de_row = np.zeros(kind.size)
        de_row[has_e] = de
        limited = np.concatenate((moving[1:], np.flatnonzero(kind == _FILAMENT)))
        feed[limited] = axis_limited_feed_mm_min(delta[limited], de_row[limited], feed[limited], printer.limits)
    f_text = _feed_words(feed[kind != _FIRMWARE], feed0, printer)
    xyz_text = [f"X{x:.3f} Y{y:.3f} Z{z:.3f}" for x, y, z in q.tolist()]
    e_text = [f"E{v:.5f}" for v in word.tolist()]
    out, i_xyz, i_e, i_f = [], 0, 0, 0
    for row, k in enumerate(kind.tolist()):
        if k == _TRAVEL:
            out.append(f"G0 {xyz_text[i_xyz]}{f_text[i_f]}")
            i_xyz += 1
        elif k == _EXTRUDE:
            out.append(f"G1 {xyz_text[i_xyz]} {e_text[i_e]}{f_text[i_f]}")
            i_xyz += 1
            i_e += 1
        elif k == _FILAMENT:
            out.append(f"G1 {e_text[i_e]}{f_text[i_f]} ; {rows.comment[row]}")
            i_e += 1
        else:
            out.append("G10 ; retract" if rows.comment[row] == "retract" else "G11 ; restore")
            continue
        i_f += 1
    return out


def _feed_word(feed: float, printer: PrinterProfile | None) -> str:
    """' F<feed>' (mm/min, a whole number); ParameterError where a printer's file would get F0."""
    if printer is not None and round(feed) < 1:
        raise ParameterError(f"feed_mm_min = {feed:g} would be written as F0, which a firmware refuses "
                             "(feeds are mm/min)")
    return f" F{round(feed)}"


def _feed_words(feed: np.ndarray, feed0: float, printer: PrinterProfile | None) -> list[str]:
    """The F word of each move in order: '' where the feed equals the modal one (``feed0`` before the first)."""
    changed = feed != np.concatenate(([feed0], feed[:-1]))
    words = [""] * feed.size
    for i in np.flatnonzero(changed).tolist():
        words[i] = _feed_word(float(feed[i]), printer)
    return words


def _interleaved(lines: list, rows: _Rows, row_lines: list[str]) -> None:
    """Append the rows' lines to ``lines`` with each note before its row."""
    at = 0
    for row, note in rows.notes:
        lines += row_lines[at:row]
        lines += note
        at = row
    lines += row_lines[at:]


def _placed(points: np.ndarray, z_offset: float) -> np.ndarray:
    p = np.array(points, dtype=np.float64)
    p[:, 2] = _z_up(p[:, 2] + z_offset)
    return p


@dataclass(frozen=True)
class Rendered:
    """A written G-code file: its text, the motion model's print time (None when bare) and the part's box.

    ``part_box_mm``: ((x0, y0, z0), (x1, y1, z1)) of every move of the toolpath, G-code mm. ``moves``: with a
    printer, the file's moves as :func:`~nozzlepath.gcode.read.parse_gcode` reads ``text`` (the time model read
    them; ``source`` '<string>'), so that a caller checking the file need not read it again; None when bare.
    """

    text: str
    est_print_time_s: float | None
    part_box_mm: tuple
    moves: Moves | None = None


class _Progress:
    """Where an ``M73`` line goes (filled in once the file's time is known)."""


def part_box_mm(toolpath, machine: MachineParams) -> tuple:
    """((x0, y0, z0), (x1, y1, z1)) of every point of ``toolpath`` (runs and travels) in G-code mm."""
    pts = np.concatenate([np.asarray(p.points, float) for p in toolpath.passes]
                         + [np.asarray(t, float) for t in toolpath.travels])
    with np.errstate(over="ignore", invalid="ignore"):
        pts = _placed(pts, machine.z_offset_mm)
        pts[:, 0] += machine.offset_mm[0] - toolpath.origin_mm[0]
        pts[:, 1] += machine.offset_mm[1] - toolpath.origin_mm[1]
    return tuple(float(v) for v in pts.min(axis=0)), tuple(float(v) for v in pts.max(axis=0))


def centred_offset_mm(toolpath, printer: PrinterProfile) -> tuple[float, float]:
    """``MachineParams.offset_mm`` that puts the centre of the toolpath's XY box on the bed's centre (mm)."""
    (x0, y0, _), (x1, y1, _) = part_box_mm(toolpath, MachineParams(offset_mm=toolpath.origin_mm))
    bx1, by1 = printer.bed_max_mm
    cx, cy = 0.5 * (printer.bed_origin_mm[0] + bx1), 0.5 * (printer.bed_origin_mm[1] + by1)
    return (round(cx - 0.5 * (x0 + x1 - 2 * toolpath.origin_mm[0]), 3),
            round(cy - 0.5 * (y0 + y1 - 2 * toolpath.origin_mm[1]), 3))


def _check_finite(toolpath) -> None:
    arrays = [p.points for p in toolpath.passes] + [p.e for p in toolpath.passes] + list(toolpath.travels)
    for arr in arrays:
        if not np.isfinite(arr).all():
            raise GCodeError("toolpath holds NaN or inf coordinates or E values; refusing to write G-code")


def _n_points(toolpath) -> int:
    return sum(np.asarray(p.points).shape[0] for p in toolpath.passes)


def header_lines(toolpath, m: MachineParams) -> list[str]:
    """The file's first two lines: what it holds (a whole part's planar layers and non-planar shells, or a
    non-planar top alone; runs and points) and the placement comment (:mod:`nozzlepath.gcode.placement`)."""
    layers = {getattr(p, "layer", -1) for p in toolpath.passes} - {-1}
    shells = {getattr(p, "shell", 1) for p in toolpath.passes if getattr(p, "layer", -1) == -1}
    n_shells = f"{len(shells)} non-planar shell{'' if len(shells) == 1 else 's'}"
    what = (f"whole part: {len(layers)} planar layers under {n_shells}" if layers
            else "non-planar top layer" if len(shells) == 1 else n_shells)
    # Where grid node (0, 0) is written: the offset taken to the G-code's lattice, as the writer places the points.
    placed = tuple(float(toolpath.origin_mm[k] + on_lattice(m.offset_mm[k] - toolpath.origin_mm[k])) for k in (0, 1))
    return [f"; nozzlepath {__version__}: {what}, {len(toolpath.passes)} extruding runs, {_n_points(toolpath)} points",
            placement_comment(placed, m.z_offset_mm)]


def _bare(toolpath, m: MachineParams) -> str:
    out = header_lines(toolpath, m)
    if m.header:
        out.extend(m.header.splitlines())
    out += _generic(m)
    placed = _Placed(toolpath, m)
    out.append(f"G0 Z{fixed_text(placed.travels[0][0, 2], XYZ_DECIMALS)}{_feed_word(m.travel_feed_mm_min, None)} "
               "; safe height")
    rows = _runs(placed, m, None)
    _interleaved(out, rows, _written_rows(rows, m, *placed.shift_mm, m.travel_feed_mm_min, None))
    out.append("; end of toolpath")
    if m.footer:
        out.extend(m.footer.splitlines())
    return "\n".join(out) + "\n"


def _generic(m: MachineParams) -> list[str]:
    return ["G21 ; millimetres", "G90 ; absolute XYZ", "M83 ; relative E" if m.relative_e else "M82 ; absolute E",
            "G92 E0 ; reset extruder"]


class _Placed:
    """A toolpath's runs and travels placed as G-code has them (Z offset and rounded up; XY before ``shift_mm``)."""

    def __init__(self, toolpath, m: MachineParams):
        self.passes = toolpath.passes
        self.runs = [_placed(p.points, m.z_offset_mm) for p in toolpath.passes]
        self.travels = [_placed(t, m.z_offset_mm) for t in toolpath.travels]
        self.retract = [m.retract_mm > 0 and _xy_length(t) >= m.retract_min_travel_mm for t in toolpath.travels]
        # On the 0.001 mm lattice, so points the planner put on it are written as planned (paths.rounding).
        self.shift_mm = tuple(float(on_lattice(m.offset_mm[k] - toolpath.origin_mm[k])) for k in (0, 1))


def _runs(placed: _Placed, m: MachineParams, printer: PrinterProfile | None, annotator=None) -> _Rows:
    """The rows of the first travel, the runs, their travels and retractions, with the annotator's notes."""
    rows = _Rows()
    firmware = printer is not None and printer.firmware_retraction
    feeds = dict(m.feature_feeds_mm_min)  # the feed of each run: its feature's, else the print feed
    n = len(placed.passes)
    e = 0.0
    rows.add(_TRAVEL, placed.travels[0], None, m.travel_feed_mm_min)
    for k, (p, pts) in enumerate(zip(placed.passes, placed.runs, strict=True)):
        if annotator is not None:
            rows.note(annotator.before_run(p))
        if k > 0:
            rows.add(_TRAVEL, placed.travels[k][1:], None, m.travel_feed_mm_min)
        if k > 0 and placed.retract[k]:
            rows.filament(e, "restore", m.retract_feed_mm_min, firmware)
        if annotator is not None and len(pts) > 1:
            for seg, lines in annotator.segments(p):
                rows.note(lines, rows.n + seg)
        rows.add(_EXTRUDE, pts[1:], np.asarray(p.e)[1:], feeds.get(getattr(p, "feature", ""), m.feed_mm_min))
        e = float(p.e[-1])
        if k < n - 1 and placed.retract[k + 1]:
            rows.filament(e - m.retract_mm, "retract", m.retract_feed_mm_min, firmware)
    rows.add(_TRAVEL, placed.travels[-1][1:], None, m.travel_feed_mm_min)
    return rows


def _xy_length(points) -> float:
    """XY length (mm) of a travel polyline."""
    d = np.diff(np.asarray(points, dtype=np.float64)[:, :2], axis=0)
    return float(np.hypot(d[:, 0], d[:, 1]).sum())


def _feature(run) -> str:
    f = getattr(run, "feature", "") or KIND_FEATURES.get(getattr(run, "kind", "raster"), "top_skin")
    if f not in FEATURE_TYPES:
        raise GCodeError(f"a run's feature must be one of {', '.join(FEATURE_TYPES)}, got {f!r}")
    return f


def _segment_values(run, name: str) -> np.ndarray:
    """(n - 1,) width or height of each segment of ``run`` (NaN where not given)."""
    n = np.asarray(run.points).shape[0] - 1
    value = np.asarray(getattr(run, name, math.nan), dtype=np.float64)
    if value.ndim == 0 or value.shape == (n,):
        return np.broadcast_to(value, (n,))
    raise GCodeError(f"a run's {name} must be one value or one per segment ({n}), got shape {value.shape}")


class _Annotator:
    """Layer changes, feature types, widths and heights, progress slots and the fan, before the moves."""

    def __init__(self, placed: _Placed, printer: PrinterProfile):
        self.printer = printer
        self.layer = self.type = self.width = None
        self.height = math.nan  # the last ;HEIGHT: written, rounded as written (NaN: none since the layer change)
        self.fan_on = False
        self.tops = {}  # (layer, shell) -> top Z of that layer or shell, G-code mm
        for p, pts in zip(placed.passes, placed.runs, strict=True):
            key = (getattr(p, "layer", -1), getattr(p, "shell", 1))
            self.tops[key] = max(self.tops.get(key, -math.inf), float(pts[:, 2].max()))
        self.n_layers = len(self.tops)

    def before_run(self, run) -> list:
        """Lines before a run's travel: its progress slot, and the layer change where its layer or shell begins."""
        out = [_Progress()] if self.printer.supports_m73 else []
        key = (getattr(run, "layer", -1), getattr(run, "shell", 1))
        if key != self.layer:
            self.layer = key
            median = float(np.median(_segment_values(run, "height_mm")))
            out += [";LAYER_CHANGE", f";Z:{fixed_text(self.tops[key], XYZ_DECIMALS)}"]
            self.height = round(median, ANNOTATION_DECIMALS) + 0.0 if math.isfinite(median) else math.nan
            if math.isfinite(median):
                out.append(f";HEIGHT:{self.height:.{ANNOTATION_DECIMALS}f}")
            if not self.fan_on and key[0] != 0 and self.printer.fan_percent > 0:
                out.append(f"M106 S{round(2.55 * self.printer.fan_percent)} ; part fan")
                self.fan_on = True
        return out

    def segments(self, run) -> list[tuple[int, list]]:
        """(segment, lines) before the segments of a run of at least one segment: its type and width before the
        first, a height wherever the written height changes (segments without one keep the last)."""
        out = []
        t = FEATURE_TYPES[_feature(run)]
        if t != self.type:
            out.append(f";TYPE:{t}")
            self.type = t
        width = float(_segment_values(run, "width_mm")[0])
        text = None if not math.isfinite(width) else fixed_text(width, ANNOTATION_DECIMALS)
        if text and text != self.width:
            out.append(f";WIDTH:{text}")
            self.width = text
        notes = [(0, out)]
        h = round_decimals(_segment_values(run, "height_mm"), ANNOTATION_DECIMALS) + 0.0
        given = np.flatnonzero(np.isfinite(h))
        if given.size:
            written = h[given]
            changed = written != np.concatenate(([self.height], written[:-1]))
            for seg, value in zip(given[changed].tolist(), written[changed].tolist(), strict=True):
                line = f";HEIGHT:{value:.{ANNOTATION_DECIMALS}f}"
                if seg == 0:
                    out.append(line)
                else:
                    notes.append((seg, [line]))
            self.height = float(written[-1])
        return notes


def _object_lines(printer: PrinterProfile, box) -> tuple[list, list, list]:
    """(definition, start, end) lines of the part's exclude-object label in the printer's flavour."""
    (x0, y0, _), (x1, y1, _) = box
    name = OBJECT_NAME
    if printer.flavour == "klipper":
        c = lambda v: fixed_text(v, XYZ_DECIMALS)  # noqa: E731
        poly = ",".join(f"[{c(x)},{c(y)}]" for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)))
        return ([f"EXCLUDE_OBJECT_DEFINE NAME={name} CENTER={c(0.5 * (x0 + x1))},{c(0.5 * (y0 + y1))} "
                 f"POLYGON=[{poly}]"],
                [f"; printing object {name}", f"EXCLUDE_OBJECT_START NAME={name}"],
                [f"EXCLUDE_OBJECT_END NAME={name}", f"; stop printing object {name}"])
    return (["M486 T1 ; one object"], [f"; printing object {name}", "M486 S0"],
            ["M486 S-1", f"; stop printing object {name}"])


def _with_printer(toolpath, m: MachineParams, printer: PrinterProfile) -> Rendered:
    box = part_box_mm(toolpath, m)
    for v in box[0] + box[1]:
        fixed_text(v, XYZ_DECIMALS)  # a placement out of floating point's range is refused before the bed check
    printer.check_fits(box)
    out = header_lines(toolpath, m)
    out.append(f"; printer {printer.name} ({printer.flavour})")
    estimate_slot = len(out)
    out.append(None)
    define, start, end = _object_lines(printer, box)
    out += define
    if m.header:
        out.extend(m.header.splitlines())
    out += [";TYPE:Custom"] + printer.render("start", box).strip("\n").splitlines()
    out.append(printer.accel_gcode())
    out += _generic(m)
    out += start
    placed = _Placed(toolpath, m)
    z_only = float(axis_limited_feed_mm_min([(0.0, 0.0, 1.0)], [0.0], [m.travel_feed_mm_min], printer.limits)[0])
    out.append(f"G0 Z{fixed_text(placed.travels[0][0, 2], XYZ_DECIMALS)}{_feed_word(z_only, printer)} ; safe height")
    rows = _runs(placed, m, printer, _Annotator(placed, printer))
    _interleaved(out, rows, _written_rows(rows, m, *placed.shift_mm, z_only, printer))
    out.append("; end of toolpath")
    out += end
    if m.footer:
        out.extend(m.footer.splitlines())
    out += [";TYPE:Custom"] + printer.render("end", box).strip("\n").splitlines()
    if printer.supports_m73:
        out.append(_Progress())

    real = [line for line in out if isinstance(line, str)]
    real_text = "\n".join(real) + "\n"
    moves = parse_gcode(real_text)
    est = estimate_gcode(real_text, printer.limits, moves=moves)
    total = est.total_s
    slots, next_line = [], 1
    for line in out:
        if isinstance(line, str):
            next_line += 1
        elif isinstance(line, _Progress):
            slots.append(next_line)
    elapsed = iter(est.elapsed_before_line_s(slots).tolist())
    text, last = [], None
    line_of_real = [0]  # 1-based line in the file of each line of real_text (which lacks the estimate and M73)
    for k, line in enumerate(out):
        if k == estimate_slot:
            text.append(f"; estimated printing time (normal mode) = {format_dhms(total)}")
        elif isinstance(line, _Progress):
            t = next(elapsed)
            pct = 100 if total <= 0 else min(100, int(100.0 * t / total + 1e-9))  # the last slot is 100, not 99.99
            progress = f"M73 P{pct} R{max(0, round((total - t) / 60.0))}"
            if progress != last:
                text.append(progress)
                last = progress
        else:
            text.append(line)
            line_of_real.append(len(text))
    # The lines added are a comment and M73s, which the reader skips: the same moves, on their lines in the file
    # (unless a profile's text held a character that splits lines for the reader, so real_text's count is off).
    moves = (dataclasses.replace(moves, line=np.asarray(line_of_real, dtype=np.int64)[moves.line],
                                 lines_read=len(text)) if moves.lines_read == len(real) else None)
    return Rendered("\n".join(text) + "\n", total, box, moves)


def render_gcode(toolpath, machine: MachineParams | None = None, printer: PrinterProfile | None = None) -> Rendered:
    """The G-code of ``toolpath`` (bare when ``printer`` is None) with its estimated time and bounding box.

    Raises
    ------
    GCodeError
        Non-finite coordinates or E values, an unknown feature type.
    ParameterError
        The part does not fit the printer's bed (the message gives the sizes).
    """
    m = machine or MachineParams()
    _check_finite(toolpath)
    if printer is None:
        text = _bare(toolpath, m)
        return Rendered(text, None, part_box_mm(toolpath, m))
    return _with_printer(toolpath, m, printer)


def gcode_text(toolpath, machine: MachineParams | None = None, printer: PrinterProfile | None = None) -> str:
    """The G-code of ``toolpath`` as text (LF line ends, trailing newline); see :func:`render_gcode`."""
    return render_gcode(toolpath, machine, printer).text


def write_gcode(path, toolpath, machine: MachineParams | None = None, printer: PrinterProfile | None = None) -> None:
    """Write :func:`gcode_text` atomically to ``path``."""
    write_text_atomic(path, gcode_text(toolpath, machine, printer))
