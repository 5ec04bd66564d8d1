"""The G-code writer as it was written first, one move at a time (commit 6ebeed1, before the writer worked over
whole arrays): the reference that ``nozzlepath.gcode.write`` must equal byte for byte.

Kept as it was, Python ``round`` of numpy and Python floats included (coordinates and a run's E are numpy
scalars, retractions and annotations Python floats: they round differently just below a half). The parts of
the writer that did not change (the bounding box, the feature names) come from the package.
"""

from __future__ import annotations

import math

import numpy as np

from nozzlepath.errors import GCodeError, ParameterError
from nozzlepath.gcode.motion import axis_limited_feed_mm_min, estimate_gcode, format_dhms
from nozzlepath.gcode.printer import PrinterProfile
from nozzlepath.gcode.write import (
    ANNOTATION_DECIMALS,
    E_DECIMALS,
    FEATURE_TYPES,
    KIND_FEATURES,
    OBJECT_NAME,
    XYZ_DECIMALS,
    Rendered,
    header_lines,
    part_box_mm,
)
from nozzlepath.paths.rounding import on_lattice
from nozzlepath.paths.toolpath import MachineParams
from nozzlepath.tolerances import ZROUND_SLACK


def _num(value: float, decimals: int) -> str:
    """Fixed-decimal text of a finite number, never '-0.000'; GCodeError for inf or NaN."""
    if not math.isfinite(value):
        raise GCodeError(f"a G-code number would be {value}: an offset, clearance or height is out of the "
                         "range of floating point; refusing to write G-code with a non-finite value")
    return f"{round(value, decimals) + 0.0:.{decimals}f}"


def _z_up(z: np.ndarray) -> np.ndarray:
    """Z rounded up to the 0.001 mm grid (a slack of ZROUND_SLACK thousandths keeps values already on it)."""
    scale = 10**XYZ_DECIMALS
    with np.errstate(over="ignore", invalid="ignore"):  # huge Z become inf, refused by _num
        return np.ceil(z * scale - ZROUND_SLACK) / scale


class _Writer:
    """Accumulates G-code lines; tracks E, the modal feed and (with motion limits) the position."""

    def __init__(self, toolpath, machine: MachineParams, printer: PrinterProfile | None = None):
        self.m = machine
        self.printer = printer
        # On the 0.001 mm lattice, so points the planner put on it are written as planned (paths.rounding).
        self.dx, self.dy = (float(on_lattice(machine.offset_mm[k] - toolpath.origin_mm[k])) for k in (0, 1))
        self.lines: list = []
        self.feed = None
        self.e_written = 0.0  # rounded absolute E last sent
        self.pos = None  # written XYZ (floats of the text) of the last move, for the feed limits

    def _f(self, feed: float) -> str:
        if feed == self.feed:
            return ""
        self.feed = feed
        if self.printer is not None and round(feed) < 1:
            raise ParameterError(f"feed_mm_min = {feed:g} would be written as F0, which a firmware refuses "
                                 "(feeds are mm/min)")
        return f" F{round(feed)}"

    def _limited(self, p, feed: float, de: float = 0.0) -> float:
        """``feed`` lowered so no axis of the move from the last position to ``p`` exceeds its limit."""
        if self.printer is None:
            return feed
        q = [float(_num(p[0] + self.dx, XYZ_DECIMALS)), float(_num(p[1] + self.dy, XYZ_DECIMALS)),
             float(_num(p[2], XYZ_DECIMALS))]
        prev, self.pos = self.pos, q
        if prev is None:
            return feed
        d = np.subtract(q, prev)
        return float(axis_limited_feed_mm_min(d[None], [de], [feed], self.printer.limits)[0])

    def xyz(self, p) -> str:
        return (f"X{_num(p[0] + self.dx, XYZ_DECIMALS)} Y{_num(p[1] + self.dy, XYZ_DECIMALS)} "
                f"Z{_num(p[2], XYZ_DECIMALS)}")

    def e_word(self, e_abs: float) -> str:
        e = round(e_abs, E_DECIMALS)
        word = e - self.e_written if self.m.relative_e else e
        self.e_written = e
        return f"E{_num(word, E_DECIMALS)}"

    def travel(self, pts: np.ndarray) -> None:
        for p in pts:
            feed = self._limited(p, self.m.travel_feed_mm_min)
            self.lines.append(f"G0 {self.xyz(p)}{self._f(feed)}")

    def extrude(self, pts: np.ndarray, e: np.ndarray, on_segment=None) -> None:
        for k, (p, ev) in enumerate(zip(pts, e, strict=True)):
            if on_segment is not None:
                on_segment(k)
            before = self.e_written
            e_text = self.e_word(ev)
            feed = self._limited(p, self.m.feed_mm_min, self.e_written - before)
            self.lines.append(f"G1 {self.xyz(p)} {e_text}{self._f(feed)}")

    def filament(self, e_abs: float, comment: str) -> None:
        if self.printer is not None and self.printer.firmware_retraction:
            self.lines.append("G10 ; retract" if comment == "retract" else "G11 ; restore")
            return
        before = self.e_written
        e_text = self.e_word(e_abs)
        feed = self.m.retract_feed_mm_min
        if self.printer is not None:
            feed = float(axis_limited_feed_mm_min(np.zeros((1, 3)), [self.e_written - before], [feed],
                                                  self.printer.limits)[0])
        self.lines.append(f"G1 {e_text}{self._f(feed)} ; {comment}")


