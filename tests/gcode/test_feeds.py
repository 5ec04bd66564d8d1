"""Feeds per feature: the profile keys and their fallback, the writer printing each run at its feature's feed, the
printer's speed and hotend flow bounding them, and ``slice`` printing the profile's feeds unless --feed is given."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
from _toolpaths import stored_toolpath

from nozzlepath.cli.printer_args import SHELL_FEATURES, profile_feeds
from nozzlepath.errors import ParameterError
from nozzlepath.gcode.printer import FEED_KEYS, builtin_names, builtin_printer, load_printer
from nozzlepath.gcode.read import parse_gcode
from nozzlepath.gcode.write import FEATURE_TYPES, gcode_text
from nozzlepath.paths.part.slice_params import SliceParams, Staircase
from nozzlepath.paths.toolpath import MachineParams


def test_every_feature_of_the_writer_has_a_feed_key():
    keyed = {f for features in FEED_KEYS.values() for f in features}
    assert keyed == set(FEATURE_TYPES)


def test_a_feature_without_a_key_prints_at_the_print_feed():
    p = dataclasses.replace(builtin_printer("generic-marlin"), print_feed_mm_min=1500.0, infill_feed_mm_min=4000.0)
    assert p.feature_feed_mm_min("infill") == 4000.0
    assert p.feature_feed_mm_min("top_skin") == 1500.0 and p.feature_feed_mm_min("no such feature") == 1500.0


def test_the_ender3_and_mk3s_profiles_give_prusaslicers_feeds():
    e, m = builtin_printer("ender3"), builtin_printer("mk3s")
    assert (e.perimeter_feed_mm_min, e.infill_feed_mm_min, e.solid_infill_feed_mm_min, e.top_shell_feed_mm_min) == (
        2400.0, 3000.0, 2400.0, 1800.0)
    assert (m.perimeter_feed_mm_min, m.infill_feed_mm_min, m.solid_infill_feed_mm_min, m.top_shell_feed_mm_min) == (
        2700.0, 4800.0, 4800.0, 2400.0)
    assert e.max_flow_mm3_s == 11.0 and m.max_flow_mm3_s == 11.0
    for name in builtin_names():  # every feed a profile gives is within its XY speed limit
        p = builtin_printer(name)
        lim = 60.0 * min(p.limits.max_velocity_mm_s, *p.limits.max_feed_mm_s[:2])
        assert all(p.feature_feed_mm_min(f) <= lim for fs in FEED_KEYS.values() for f in fs)


@pytest.mark.parametrize("key, value, word", [("infill_feed_mm_min", 0.0, "infill_feed_mm_min"),
                                              ("top_shell_feed_mm_min", float("nan"), "top_shell_feed_mm_min"),
                                              ("max_flow_mm3_s", -1.0, "max_flow_mm3_s"),
                                              ("max_flow_mm3_s", 0.0, "max_flow_mm3_s")])
def test_bad_feeds_and_flows_are_refused_naming_the_key(key, value, word):
    with pytest.raises(ParameterError, match=word):
        dataclasses.replace(builtin_printer("ender3"), **{key: value})


def test_a_profile_file_takes_the_keys_and_names_a_bad_one(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('name="x"\nflavour="klipper"\nbed_size_mm=[200,200]\nshell_feed_mm_min = 900\n'
                    'max_flow_mm3_s = 8\n')
    p = load_printer(path)
    assert p.feature_feed_mm_min("skin") == 900.0 and p.max_flow_mm3_s == 8.0
    path.write_text('name="x"\nflavour="klipper"\nbed_size_mm=[200,200]\nshell_feed_mm_min = -5\n')
    with pytest.raises(ParameterError, match=r"p\.toml: .*shell_feed_mm_min"):
        load_printer(path)


@pytest.mark.parametrize("pairs, word", [(3, "pairs"), ((("infill",),), "pairs"), (((3, 1200.0),), "names"),
                                         ((("infill", -1.0),), "infill")])
def test_machine_refuses_bad_feature_feeds(pairs, word):
    with pytest.raises(ParameterError, match=word):
        MachineParams(feature_feeds_mm_min=pairs)


def test_profile_feeds_are_bounded_by_the_speed_limit_and_the_hotend_flow():
    p = dataclasses.replace(builtin_printer("ender3"), infill_feed_mm_min=60000.0, max_flow_mm3_s=2.0)
    params = SliceParams(stair=Staircase(layer_mm=0.2, first_layer_mm=0.3, skin_mm=0.1, max_bead_mm=0.25))
    feeds = dict(profile_feeds(MachineParams(), p, params).feature_feeds_mm_min)
    w = params.layers.width_mm
    for f, feed in feeds.items():
        height = 0.25 if f in SHELL_FEATURES else 0.3  # the lowest shell's thickest bead; the first layer
        assert feed == pytest.approx(min(p.feature_feed_mm_min(f), 60.0 * 2.0 / (w * height)))
    no_flow = dataclasses.replace(p, max_flow_mm3_s=None)
    assert dict(profile_feeds(MachineParams(), no_flow, params).feature_feeds_mm_min)["infill"] == 60.0 * 500.0


def test_the_writer_prints_each_run_at_its_features_feed():
    tp = stored_toolpath("oneway")
    features = ["infill" if k % 2 else "top_skin" for k in range(len(tp.passes))]
    tp = dataclasses.replace(tp, passes=tuple(dataclasses.replace(p, feature=f)
                                              for p, f in zip(tp.passes, features, strict=True)))
    m = MachineParams(feed_mm_min=1000.0, feature_feeds_mm_min=(("infill", 3000.0), ("top_skin", 1800.0)))
    moves = parse_gcode(gcode_text(tp, m))
    extruding = moves.deposit_mm > 0
    assert set(np.unique(moves.feed_mm_min[extruding])) == {1800.0, 3000.0}
    # without feature feeds every run prints at the one feed, byte for byte as before
    plain = gcode_text(tp, MachineParams(feed_mm_min=1000.0))
    assert gcode_text(tp, MachineParams(feed_mm_min=1000.0, feature_feeds_mm_min=(("perimeter", 1000.0),))) == plain


def _slice(tmp_path, *args):
    g, j = tmp_path / "b.gcode", tmp_path / "b.json"
    r = subprocess.run([sys.executable, "-m", "nozzlepath", "slice", "tests/data/bump.npy", "-o", str(g), "--json",
                        str(j), "--quiet", *args], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return g.read_text(), json.loads(j.read_text())


def _feeds_by_type(text):
    """{;TYPE name: set of the feeds of its extruding moves (the modal F)}."""
    out, kind, last_f = {}, None, None
    for line in text.splitlines():
        if line.startswith(";TYPE:"):
            kind = line[6:]
        elif line.startswith("G1") and " F" in line:
            last_f = float(line.split(" F")[1].split()[0])
        if line.startswith("G1") and " E" in line and " X" in line and kind:
            out.setdefault(kind, set()).add(last_f)
    return out


def test_slice_prints_the_profiles_feeds_unless_feed_is_given(tmp_path):
    text, rep = _slice(tmp_path, "--printer", "ender3")
    assert rep["feeds_mm_min"]["infill"] == 3000.0 and rep["feeds_mm_min"]["top_skin"] == 1800.0
    by_type = _feeds_by_type(text)
    assert by_type["Internal infill"] == {3000.0}  # planar moves: the profile's feed, no axis lowers it
    assert by_type["Perimeter"] == {2400.0}
    # the body's solid layers at 2400; the inner shells (also "Solid infill") at 2400 or lower where Z limits them
    assert 2400.0 in by_type["Solid infill"] and max(by_type["Solid infill"]) == 2400.0
    assert max(by_type["Top solid infill"]) <= 1800.0
    text, rep = _slice(tmp_path, "--printer", "ender3", "--feed", "1500")
    assert rep["feeds_mm_min"] == {}
    assert all(f <= 1500.0 for fs in _feeds_by_type(text).values() for f in fs)
    assert _feeds_by_type(text)["Internal infill"] == {1500.0}
