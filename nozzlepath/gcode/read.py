"""Reading G-code from any slicer into arrays of linear moves (mm, filament mm, mm/min).

Understood (Marlin semantics):

* ``G0``/``G1`` with X Y Z E F (G0 extrudes like G1 if it carries E, as in Marlin);
* ``G2``/``G3`` arcs in the XY plane, centre by I J (relative to the start) or radius R (R < 0: the long
  way round), split into chords within :data:`ARC_CHORD_TOL_MM`; Z and E interpolate along the arc;
* ``G90``/``G91`` absolute/relative XYZ, and E too unless ``M82``/``M83`` (absolute/relative E) have set
  E's mode, which then holds (Marlin 2);
* ``G92`` sets logical positions (no axes: all zero); ``G28`` homes the named axes (none: all) to 0;
* ``G21`` millimetres (the only unit accepted: ``G20`` inches is refused), ``G17`` XY plane;
* retractions: E going back is remembered and the next E going forward refills it first, so only
  filament beyond the retraction is laid down (:attr:`Moves.deposit_mm`);
* comments ``; ...`` and ``( ... )`` (an unclosed ``(`` comments out the rest of the line), line numbers ``N..``
  and ``*checksum`` (verified); words run together (``G1X3E0.3``) are split at their letters, as firmware does;
* PrusaSlicer/SuperSlicer/OrcaSlicer annotations ``;TYPE:name`` and ``;WIDTH:mm`` are kept per move.

Every other code (M104, M106, T0, G4, ...) is ignored. Refused with a :class:`GCodeError` naming the
line: inches (G20), volumetric E (M200 D>0), arcs outside the XY plane or with P turns, impossible arc
radii, a ``;WIDTH:`` that is not a width in
:data:`~nozzlepath.limits.WIDTH_MM`, a move's word outside its range (:data:`WORD_RANGES`), a move that reaches
beyond :data:`~nozzlepath.limits.POSITION_MM` or an E beyond :data:`~nozzlepath.limits.FILAMENT_MM` (through
G91 or G92), and any word whose value is missing (a truncated line), not a plain decimal number (scientific
notation such as ``X1e5``, which firmware would read as ``X1 E5``), or not finite. Quoted text is cut to
:data:`QUOTE_CHARS` characters.
"""

from __future__ import annotations

import math
import os
import re
from array import array
from dataclasses import dataclass, field

import numpy as np

from ..errors import GCodeError, ParameterError
from ..fileio import read_input
from ..limits import FEED_MM_MIN, FILAMENT_MM, POSITION_MM, WIDTH_MM, Range
from ..tolerances import ARC_RADIUS_REL_EPS, ARC_SWEEP_EPS_RAD

#: Largest distance between an arc and its chords (mm) when G2/G3 are split into G1 segments.
ARC_CHORD_TOL_MM = 1e-3

_WORD = re.compile(r"([A-Z])([^A-Z]*)")
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)")
# The command word (after an optional line number), spaces kept.
_COMMAND = re.compile(r"\s*(?:N\s*[0-9]+\s*)?[A-Z]\s*[+-]?[0-9.]*", re.IGNORECASE)
# A number run into a lower-case e and digits: scientific notation (1e400), which Marlin and Klipper read as two
# words (X1 E400). Refused; an upper-case E run on (G1X3E0.3, compact G-code) is read as firmware reads it.
_RUN_ON_E = re.compile(r"[0-9.]e[+-]?[0-9.]")
#: Characters of a line quoted in an error message at most.
QUOTE_CHARS = 120
# A linear move as writers put it: G0 or G1, then upper-case words of plain decimals each after one space (no
# line number, checksum or parentheses), then at most a comment. Read by the short path of _Reader.line, which
# gives what the general path gives for it; every other line takes the general path.
_PLAIN_MOVE = re.compile(r"G([01])((?: [XYZEF][+-]?(?:[0-9]{1,20}\.?[0-9]{0,20}|\.[0-9]{1,20}))+) *(?:;(.*))?")
_PLAIN_WORD = re.compile(r" ([XYZEF])([^ ]+)")
#: The range of each word of a move (G0-G3, G28, G92): coordinates and arc centres as positions, E as filament,
#: F from 0 (some tools write F0 for "unchanged") to the fastest feed (:mod:`nozzlepath.limits` says why).
WORD_RANGES = {**dict.fromkeys("XYZIJR", POSITION_MM), "E": FILAMENT_MM, "F": Range(0.0, FEED_MM_MIN.high)}
#: (low, high) of each word of a plain move, for the short path.
_PLAIN_BOUNDS = {k: (WORD_RANGES[k].low, WORD_RANGES[k].high) for k in "XYZEF"}
_FAR_MM = POSITION_MM.high
_E_LOW, _E_HIGH = FILAMENT_MM.low, FILAMENT_MM.high
_WORD_WHAT = {**dict.fromkeys("XYZ", "a coordinate, mm"), **dict.fromkeys("IJR", "an arc's centre or radius, mm"),
              "E": "mm of filament", "F": "a feed, mm/min"}