def _placed(points: np.ndarray, z_offset: float) -> np.ndarray:
    p = np.array(points, dtype=np.float64)
    p[:, 2] = _z_up(p[:, 2] + z_offset)
    return p


class _Progress:
    """Where an ``M73`` line goes (filled in once the file's time is known)."""


def _check_finite(toolpath) -> None:
    arrays = [p.points for p in toolpath.passes] + [p.e for p in toolpath.passes] + list(toolpath.travels)
    for arr in arrays:
        if not np.isfinite(arr).all():
            raise GCodeError("toolpath holds NaN or inf coordinates or E values; refusing to write G-code")



def _bare(toolpath, m: MachineParams) -> str:
    w = _Writer(toolpath, m)
    out = w.lines
    out += header_lines(toolpath, m)
    if m.header:
        out.extend(m.header.splitlines())
    out += _generic(m)
    first = _placed(toolpath.travels[0], m.z_offset_mm)
    out.append(f"G0 Z{_num(first[0, 2], XYZ_DECIMALS)}{w._f(m.travel_feed_mm_min)} ; safe height")
    w.travel(first)
    _runs(w, toolpath)
    out.append("; end of toolpath")
    if m.footer:
        out.extend(m.footer.splitlines())
    return "\n".join(out) + "\n"


def _generic(m: MachineParams) -> list[str]:
    return ["G21 ; millimetres", "G90 ; absolute XYZ", "M83 ; relative E" if m.relative_e else "M82 ; absolute E",
            "G92 E0 ; reset extruder"]


