"""Toolheads in TOML (nozzlepath.cspace.toolhead): the built-in printers' heads, round trips, bad files, and the
head named in every report."""

import json
import re
import subprocess
import sys
from importlib import resources

import numpy as np
import pytest

from nozzlepath.cspace.toolhead import head_dict, load_toolhead, toolhead_from_mapping
from nozzlepath.errors import NozzleError
from nozzlepath.gcode.printer import builtin_names, builtin_printer

SOURCES = ("vendor", "CAD", "measured", "estimate", "Cura", "PrusaSlicer", "Prusa")


def run(*args):
    return subprocess.run([sys.executable, "-m", "nozzlepath", *map(str, args)], capture_output=True, text=True)


def test_every_builtin_printer_has_its_head_with_every_part():
    assert {"ender3", "mk3s", "generic-marlin", "generic-klipper", "mk4", "voron"} <= set(builtin_names())
    for name in builtin_names():
        head = builtin_printer(name).toolhead
        assert head is not None and head.name, name
        kinds = [p.kind for p in head.parts]
        assert head.tip_diameter_mm > 0 and head.half_angle_deg > 0, name  # a real tip face and cone
        assert {"box", "slab"} <= set(kinds) and ("hex" in kinds or "cylinder" in kinds), (name, kinds)
        names = " ".join(p.name for p in head.parts)
        assert "heater block" in names and re.search("duct|shroud|outlet", names), (name, names)
    mk3s = {p.name: p for p in builtin_printer("mk3s").toolhead.parts}
    probe = mk3s["P.I.N.D.A. probe"]
    assert probe.kind == "cylinder" and probe.offset_mm == (23.0, 5.0) and probe.size_mm == 8.0
    assert "silicone sock" in mk3s and "print fan shroud" in mk3s
    ender = {p.kind: p for p in builtin_printer("ender3").toolhead.parts}
    assert ender["slab"].height_mm == 30.0 and ender["slab"].axis == "x"  # Cura's gantry height


@pytest.mark.parametrize("name", ["ender3", "mk3s", "generic-marlin", "generic-klipper", "mk4", "voron"])
def test_every_head_number_says_where_it_comes_from(name):
    text = resources.files("nozzlepath.gcode").joinpath("profiles", f"{name}.toml").read_text("utf-8")
    head = text[text.index("[toolhead]"):]
    numbered = [line for line in head.splitlines() if re.match(r"\s*\w+\s*=\s*[\[\d.-]", line)]
    assert len(numbered) >= 10
    for line in numbered:
        assert "#" in line and any(s in line.split("#", 1)[1] for s in SOURCES), line


@pytest.mark.parametrize("name", sorted(builtin_names()))
def test_head_dict_reads_back_as_the_same_head(name):
    head = builtin_printer(name).toolhead
    d = head_dict(head)
    table = {"name": d["name"], "aperture": head.aperture_mm, "filament_diameter": head.filament_diameter_mm,
             "part": d["parts"]}
    assert toolhead_from_mapping(table, "test") == head


HEAD = """
[toolhead]
name = "test head"
[[toolhead.part]]
kind = "tip"
size = 0.8
[[toolhead.part]]
kind = "cone"
half_angle = 40
height = 1.5
[[toolhead.part]]
kind = "box"
name = "heater block"
size = [16, 20]
offset = [4, 0]
height = 4.5
"""


def test_a_head_file_loads(tmp_path):
    path = tmp_path / "head.toml"
    path.write_text(HEAD)
    head = load_toolhead(path)
    assert head.name == "test head" and head.tip_diameter_mm == 0.8 and head.cone_height_mm == 1.5
    (block,) = head.parts
    assert block.rect_mm() == (-4.0, 12.0, -10.0, 10.0) and block.height_mm == 4.5