def _strip_parens(code: str) -> str:
    """``code`` with every ``( ... )`` comment replaced by a space; an unclosed ``(`` comments out the rest.
    Linear in the line's length."""
    out, i = [], 0
    while True:
        a = code.find("(", i)
        if a < 0:
            out.append(code[i:])
            return "".join(out)
        out.append(code[i:a])
        out.append(" ")
        b = code.find(")", a + 1)
        if b < 0:
            return "".join(out)
        i = b + 1


@dataclass(frozen=True)
class Moves:
    """Linear moves read from G-code, one row per move (arcs already split into chords).

    Attributes
    ----------
    start_mm, end_mm : (n, 3) float64, mm
        XYZ of the nozzle tip before and after the move, machine coordinates (G92 shifts applied).
    e_mm : (n,) float64, mm of filament
        Filament advanced during the move as commanded (negative: a retraction).
    deposit_mm : (n,) float64, mm of filament, >= 0
        Filament laid down during the move: what is left of a forward E after refilling earlier
        retractions.
    feed_mm_min : (n,) float64, mm/min
    line : (n,) int64
        1-based line of the file that commanded the move.
    width_mm : (n,) float64, mm
        Extrusion width from the last ``;WIDTH:`` annotation before the move, NaN where none.
    feature : (n,) int16
        Index into ``feature_names`` of the last ``;TYPE:`` annotation, -1 where none.
    feature_names : tuple of str
    source : str
        Where the G-code came from (a path or ``"<string>"``).
    lines_read : int
        Number of lines in the file.
    """

    start_mm: np.ndarray
    end_mm: np.ndarray
    e_mm: np.ndarray
    deposit_mm: np.ndarray
    feed_mm_min: np.ndarray
    line: np.ndarray
    width_mm: np.ndarray
    feature: np.ndarray
    feature_names: tuple = ()
    source: str = "<string>"
    lines_read: int = 0
    length_xy_mm: np.ndarray = field(init=False, repr=False, compare=False)
    length_3d_mm: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        for name in ("start_mm", "end_mm", "e_mm", "deposit_mm", "feed_mm_min", "line", "width_mm", "feature"):
            arr = np.asarray(getattr(self, name))
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        d = self.end_mm - self.start_mm
        lxy = np.hypot(d[:, 0], d[:, 1])
        l3 = np.sqrt(lxy * lxy + d[:, 2] * d[:, 2])
        for name, arr in (("length_xy_mm", lxy), ("length_3d_mm", l3)):
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return int(self.e_mm.shape[0])

    @property
    def extruding(self) -> np.ndarray:
        """(n,) bool: moves that lay a bead (filament deposited along a horizontal path)."""
        return (self.deposit_mm > 0) & (self.length_xy_mm > 0)

    @property
    def retractions(self) -> int:
        """Number of moves that pull filament back (E decreasing)."""
        return int(np.count_nonzero(self.e_mm < 0))