def _runs(w: _Writer, toolpath, annotate=None) -> None:
    """Travels, runs and retractions; ``annotate(k, run, seg)`` adds lines before run k's segment ``seg``."""
    m = w.m
    n = len(toolpath.passes)
    e = 0.0
    retract = [m.retract_mm > 0 and _xy_length(t) >= m.retract_min_travel_mm for t in toolpath.travels]
    for k, p in enumerate(toolpath.passes):
        if annotate is not None:
            annotate(k, p, None)
        if k > 0:
            w.travel(_placed(toolpath.travels[k], m.z_offset_mm)[1:])
        if k > 0 and retract[k]:
            w.filament(e, "restore")
        pts = _placed(p.points, m.z_offset_mm)
        hook = None if annotate is None else (lambda seg, k=k, p=p: annotate(k, p, seg))
        w.extrude(pts[1:], np.asarray(p.e)[1:], hook)
        e = float(p.e[-1])
        if k < n - 1 and retract[k + 1]:
            w.filament(e - m.retract_mm, "retract")
    w.travel(_placed(toolpath.travels[-1], m.z_offset_mm)[1:])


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

    def __init__(self, w: _Writer, toolpath, printer: PrinterProfile):
        self.w, self.printer = w, printer
        self.layer = self.type = self.width = self.height = None
        self.fan_on = False
        self.tops = {}  # (layer, shell) -> top Z of that layer or shell, G-code mm
        for p in toolpath.passes:
            key = (getattr(p, "layer", -1), getattr(p, "shell", 1))
            z = float(_placed(p.points, w.m.z_offset_mm)[:, 2].max())
            self.tops[key] = max(self.tops.get(key, -math.inf), z)
        self.n_layers = len(self.tops)

    def _text(self, value: float) -> str | None:
        return None if not math.isfinite(value) else _num(value, ANNOTATION_DECIMALS)

    def __call__(self, k: int, run, seg) -> None:
        out = self.w.lines
        if seg is None:  # before the run's travel
            key = (getattr(run, "layer", -1), getattr(run, "shell", 1))
            if self.printer.supports_m73:
                out.append(_Progress())
            if key != self.layer:
                self.layer = key
                heights = _segment_values(run, "height_mm")
                h = self._text(float(np.median(heights)))
                out += [";LAYER_CHANGE", f";Z:{_num(self.tops[key], XYZ_DECIMALS)}"] + ([f";HEIGHT:{h}"] if h else [])
                self.height = h
                if not self.fan_on and key[0] != 0 and self.printer.fan_percent > 0:
                    out.append(f"M106 S{round(2.55 * self.printer.fan_percent)} ; part fan")
                    self.fan_on = True
            return
        if seg == 0:
            t = FEATURE_TYPES[_feature(run)]
            if t != self.type:
                out.append(f";TYPE:{t}")
                self.type = t
            width = self._text(float(_segment_values(run, "width_mm")[0]))
            if width and width != self.width:
                out.append(f";WIDTH:{width}")
                self.width = width
        h = self._text(float(_segment_values(run, "height_mm")[seg]))
        if h and h != self.height:
            out.append(f";HEIGHT:{h}")
            self.height = h


def _object_lines(printer: PrinterProfile, box) -> tuple[list, list, list]:
    """(definition, start, end) lines of the part's exclude-object label in the printer's flavour."""
    (x0, y0, _), (x1, y1, _) = box
    name = OBJECT_NAME
    if printer.flavour == "klipper":
        c = lambda v: _num(v, XYZ_DECIMALS)  # noqa: E731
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
        _num(v, XYZ_DECIMALS)  # a placement out of floating point's range is refused before the bed check
    printer.check_fits(box)
    w = _Writer(toolpath, m, printer)
    out = w.lines
    out += header_lines(toolpath, m)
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
    first = _placed(toolpath.travels[0], m.z_offset_mm)
    z_only = axis_limited_feed_mm_min([(0.0, 0.0, 1.0)], [0.0], [m.travel_feed_mm_min], printer.limits)[0]
    out.append(f"G0 Z{_num(first[0, 2], XYZ_DECIMALS)}{w._f(float(z_only))} ; safe height")
    annotator = _Annotator(w, toolpath, printer)
    w.travel(first)
    _runs(w, toolpath, annotator)
    out.append("; end of toolpath")
    out += end
    if m.footer:
        out.extend(m.footer.splitlines())
    out += [";TYPE:Custom"] + printer.render("end", box).strip("\n").splitlines()
    if printer.supports_m73:
        out.append(_Progress())

    real = [line for line in out if isinstance(line, str)]
    est = estimate_gcode("\n".join(real) + "\n", printer.limits)
    total = est.total_s
    slots, next_line = [], 1
    for line in out:
        if isinstance(line, str):
            next_line += 1
        elif isinstance(line, _Progress):
            slots.append(next_line)
    elapsed = iter(est.elapsed_before_line_s(slots).tolist())
    text, last = [], None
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
    return Rendered("\n".join(text) + "\n", total, box)


def render_gcode(toolpath, machine: MachineParams | None = None, printer: PrinterProfile | None = None) -> Rendered:
    """What the scalar writer wrote for ``toolpath``: :class:`Rendered` text, time and box."""
    m = machine or MachineParams()
    _check_finite(toolpath)
    if printer is None:
        text = _bare(toolpath, m)
        return Rendered(text, None, part_box_mm(toolpath, m))
    return _with_printer(toolpath, m, printer)


