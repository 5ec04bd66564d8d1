"""What viewers and hosts read: ;TYPE:, ;WIDTH:, ;HEIGHT:, layer changes, object labels, M73 and the time comment."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from _toolpaths import DATA, stored_toolpath

from nozzlepath.errors import GCodeError
from nozzlepath.gcode.motion import estimate_gcode, format_dhms
from nozzlepath.gcode.printer import builtin_printer
from nozzlepath.gcode.read import parse_gcode
from nozzlepath.gcode.write import FEATURE_TYPES, render_gcode
from nozzlepath.paths.toolpath import MachineParams, Pass
from nozzlepath.sim.simulate import SimulationParams, simulate
from nozzlepath.surface.zmap import load_zmap

M = MachineParams(offset_mm=(100, 100))


def _layered(tp):
    """The stored passes re-typed as a sliced part: two planar layers (two features each), then two shells."""
    n = len(tp.passes)
    plan_ = [(0, 0, "external_perimeter"), (0, 0, "infill"), (1, 0, "perimeter"), (1, 0, "solid_infill"),
             (-1, 1, "skin_perimeter"), (-1, 1, "skin"), (-1, 2, "top_skin")]
    passes = []
    for k, p in enumerate(tp.passes):
        layer, shell, feature = plan_[min(k * len(plan_) // n, len(plan_) - 1)]
        nseg = len(p.points) - 1
        height = 0.2 if shell == 0 else np.linspace(0.1, 0.3, nseg)
        passes.append(dataclasses.replace(p, feature=feature, layer=layer, shell=shell, width_mm=0.45,
                                          height_mm=height))
    return dataclasses.replace(tp, passes=tuple(passes))


def _blocks(text):
    lines = text.splitlines()
    return [lines[k + 1] for k, ln in enumerate(lines) if ln == ";LAYER_CHANGE"]


def test_plan_passes_are_the_top_shell_with_prusaslicer_types_width_and_height():
    tp = stored_toolpath("oneway", width_mm=0.45, height_mm=0.33)
    text = render_gcode(tp, M, builtin_printer("generic-marlin")).text
    assert len(_blocks(text)) == 1  # one shell: one layer change, not one per Z change
    types = re.findall(r"^;TYPE:(.*)$", text, re.M)
    assert types == ["Custom", "External perimeter", "Top solid infill", "Custom"]
    assert re.findall(r"^;WIDTH:(.*)$", text, re.M) == ["0.450"]
    assert re.findall(r"^;HEIGHT:(.*)$", text, re.M) == ["0.330"]
    z = float(_blocks(text)[0][3:])
    moves = parse_gcode(text)
    assert z == pytest.approx(moves.end_mm[moves.extruding, 2].max(), abs=1e-9)  # the shell's top


def test_layer_change_once_per_planar_layer_and_per_shell_and_heights_per_segment():
    text = render_gcode(_layered(stored_toolpath("oneway")), M, builtin_printer("generic-marlin")).text
    assert len(_blocks(text)) == 4  # layers 0, 1, shells 1, 2
    types = re.findall(r"^;TYPE:(.*)$", text, re.M)[1:-1]
    assert types == ["External perimeter", "Internal infill", "Perimeter", "Solid infill", "External perimeter",
                     "Solid infill", "Top solid infill"]
    assert set(types) <= set(FEATURE_TYPES.values())
    moves = parse_gcode(text)
    heights = [float(h) for h in re.findall(r"^;HEIGHT:(.*)$", text, re.M)]
    assert min(heights) == pytest.approx(0.1, abs=0.02) and max(heights) == pytest.approx(0.3, abs=0.02)
    assert moves.extruding.sum() > 0
    fan = [k for k, ln in enumerate(text.splitlines()) if ln.startswith("M106")]
    layer1 = text.splitlines().index(";LAYER_CHANGE", text.splitlines().index(";LAYER_CHANGE") + 1)
    assert len(fan) == 1 and fan[0] > layer1  # the fan comes on after the first layer


def test_bad_typed_fields_are_refused():
    tp = stored_toolpath("oneway")
    bad = dataclasses.replace(tp, passes=(dataclasses.replace(tp.passes[0], feature="gluing"),) + tp.passes[1:])
    with pytest.raises(GCodeError, match="feature"):
        render_gcode(bad, M, builtin_printer("ender3"))
    p = tp.passes[0]
    wrong = Pass(p.points, p.e, p.v_mm, p.line_index, p.kind, height_mm=np.ones(2))
    with pytest.raises(GCodeError, match="height_mm"):
        render_gcode(dataclasses.replace(tp, passes=(wrong,) + tp.passes[1:]), M, builtin_printer("ender3"))


@pytest.mark.parametrize("name, define, start, end", [
    ("generic-klipper", "EXCLUDE_OBJECT_DEFINE NAME=part CENTER=", "EXCLUDE_OBJECT_START NAME=part",
     "EXCLUDE_OBJECT_END NAME=part"),
    ("ender3", "M486 T1", "M486 S0", "M486 S-1"),
])
def test_object_labels_in_the_flavour_of_the_host(name, define, start, end):
    lines = render_gcode(stored_toolpath("oneway"), M, builtin_printer(name)).text.splitlines()
    k = [next(i for i, ln in enumerate(lines) if ln.startswith(w)) for w in (define, start, end)]
    first_extrusion = next(i for i, ln in enumerate(lines) if ln.startswith("G1 X") and " E" in ln and i > k[1])
    home = lines.index("G28 ; home all axes")
    assert k[0] < home < k[1] < first_extrusion < k[2]
    if name == "generic-klipper":
        poly = re.search(r"POLYGON=\[(.*)\]", lines[k[0]]).group(1)
        assert poly.count("[") == 4


def test_estimated_time_comment_and_m73_progress_follow_the_motion_model():
    p = builtin_printer("ender3")
    r = render_gcode(stored_toolpath("zigzag", width_mm=0.45, height_mm=0.3), M, p)
    text = r.text
    assert f"; estimated printing time (normal mode) = {format_dhms(r.est_print_time_s)}" in text.splitlines()[:4]
    assert estimate_gcode(text, p.limits).total_s == pytest.approx(r.est_print_time_s, rel=1e-12)
    progress = [(int(a), int(b)) for a, b in re.findall(r"^M73 P(\d+) R(\d+)$", text, re.M)]
    assert len(progress) > 2 and progress[-1] == (100, 0)
    assert all(a[0] <= b[0] and a[1] >= b[1] for a, b in zip(progress[:-1], progress[1:], strict=True))
    assert progress[0][1] == round(r.est_print_time_s / 60) or progress[0][0] > 0
    assert "M73" not in render_gcode(stored_toolpath("zigzag"), M, builtin_printer("generic-marlin").__class__(
        **{**builtin_printer("generic-marlin").__dict__, "flavour": "reprapfirmware"})).text


def test_the_simulator_reads_the_widths_the_writer_writes(tmp_path):
    tp = stored_toolpath("oneway", width_mm=0.45, height_mm=0.33)
    zmap = load_zmap(DATA.parent.parent / "data" / "bump.npy")
    text = render_gcode(tp, M, builtin_printer("generic-marlin")).text
    moves = parse_gcode(text)
    params = SimulationParams(offset_mm=(100.0, 100.0))
    result = simulate(moves, zmap, params)
    on_part = moves.extruding & (moves.start_mm[:, 0] >= 100)
    assert np.all(moves.width_mm[on_part] == 0.45)  # every move of the part carries its ;WIDTH:
    assert result.report["bead"]["width_mm"] == pytest.approx(0.45)