@pytest.mark.parametrize("change, text", [
    (("height = 4.5", "hieght = 4.5"), "toolhead.part[2] (heater block): unknown key(s) 'hieght'"),
    (("height = 4.5", "height = -1"), "heater block: height"),
    (('kind = "box"', 'kind = "sphere"'), "toolhead.part[2] (heater block): kind must be one of"),
    (("size = [16, 20]", "size = 16"), "a box's size must be two numbers"),
    (("half_angle = 40\n", ""), "a cone needs half_angle"),
    (('kind = "cone"\nhalf_angle = 40\nheight = 1.5', 'kind = "tip"\nsize = 0.5'),
     "a head has one tip, this is the second"),
    (('name = "test head"\n', ""), "needs a name"),
    (("[[toolhead.part]]\nkind = \"cone\"\nhalf_angle = 40\nheight = 1.5\n", ""), "the head has no cone"),
    (("toolhead", "head"), "has no [toolhead] table"),
    (('size = [16, 20]', 'size = [16, 20]\naxis = "x"'), "unknown key(s) 'axis'"),
    (("half_angle = 40", "half_angle = 95"), "half_angle"),
    (("[toolhead]", "[toolhead\n"), "cannot read toolhead file"),
])
def test_bad_head_files_are_refused_naming_the_file_and_key(tmp_path, change, text):
    path = tmp_path / "bad.toml"
    path.write_text(HEAD.replace(*change))
    with pytest.raises(NozzleError) as exc:
        load_toolhead(path)
    assert text in str(exc.value) and "bad.toml" in str(exc.value)
    out = tmp_path / "nl.npy"
    z = tmp_path / "z.npy"
    np.save(z, np.zeros((5, 5)))
    r = run("ito", z, "-o", out, "--toolhead", path)
    assert r.returncode == 2 and "--toolhead" in r.stderr and "bad.toml" in r.stderr and not out.exists()


def test_bad_toolhead_flags_exit_2(tmp_path):
    z = tmp_path / "z.npy"
    np.save(z, np.zeros((5, 5)))
    for args, text in ((("--toolhead", "nope"), "'nope' is no built-in printer"),
                       (("--toolhead", "printer", "--printer", "none"), "--printer none"),
                       (("--toolhead", "mk3s", "--nozzle", tmp_path / "n.toml"), "not both"),
                       (("--toolhead", tmp_path / "missing.toml"), "missing.toml")):
        r = run("check", z, *args)
        assert r.returncode == 2 and text in r.stderr, r.stderr
    r = run("ito", z, "-o", tmp_path / "i.npy", "--toolhead", "printer")  # ito takes no --printer
    assert r.returncode == 2 and "this verb does not take" in r.stderr and not (tmp_path / "i.npy").exists()
    r = run("plan", z, "-o", tmp_path / "a.gcode", "--toolhead", "printer", "--printer", "none")
    assert r.returncode == 2 and "--printer none" in r.stderr and not (tmp_path / "a.gcode").exists()


def test_reports_name_the_head_and_its_parts(tmp_path):
    z = tmp_path / "z.npy"
    y, x = np.mgrid[0:41, 0:41] * 0.25
    np.save(z, 1.0 + 0.02 * x)
    rep = tmp_path / "c.json"
    assert run("check", z, "--spacing", 0.25, "--toolhead", "mk3s", "--json", rep).returncode in (0, 3)
    head = json.loads(rep.read_text())["toolhead"]
    assert head["name"] == builtin_printer("mk3s").toolhead.name
    assert "P.I.N.D.A. probe" in [p["name"] for p in head["parts"]]
    assert run("check", z, "--spacing", 0.25, "--json", rep).returncode == 0
    head = json.loads(rep.read_text())["toolhead"]
    assert head == {"name": "nozzle", "parts": [{"name": "tip face", "kind": "tip", "size": 0.0},
                                                {"name": "cone", "kind": "cone", "half_angle": 40.0, "height": 2.0}]}
    out, rep = tmp_path / "p.gcode", tmp_path / "p.json"
    r = run("plan", z, "--spacing", 0.25, "-o", out, "--json", rep, "--toolhead", "printer", "--printer", "ender3",
            "--tip-diameter", "0", "--quiet")
    assert r.returncode == 0, r.stderr
    head = json.loads(rep.read_text())["toolhead"]
    assert head["name"] == builtin_printer("ender3").toolhead.name and head["parts"][0]["size"] == 0.0
