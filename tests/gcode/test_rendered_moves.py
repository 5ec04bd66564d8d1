"""The writer's moves (Rendered.moves, which slice's self-check simulates) are the file's, as the reader reads it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _toolpaths import stored_toolpath

from nozzlepath.gcode.printer import builtin_names, builtin_printer
from nozzlepath.gcode.read import parse_gcode
from nozzlepath.gcode.write import render_gcode
from nozzlepath.paths.toolpath import MachineParams

M = MachineParams(offset_mm=(100, 100))
FIELDS = ("start_mm", "end_mm", "e_mm", "deposit_mm", "feed_mm_min", "line", "width_mm", "feature")


def _same_moves(a, b):
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    assert (a.feature_names, a.source, a.lines_read) == (b.feature_names, b.source, b.lines_read)


@pytest.mark.parametrize("name", builtin_names())
@pytest.mark.parametrize("pattern", ["oneway", "zigzag"])
def test_rendered_moves_are_the_files_moves_on_every_printer(name, pattern):
    printer = builtin_printer(name)
    r = render_gcode(stored_toolpath(pattern, width_mm=0.45, height_mm=0.3), M, printer)
    assert r.moves is not None and len(r.moves) > 0
    if printer.supports_m73:  # lines were added after the time model read the file: the moves' lines follow them
        assert "M73" in r.text
    _same_moves(r.moves, parse_gcode(r.text))


def test_relative_e_and_retractions_keep_the_files_moves():
    printer = builtin_printer("ender3")
    m = dataclasses.replace(M, relative_e=True, retract_mm=1.0, retract_min_travel_mm=0.0)
    r = render_gcode(stored_toolpath("zigzag"), m, printer)
    assert (r.moves.e_mm < 0).any()
    _same_moves(r.moves, parse_gcode(r.text))


def test_a_profile_line_the_reader_splits_leaves_the_moves_to_the_caller():
    # A form feed splits a line for str.splitlines (the reader) but not for the writer's own line list.
    printer = dataclasses.replace(builtin_printer("ender3"), name="ender3\x0cmod")
    r = render_gcode(stored_toolpath("oneway"), M, printer)
    assert r.moves is None
    assert len(parse_gcode(r.text)) > 0


def test_a_bare_file_has_no_moves():
    assert render_gcode(stored_toolpath("oneway"), M, None).moves is None