class _Reader:
    """The interpreter's state while reading one file (positions in logical coordinates plus G92 shifts)."""

    def __init__(self, source):
        self.source = source
        self.pos = [0.0, 0.0, 0.0]  # machine XYZ
        self.shift = [0.0, 0.0, 0.0]  # machine = logical + shift
        self.e_logical = 0.0
        self.feed = 0.0
        self.abs_xyz = True
        self.abs_e = True
        self.e_mode_set = None  # M82 -> True, M83 -> False: overrides G90/G91 for E (Marlin 2)
        self.xy_plane = True
        self.retracted = 0.0
        self.width = math.nan
        self.feature = -1
        self.feature_index: dict[str, int] = {}
        self.rows = array("d")  # 12 numbers per move (see :meth:`emit`)
        self.words_text = ""  # the current line's words after the command, as written
        self.line_text = ""  # the current line, as written

    def fail(self, lineno, text, why):
        shown = text.strip()
        if len(shown) > QUOTE_CHARS:
            shown = f"{shown[:QUOTE_CHARS]}... ({len(shown)} characters)"
        raise GCodeError(f"{self.source}, line {lineno}: {why} (line reads {shown!r})")

    def words(self, lineno, text, code, bare_ok=False):
        """{letter: float} of the words after the command; GCodeError for missing or bad numbers.

        ``bare_ok``: a letter without a number is a flag (G28 X) and reads as 0.
        """
        out = {}
        run_on = _RUN_ON_E.search(self.words_text)
        if run_on:
            around = self.words_text[max(run_on.start() - 12, 0):run_on.end() + 6].split()[-1]
            self.fail(lineno, text, f"{around!r} is scientific notation, which firmware reads as two words "
                      "(X1e5 as X1 E5): write plain decimals")
        for letter, value in _WORD.findall(code):
            if not value and bare_ok:
                out[letter] = 0.0
                continue
            if not value:
                self.fail(lineno, text, f"{letter} has no number (truncated or garbled line)")
            if not _NUMBER.fullmatch(value):
                self.fail(lineno, text, f"{letter}{value[:QUOTE_CHARS]} is not a number")
            v = float(value)
            if not math.isfinite(v):
                self.fail(lineno, text, f"{letter}{value[:QUOTE_CHARS]} is not a finite number")
            if letter in WORD_RANGES:
                try:
                    WORD_RANGES[letter].check(letter, v)
                except ParameterError as exc:
                    self.fail(lineno, text, f"{exc} ({_WORD_WHAT[letter]})")
            out[letter] = v
        return out

    def comment(self, text, lineno, line):
        body = text.strip()
        if body.startswith("TYPE:"):
            name = body[5:].strip()
            self.feature = self.feature_index.setdefault(name, len(self.feature_index))
        elif body.startswith("WIDTH:"):
            try:
                w = float(body[6:])
            except ValueError:
                w = math.nan
            if not WIDTH_MM.low <= w <= WIDTH_MM.high:  # NaN too
                self.fail(lineno, line, f";WIDTH:{body[6:].strip()[:40]} is not a bead width (a number of mm in "
                          f"[{WIDTH_MM.low:g}, {WIDTH_MM.high:g}])")
            self.width = w

    def emit(self, lineno, end, de):
        """Record one linear move from the current position to machine XYZ ``end`` advancing E by ``de``."""
        deposit = 0.0
        if de < 0:
            self.retracted -= de
        elif de > 0:
            refill = min(de, self.retracted)
            self.retracted -= refill
            deposit = de - refill
        far = _FAR_MM
        if not (-far <= end[0] <= far and -far <= end[1] <= far and -far <= end[2] <= far):
            self.fail(lineno, self.line_text, f"the move reaches X{end[0]:.6g} Y{end[1]:.6g} Z{end[2]:.6g}, beyond "
                      f"any printer (every coordinate within +/-{POSITION_MM.high:g} mm)")
        if not _E_LOW <= self.e_logical <= _E_HIGH:
            self.fail(lineno, self.line_text, f"E reaches {self.e_logical:.6g} mm of filament, beyond any print "
                      f"(within +/-{FILAMENT_MM.high:g} mm)")
        p = self.pos
        self.rows.extend((p[0], p[1], p[2], end[0], end[1], end[2], de, deposit, self.feed, lineno,
                          self.width, self.feature))
        self.pos = list(end)

    def target(self, w):
        """Machine XYZ a move's X Y Z words lead to."""
        pos = self.pos
        end = list(pos)
        if self.abs_xyz:
            shift = self.shift
            for k, axis in ((0, "X"), (1, "Y"), (2, "Z")):
                if axis in w:
                    end[k] = w[axis] + shift[k]
        else:
            for k, axis in ((0, "X"), (1, "Y"), (2, "Z")):
                if axis in w:
                    end[k] = pos[k] + w[axis]
        return end

    def delta_e(self, w):
        if "E" not in w:
            return 0.0
        if self.abs_e:
            de = w["E"] - self.e_logical
            self.e_logical = w["E"]
        else:
            de = w["E"]
            self.e_logical += de
        return de

    def linear(self, lineno, w):
        if "F" in w:
            self.feed = w["F"]
        end = self.target(w)
        de = self.delta_e(w)
        if end != self.pos or de != 0.0:
            self.emit(lineno, end, de)

    def arc(self, lineno, text, w, clockwise):
        if not self.xy_plane:
            self.fail(lineno, text, "arcs are only read in the XY plane (G17); G18/G19 arcs are not supported")
        if "P" in w:
            self.fail(lineno, text, "arcs with P (full turns) are not supported")
        if "F" in w:
            self.feed = w["F"]
        x0, y0, z0 = self.pos
        end = self.target(w)
        de = self.delta_e(w)
        dx, dy = end[0] - x0, end[1] - y0
        if "R" in w:
            if "I" in w or "J" in w:
                self.fail(lineno, text, "an arc takes either R or I/J, not both")
            r = w["R"]
            chord = math.hypot(dx, dy)
            if chord == 0 or abs(r) < chord / 2 * (1 - ARC_RADIUS_REL_EPS):
                self.fail(lineno, text, f"arc radius |R| = {abs(r)} mm cannot join points {chord:.6g} mm apart")
            off = math.sqrt(max(r * r - chord * chord / 4, 0.0)) / chord
            # Centre on the left of the chord for a short counter-clockwise arc (R > 0).
            side = (1.0 if not clockwise else -1.0) * (1.0 if r > 0 else -1.0)
            cx, cy = x0 + dx / 2 - side * off * dy, y0 + dy / 2 + side * off * dx
        elif "I" in w or "J" in w:
            cx, cy = x0 + w.get("I", 0.0), y0 + w.get("J", 0.0)
        else:
            self.fail(lineno, text, "an arc needs a centre (I, J) or a radius (R)")
        radius = math.hypot(x0 - cx, y0 - cy)
        if not (math.isfinite(cx) and math.isfinite(cy) and math.isfinite(radius)):
            self.fail(lineno, text, "the arc's centre or radius is beyond the range of floating point")
        if radius == 0:
            self.fail(lineno, text, "arc centre coincides with its start")
        a0 = math.atan2(y0 - cy, x0 - cx)
        a1 = math.atan2(end[1] - cy, end[0] - cx)
        sweep = a1 - a0
        if clockwise:
            sweep = sweep - 2 * math.pi if sweep >= -ARC_SWEEP_EPS_RAD else sweep
        else:
            sweep = sweep + 2 * math.pi if sweep <= ARC_SWEEP_EPS_RAD else sweep
        step = 2 * math.acos(max(1 - ARC_CHORD_TOL_MM / radius, -1.0)) if radius > ARC_CHORD_TOL_MM else math.pi
        if step == 0.0:  # 1 - tol / radius rounds to 1: the half-angle from its sine instead
            step = 4 * math.asin(math.sqrt(ARC_CHORD_TOL_MM / (2 * radius)))
        n = max(1, math.ceil(abs(sweep) / step))  # at most ~12,000: radii are bounded (POSITION_MM)
        for k in range(1, n + 1):
            t = k / n
            if k == n:
                point = end
            else:
                a = a0 + sweep * t
                point = [cx + radius * math.cos(a), cy + radius * math.sin(a), z0 + (end[2] - z0) * t]
            self.emit(lineno, point, de / n)

    def home(self, w):
        axes = [a for a in "XYZ" if a in w] or ["X", "Y", "Z"]
        end = list(self.pos)
        for axis in axes:
            k = "XYZ".index(axis)
            end[k] = 0.0
            self.shift[k] = 0.0
        return end

    def set_position(self, w):
        axes = [a for a in "XYZE" if a in w]
        if not axes:
            w = {"X": 0.0, "Y": 0.0, "Z": 0.0, "E": 0.0}
            axes = list("XYZE")
        for axis in axes:
            if axis == "E":
                self.e_logical = w["E"]
            else:
                k = "XYZ".index(axis)
                self.shift[k] = self.pos[k] - w[axis]

    def line(self, lineno, text):
        self.line_text = text
        plain = _PLAIN_MOVE.fullmatch(text)
        if plain is not None:
            w = {}  # a repeated word: the last counts, as on the general path
            for letter, value in _PLAIN_WORD.findall(plain.group(2)):
                v = float(value)
                lo, hi = _PLAIN_BOUNDS[letter]
                if not lo <= v <= hi:  # refused below
                    break
                w[letter] = v
            else:
                if plain.group(3) is not None:
                    self.comment(plain.group(3), lineno, text)
                self.linear(lineno, w)
                return
        code, sep, tail = text.partition(";")
        if sep:
            self.comment(tail, lineno, text)
        if "(" in code:
            code = _strip_parens(code)
        code = code.strip()
        if not code:
            return
        if "*" in code:
            body, _, check = code.rpartition("*")
            try:
                expected = int(check)
            except ValueError:
                self.fail(lineno, text, f"checksum *{check} is not a number")
            got = 0
            for byte in body.encode("ascii", "replace"):
                got ^= byte
            if got != expected:
                self.fail(lineno, text, f"checksum mismatch: the line's bytes give {got}, it says *{expected}")
            code = body
        command = _COMMAND.match(code)
        self.words_text = code[command.end():] if command else ""
        code = code.upper().replace(" ", "").replace("\t", "")
        if code.startswith("N"):
            m = re.match(r"N[0-9]+", code)
            if not m:
                self.fail(lineno, text, "line number N has no digits")
            code = code[m.end():]
            if not code:
                return
        m = _WORD.match(code)
        if m is None:
            self.fail(lineno, text, "a command must start with a letter (G, M, T, ...)")
        letter, number = m.group(1), m.group(2)
        if letter not in "GM":
            return
        try:
            num = float(number)
        except ValueError:
            return
        rest = code[m.end():]
        if letter == "G":
            if num in (0.0, 1.0):
                self.linear(lineno, self.words(lineno, text, rest))
            elif num in (2.0, 3.0):
                self.arc(lineno, text, self.words(lineno, text, rest), clockwise=num == 2.0)
            elif num == 28.0:
                end = self.home(self.words(lineno, text, rest, bare_ok=True))
                if end != self.pos:
                    self.emit(lineno, end, 0.0)
            elif num == 92.0:
                self.set_position(self.words(lineno, text, rest))
            elif num in (90.0, 91.0):
                self.abs_xyz = num == 90.0
                self.abs_e = self.abs_xyz if self.e_mode_set is None else self.e_mode_set
            elif num == 20.0:
                self.fail(lineno, text, "G20 (inch units) is not supported; export the G-code in millimetres (G21)")
            elif num == 17.0:
                self.xy_plane = True
            elif num in (18.0, 19.0):
                self.xy_plane = False
        elif letter == "M":
            if num in (82.0, 83.0):
                self.abs_e = self.e_mode_set = num == 82.0
            elif num == 200.0:
                w = self.words(lineno, text, rest)
                if w.get("D", 0.0) > 0:
                    self.fail(lineno, text, "volumetric extrusion (M200 D>0) is not supported; use E in mm of filament")

    def moves(self, lines_read) -> Moves:
        rows = np.frombuffer(self.rows, dtype=np.float64).reshape(-1, 12)
        names = tuple(sorted(self.feature_index, key=self.feature_index.get))
        return Moves(
            start_mm=np.ascontiguousarray(rows[:, 0:3]),
            end_mm=np.ascontiguousarray(rows[:, 3:6]),
            e_mm=rows[:, 6].copy(),
            deposit_mm=rows[:, 7].copy(),
            feed_mm_min=rows[:, 8].copy(),
            line=rows[:, 9].astype(np.int64),
            width_mm=rows[:, 10].copy(),
            feature=rows[:, 11].astype(np.int16),
            feature_names=names,
            source=self.source,
            lines_read=lines_read,
        )


