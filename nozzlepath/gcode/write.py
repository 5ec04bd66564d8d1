"""The one G-code writer: pure serialisation of a Toolpath's typed moves (G0 travel, G1 extrude).

Output: a machine header (the user's ``MachineParams.header`` text, then the generic lines
G21, G90, M82 or M83, G92 E0), the moves, and a footer (lift to the safe height, the user's
footer text). Only G0 and G1; XYZ with 3 decimals, E with 5, F as integers; never NaN or inf.
XY are placed with ``offset_mm`` (G-code XY of grid node (0, 0)); Z gets ``z_offset_mm`` and is
rounded *up* to the 0.001 mm grid, so rounding never lowers the nozzle. Absolute E is rounded
per line; relative E is the difference of the rounded absolute values, so the two modes agree.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import GCodeError
from ..fileio import write_text_atomic
from ..paths.toolpath import MachineParams, Toolpath
from ..tolerances import ZROUND_SLACK

XYZ_DECIMALS = 3
E_DECIMALS = 5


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
    """Accumulates G-code lines; tracks E and the modal feed."""

    def __init__(self, toolpath: Toolpath, machine: MachineParams):
        self.m = machine
        self.dx = machine.offset_mm[0] - toolpath.origin_mm[0]
        self.dy = machine.offset_mm[1] - toolpath.origin_mm[1]
        self.lines: list[str] = []
        self.feed = None
        self.e_written = 0.0  # rounded absolute E last sent

    def _f(self, feed: float) -> str:
        if feed == self.feed:
            return ""
        self.feed = feed
        return f" F{round(feed)}"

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
            self.lines.append(f"G0 {self.xyz(p)}{self._f(self.m.travel_feed_mm_min)}")

    def extrude(self, pts: np.ndarray, e: np.ndarray) -> None:
        for p, ev in zip(pts, e, strict=True):
            self.lines.append(f"G1 {self.xyz(p)} {self.e_word(ev)}{self._f(self.m.feed_mm_min)}")

    def filament(self, e_abs: float, comment: str) -> None:
        self.lines.append(f"G1 {self.e_word(e_abs)}{self._f(self.m.retract_feed_mm_min)} ; {comment}")


def _placed(points: np.ndarray, z_offset: float) -> np.ndarray:
    p = np.array(points, dtype=np.float64)
    p[:, 2] = _z_up(p[:, 2] + z_offset)
    return p


def gcode_text(toolpath: Toolpath, machine: MachineParams | None = None) -> str:
    """The G-code of ``toolpath`` as text (LF line ends, trailing newline); GCodeError on non-finite values."""
    m = machine or MachineParams()
    for arr in [p.points for p in toolpath.passes] + [p.e for p in toolpath.passes] + list(toolpath.travels):
        if not np.isfinite(arr).all():
            raise GCodeError("toolpath holds NaN or inf coordinates or E values; refusing to write G-code")
    from .. import __version__

    w = _Writer(toolpath, m)
    out = w.lines
    out.append(f"; nozzlepath {__version__}: non-planar XY-parallel toolpath, {toolpath.n_passes} passes, "
               f"{toolpath.n_points} NL-points")
    if m.header:
        out.extend(m.header.splitlines())
    out += ["G21 ; millimetres", "G90 ; absolute XYZ", "M83 ; relative E" if m.relative_e else "M82 ; absolute E",
            "G92 E0 ; reset extruder"]
    first = _placed(toolpath.travels[0], m.z_offset_mm)
    out.append(f"G0 Z{_num(first[0, 2], XYZ_DECIMALS)}{w._f(m.travel_feed_mm_min)} ; safe height")
    w.travel(first)
    e = 0.0
    for k, p in enumerate(toolpath.passes):
        if k > 0:
            w.travel(_placed(toolpath.travels[k], m.z_offset_mm)[1:])
        if m.retract_mm > 0 and k > 0:
            w.filament(e, "restore")
        pts = _placed(p.points, m.z_offset_mm)
        w.extrude(pts[1:], p.e[1:])
        e = float(p.e[-1])
        if m.retract_mm > 0 and k < toolpath.n_passes - 1:
            w.filament(e - m.retract_mm, "retract")
    w.travel(_placed(toolpath.travels[-1], m.z_offset_mm)[1:])
    out.append("; end of toolpath")
    if m.footer:
        out.extend(m.footer.splitlines())
    return "\n".join(out) + "\n"


def write_gcode(path, toolpath: Toolpath, machine: MachineParams | None = None) -> None:
    """Write :func:`gcode_text` atomically to ``path``."""
    write_text_atomic(path, gcode_text(toolpath, machine))
