import json
import subprocess
import sys

import numpy as np
import pytest

from nozzlepath.cli import VERBS, main


def run(*args):
    return subprocess.run([sys.executable, "-m", "nozzlepath", *map(str, args)], capture_output=True, text=True)


@pytest.fixture
def dome_small(tmp_path, shared):
    path = tmp_path / "dome.npy"
    np.save(path, shared("dome")[::4, ::4])
    return path


def test_every_verb_has_help():
    for verb in VERBS:
        with pytest.raises(SystemExit) as exc:
            main([verb, "--help"])
        assert exc.value.code == 0


def test_ito_writes_same_shape(tmp_path, dome_small):
    out = tmp_path / "nl.npy"
    r = run("ito", dome_small, "--spacing", 0.4, "-o", out, "--block", "20x16", "--block-height", 6)
    assert r.returncode == 0, r.stderr
    nl = np.load(out)
    assert nl.shape == np.load(dome_small).shape and np.all(nl >= np.load(dome_small) - 1e-12)
    first = out.read_bytes()
    assert run("ito", dome_small, "--spacing", 0.4, "-o", out, "--block", "20x16", "--block-height", 6).returncode == 0
    assert out.read_bytes() == first


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--spacing", "0"], "spacing"),
        (["--spacing", "nan"], "spacing"),
        (["--half-angle", "90"], "half_angle"),
        (["--block", "20x16"], "both"),
        (["--block", "20by16", "--block-height", "5"], "block"),
        (["--block", "20x16", "--block-height", "1"], "block_height"),
        (["--block-offset", "1;2"], "block_offset"),
        (["--tip-diameter", "-1"], "tip_diameter"),
        (["--nozzle", "missing.toml"], "cannot read nozzle file"),
    ],
)
def test_bad_input_exit_2_no_file(tmp_path, dome_small, extra, message):
    out = tmp_path / "nl.npy"
    r = run("ito", dome_small, "-o", out, *extra)
    assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()


@pytest.mark.parametrize("content", [b"garbage", None])
def test_bad_surface_files(tmp_path, content):
    src = tmp_path / "s.npy"
    if content is not None:
        src.write_bytes(content)
    out = tmp_path / "nl.npy"
    r = run("ito", src, "-o", out)
    assert r.returncode == 2 and "surface file" in r.stderr and not out.exists()


def test_bad_arrays(tmp_path):
    for name, arr in (("1d", np.zeros(4)), ("nan", np.full((3, 3), np.nan)), ("inf", np.array([[0, np.inf], [0, 0]]))):
        np.save(tmp_path / f"{name}.npy", arr)
        r = run("check", tmp_path / f"{name}.npy")
        assert r.returncode == 2 and "Z-map" in r.stderr


def test_check_exit_codes_json_and_plot(tmp_path, shared):
    np.save(tmp_path / "peaks.npy", shared("peaks")[::2, ::2])
    rep, png = tmp_path / "r.json", tmp_path / "g.png"
    r = run("check", tmp_path / "peaks.npy", "--spacing", 0.2, "--json", rep, "--plot", png, "--printer", "none")
    assert r.returncode == 3 and "printable: no" in r.stdout and "head: nozzle: point tip" in r.stdout
    d = json.loads(rep.read_text())
    assert d["printable"] is False and d["limiting_part"] == "cone" and d["max_printable_half_angle_deg"] < 40
    assert png.read_bytes()[:4] == b"\x89PNG"
    r = run("check", tmp_path / "peaks.npy", "--spacing", 0.2, "--half-angle", 25, "--printer", "none")
    assert r.returncode == 0 and "printable: yes" in r.stdout


def test_check_of_the_printers_head_names_it_and_its_limiting_part(tmp_path, shared):
    np.save(tmp_path / "peaks.npy", shared("peaks")[::2, ::2])
    rep = tmp_path / "r.json"
    r = run("check", tmp_path / "peaks.npy", "--spacing", 0.2, "--json", rep, "--printer", "ender3", "--toolhead",
            "printer")
    assert r.returncode == 3 and "head: Creality Ender-3 stock hotend and shroud: tip face 1 mm" in r.stdout
    d = json.loads(rep.read_text())
    assert d["toolhead"]["name"] == "Creality Ender-3 stock hotend and shroud"
    assert d["limiting_part"] in {p["name"] for p in d["toolhead"]["parts"]}
    r = run("check", tmp_path / "peaks.npy", "--spacing", 0.2, "--printer", "ender3")  # the default: the point tip
    assert "head: nozzle: point tip" in r.stdout


def test_check_refuses_bad_output_paths_before_work(tmp_path, dome_small):
    r = run("check", dome_small, "--json", tmp_path / "nope" / "r.json")
    assert r.returncode == 2 and "does not exist" in r.stderr
    r = run("check", dome_small, "--plot", tmp_path / "g.jpg")
    assert r.returncode == 2 and ".png" in r.stderr
    r = run("check", dome_small, "--tol", "-1")
    assert r.returncode == 2 and "tol" in r.stderr
