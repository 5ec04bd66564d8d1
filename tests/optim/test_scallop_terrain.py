"""The scallop model on real-terrain-like surfaces: the chords' error along the feed is part of the scallop the
simulator measures (a fractal terrain missed its tolerance by 20 % without it), analytic cases of that term, and
the exit status of a verification that misses a tolerance."""

import json
import math

import numpy as np
import pytest

from optim.geometry import chord_peak_to_valley
from optim.tune import EXIT_TOLERANCES_NOT_MET, main


def fractal_terrain(n=401, h=0.1, relief=1.4, beta=3.6, seed=0):
    """Random terrain with a DEM's power spectrum (amplitude ~ f^(-beta/2)), ``relief`` mm from lowest to highest."""
    rng = np.random.default_rng(seed)
    f = np.hypot(*np.meshgrid(np.fft.fftfreq(n, h), np.fft.fftfreq(n, h)))
    f[0, 0] = np.inf
    z = np.fft.ifft2(f ** (-beta / 2) * np.exp(2j * np.pi * rng.random((n, n)))).real
    return (z - z.min()) * relief / (z.max() - z.min())


def _one_line(curv, du=0.1):
    curv = np.atleast_2d(curv)
    return chord_peak_to_valley(curv, np.ones(curv.shape, bool), du, 0.01, 2.0, 0.9)[0]


def test_chord_term_analytic_cases():
    u = np.arange(400) * 0.1
    assert np.all(_one_line(np.zeros(400)) == 0)                      # a plane: chords lie on it
    # Curvature of one sign, 1/mm: steps of sqrt(8 tol / kappa) = 0.28 mm, shorter than the 0.9 mm window: one sag.
    assert _one_line(np.ones(400))[200] == pytest.approx(0.01)
    # Both signs within the window (terrain): a sag on each side of the surface.
    assert _one_line(np.sign(np.sin(2 * math.pi * u / 0.5)))[200] == pytest.approx(0.02)
    # Gentle curvature (a 50 mm radius): lambda_max steps of 2 mm sag 0.01 mm, the window sees part of a chord.
    part = _one_line(np.full(400, 0.02))[200]
    assert 0.0 < part < 0.01


@pytest.fixture(scope="module")
def terrain(tmp_path_factory):
    path = tmp_path_factory.mktemp("terrain") / "terrain.npy"
    np.save(path, fractal_terrain())
    return path


def _tuned(path, tmp_path, *flags):
    out = tmp_path / "t.json"
    code = main([str(path), "--min-spacing", "0.1", *flags, "--plan", str(tmp_path / "t.gcode"), "--json", str(out),
                 "--quiet"])
    return code, json.loads(out.read_text())


def test_terrain_scallop_predicted_and_met(terrain, tmp_path):
    # A 40 x 40 mm tile of 1.4 mm relief: at the metric's own percentile (the median) the prediction is the
    # measurement, within 10 % (without the chords' term the tuner held 0.03 mm and the plan measured 0.036).
    code, d = _tuned(terrain, tmp_path, "--scallop", "0.05", "--scallop-percentile", "50")
    predicted = float(np.median([b["scallop_pred_mm"] for b in d["bands"]]))
    assert d["actual_scallop_mm"] == pytest.approx(predicted, rel=0.10)
    assert all(b["feed_chord_pv_mm"] > 0.01 for b in d["bands"])  # the chords take over a third of it
    # At the default percentile the plan meets the tolerance it was tuned for.
    code, d = _tuned(terrain, tmp_path, "--scallop", "0.05")
    assert d["tolerances"]["scallop_mm"]["met"] and d["actual_scallop_mm"] <= 0.05


def test_missed_tolerance_exits_4_naming_it(terrain, tmp_path, capsys):
    # Held only at the 5th percentile of each band's slopes, the median cusp is larger than asked.
    code, d = _tuned(terrain, tmp_path, "--scallop", "0.04", "--scallop-percentile", "5")
    err = capsys.readouterr().err
    assert code == EXIT_TOLERANCES_NOT_MET == 4 and d["tolerances_met"] is False
    assert "tolerances not met on the planned output: scallop_mm" in err and "% over" in err
    assert (tmp_path / "t.gcode").exists()  # written, and said to miss


def test_chords_taking_the_whole_budget_are_named(terrain, capsys):
    assert main([str(terrain), "--scallop", "0.015", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "the chords along the feed alone leave" in err and "lower --tol" in err
