"""The placement comment: where a G-code file put the design's grid, written by the writer, read by ``simulate``.

The writer's header holds one line ``; nozzlepath placement: offset_mm=X,Y z_offset_mm=Z`` (mm): the G-code X,Y of
grid node (0, 0) and the G-code Z of design height 0, as :class:`~nozzlepath.paths.toolpath.MachineParams` had
them (a printer profile centres the part on its bed, so X,Y are rarely 0,0). ``nozzlepath simulate`` reads it when
``--offset`` / ``--z-offset`` are not given, so a file lines up with the surface it was sliced from.
"""

from __future__ import annotations

import re

from ..errors import GCodeError

PREFIX = "; nozzlepath placement:"
#: Lines of a file's start searched for the comment (the writer puts it on line 2).
HEADER_LINES = 50
_DECIMALS = 6
_NUM = r"([+-]?[0-9]+(?:\.[0-9]+)?)"
_LINE = re.compile(rf"; nozzlepath placement: offset_mm={_NUM},{_NUM} z_offset_mm={_NUM}\s*")


def placement_comment(offset_mm: tuple[float, float], z_offset_mm: float) -> str:
    """The header line for ``offset_mm`` (X, Y, mm) and ``z_offset_mm`` (mm), to 1e-6 mm."""
    x, y = (f"{float(v):.{_DECIMALS}f}" for v in offset_mm)
    return f"{PREFIX} offset_mm={x},{y} z_offset_mm={float(z_offset_mm):.{_DECIMALS}f}"


def read_placement(lines, *, source: str = "<string>") -> tuple[tuple[float, float], float] | None:
    """``((x, y), z)`` mm from the first placement comment among ``lines`` (an iterable of str), None without one.

    Only the first :data:`HEADER_LINES` lines are read. A line that starts with :data:`PREFIX` but does not hold
    three plain decimal numbers is refused (:class:`~nozzlepath.errors.GCodeError` naming ``source`` and the line).
    """
    for number, line in enumerate(lines, start=1):
        if number > HEADER_LINES:
            return None
        if not line.startswith(PREFIX):
            continue
        m = _LINE.fullmatch(line.rstrip("\r\n"))
        if m is None:
            raise GCodeError(f"{source}: line {number}: unreadable placement comment {line.strip()[:120]!r} "
                             "(expected '; nozzlepath placement: offset_mm=X,Y z_offset_mm=Z')")
        x, y, z = (float(v) for v in m.groups())
        return (x, y), z
    return None


def read_file_placement(path) -> tuple[tuple[float, float], float] | None:
    """:func:`read_placement` of the file at ``path`` (its first lines only; undecodable bytes replaced)."""
    with open(path, encoding="utf-8", errors="replace") as f:
        return read_placement(f, source=str(path))
