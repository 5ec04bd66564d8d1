"""simulate finds where plan and slice put the part (the G-code's placement comment); a mismatch exits 5.

A printer profile centres the part on its bed, so a file's grid node (0, 0) lies far from G-code 0,0: without
the comment, ``simulate FILE --surface SURFACE`` left 98.9 % of a perfect slice uncovered and exited 0.
"""

import json
import os

import numpy as np

from nozzlepath.cli import main
from nozzlepath.cli.common import EXIT_MISMATCH
from nozzlepath.gcode.placement import read_file_placement

DATA = os.path.join(os.path.dirname(__file__), "..", "data")


def _planned(tmp_path, *extra):
    surface = tmp_path / "bump.npy"
    np.save(surface, np.load(os.path.join(DATA, "bump.npy")))
    g = tmp_path / "bump.gcode"
    assert main(["plan", str(surface), "-o", str(g), "--quiet", "--printer", "ender3", *extra]) == 0
    return surface, g


def _simulated(surface, g, tmp_path, *extra):
    r = tmp_path / "r.json"
    code = main(["simulate", str(g), "--surface", str(surface), "--json", str(r), "--quiet", *extra])
    return code, json.loads(r.read_text())


def test_simulate_reads_the_placement_a_printer_profile_chose(tmp_path, capsys):
    surface, g = _planned(tmp_path, "--z-offset", "0.3")
    (x, y), z = read_file_placement(g)
    assert x > 50 and y > 50 and z == 0.3  # centred on the Ender 3's bed, not at 0,0
    code, report = _simulated(surface, g, tmp_path)
    out, err = capsys.readouterr()
    assert code == 0 and "warning" not in err
    assert report["placement"] == {"offset_mm": [x, y], "z_offset_mm": 0.3, "offset_from": "G-code header",
                                   "z_offset_from": "G-code header"}
    assert report["part"]["uncovered_share"] < 0.1
    assert f"placement: offset {x:g},{y:g} mm (G-code header), z-offset 0.3 mm (G-code header)" in out


def test_an_explicit_flag_wins_and_a_mismatch_is_said_and_exits_5(tmp_path, capsys):
    surface, g = _planned(tmp_path)
    code, report = _simulated(surface, g, tmp_path, "--offset", "0,0")
    err = capsys.readouterr().err
    assert code == EXIT_MISMATCH == 5
    assert report["placement"]["offset_from"] == "--offset" and report["placement"]["z_offset_from"] == "G-code header"
    assert report["part"]["uncovered_share"] > 0.5
    assert "of the part is left uncovered and" in err and "do not line up (offset 0,0 from --offset" in err
    assert err.count("\n") == 1


def test_a_file_without_the_comment_is_placed_at_0_0(tmp_path, capsys):
    surface, g = _planned(tmp_path)
    text = g.read_text().splitlines(keepends=True)
    bare = tmp_path / "other_slicer.gcode"
    bare.write_text("".join(line for line in text if not line.startswith("; nozzlepath placement:")))
    code, report = _simulated(surface, bare, tmp_path)
    assert code == EXIT_MISMATCH  # the part lies where the printer put it, far from 0,0
    assert report["placement"]["offset_from"] == "default" and report["placement"]["offset_mm"] == [0.0, 0.0]


def test_a_placement_comment_out_of_range_is_refused_naming_the_file(tmp_path, capsys):
    surface, g = _planned(tmp_path)
    text = g.read_text().splitlines(keepends=True)
    text[1] = "; nozzlepath placement: offset_mm=99999999,0 z_offset_mm=0\n"
    g.write_text("".join(text))
    code = main(["simulate", str(g), "--surface", str(surface), "--quiet", "--json", str(tmp_path / "r.json")])
    err = capsys.readouterr().err
    assert code == 2 and f"{g}: its placement comment: offset_mm" in err
    assert not (tmp_path / "r.json").exists()


def test_slice_json_reports_the_placement_it_wrote(tmp_path, capsys):
    surface = tmp_path / "bump.npy"
    np.save(surface, np.load(os.path.join(DATA, "bump.npy")))
    g, r = tmp_path / "s.gcode", tmp_path / "s.json"
    assert main(["slice", str(surface), "-o", str(g), "--json", str(r), "--quiet", "--printer", "none",
                 "--offset", "30.5,40", "--z-offset", "0.2"]) == 0
    report = json.loads(r.read_text())
    assert read_file_placement(g) == (tuple(report["offset_mm"]), report["z_offset_mm"]) == ((30.5, 40.0), 0.2)
    assert "extruded path" in capsys.readouterr().out
    assert g.read_text().splitlines()[0].split(": ", 1)[1].startswith("whole part: ")