def parse_gcode(text: str, *, source: str = "<string>", progress: bool = False) -> Moves:
    """Read G-code text into :class:`Moves`.

    Parameters
    ----------
    text : str
        The G-code.
    source : str
        Name used in error messages and kept on the result.
    progress : bool
        Show a tqdm bar on stderr while reading.

    Raises
    ------
    GCodeError
        For refused or unreadable lines; the message names the line (see the module docstring).
    """
    lines = text.splitlines()
    reader = _Reader(source)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(lines), desc="reading G-code", unit="line", unit_scale=True, leave=False)
    for lineno, raw in enumerate(lines, start=1):
        reader.line(lineno, raw)
        if bar is not None and lineno % 65536 == 0:
            bar.update(65536)
    if bar is not None:
        bar.close()
    return reader.moves(len(lines))


def read_gcode(path, *, progress: bool = False) -> Moves:
    """Read a G-code file (UTF-8 or ASCII) into :class:`Moves`; GCodeError if it cannot be read."""
    path = os.fspath(path)
    raw = read_input(path, "G-code file", GCodeError)
    if b"\x00" in raw[:65536]:
        raise GCodeError(f"{path} is not a text G-code file (binary G-code is not supported)")
    return parse_gcode(raw.decode("utf-8", errors="replace"), source=path, progress=progress)
