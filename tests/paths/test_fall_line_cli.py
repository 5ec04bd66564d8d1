"""`nozzlepath plan --pattern fall-line` and `--quality`: the preset, explicit flags winning, bytes, bad options."""

import json

import numpy as np
import pytest

from nozzlepath.cli import main


@pytest.fixture
def part(tmp_path, shared):
    path = tmp_path / "saddle.npy"
    np.save(path, shared("saddle")[150:251, 150:251])  # 10 x 10 mm
    return str(path)


def run(tmp_path, part, *flags, name="p"):
    out, rep = tmp_path / f"{name}.gcode", tmp_path / f"{name}.json"
    code = main(["plan", part, "--spacing", "0.1", "-o", str(out), "--json", str(rep), "--quiet", *flags])
    return code, out, rep


def test_quality_is_fall_line_with_a_thin_bead_and_a_fine_tolerance(tmp_path, part):
    code, out, rep = run(tmp_path, part, "--quality")
    assert code == 0
    r = json.loads(rep.read_text())
    assert (r["pattern"], r["extrusion_model"], r["tol_mm"]) == ("fall-line", "bead", 0.003)
    assert r["max_deviation_mm"] <= 0.003
    # the same plan spelled out
    code, out2, _ = run(tmp_path, part, "--pattern", "fall-line", "--tol", "0.003", "--extrusion", "bead",
                        "--bead-height", "0.1", name="q")
    assert code == 0 and out.read_bytes() == out2.read_bytes()


def test_explicit_flags_win_over_the_preset(tmp_path, part):
    code, _, rep = run(tmp_path, part, "--quality", "--tol", "0.005", "--pattern", "zigzag")
    assert code == 0
    r = json.loads(rep.read_text())
    assert (r["pattern"], r["tol_mm"], r["extrusion_model"]) == ("zigzag", 0.005, "bead")


def test_defaults_stay_the_papers_reference_mode(tmp_path, part):
    code, _, rep = run(tmp_path, part)
    r = json.loads(rep.read_text())
    assert code == 0 and (r["pattern"], r["extrusion_model"], r["tol_mm"]) == ("oneway", "paper", 0.01)


def test_fall_line_is_deterministic_and_takes_the_paper_extrusion_on_request(tmp_path, part):
    a = run(tmp_path, part, "--pattern", "fall-line", name="a")[1].read_bytes()
    b = run(tmp_path, part, "--pattern", "fall-line", name="b")[1].read_bytes()
    assert a == b
    code, _, rep = run(tmp_path, part, "--pattern", "fall-line", "--extrusion", "paper", name="c")
    assert code == 0 and json.loads(rep.read_text())["extrusion_model"] == "paper"


@pytest.mark.parametrize("flags, word", [
    (("--pattern", "fall"), "--pattern"),
    (("--quality", "--bead-height", "0.44"), "flat top"),
    (("--quality", "--bead-height", "-1"), "--bead-height"),
    (("--quality", "--tol", "0"), "--tol"),
    (("--pattern", "fall-line", "--width", "nan"), "--width"),
    (("--quality", "--extrusion", "paper", "--bead-height", "0.1"), "bead"),
])
def test_bad_options_exit_2_with_a_message_and_no_file(tmp_path, part, capsys, flags, word):
    with pytest.raises(SystemExit) as exc:  # argparse's own refusals
        code = run(tmp_path, part, *flags)[0]
        raise SystemExit(code)
    assert exc.value.code == 2
    assert word in capsys.readouterr().err
    assert not (tmp_path / "p.gcode").exists() and not (tmp_path / "p.json").exists()
