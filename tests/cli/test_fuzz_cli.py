"""Fuzz the CLI's numeric flags and printer-profile keys with hostile values (hypothesis), in-process.

The contract (README, Conventions; ``nozzlepath.limits``): whatever is typed, a call exits 0, 2 or 3 and never
raises; where it exits 2 its stderr names the flag (or the profile key and file) the user typed, holds no
traceback and stays short, and no output file is left; a warning turned into an error (pytest runs with
warnings as errors) fails the test too. Values are drawn from the edges that broke before (NaN, infinities,
1e308, 1e-308, 400-digit numbers, zero, negatives) and from every float. A tiny surface keeps each accepted
call short; hypothesis draws the same examples on every run (tests/conftest.py).
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nozzlepath.cli import main
from nozzlepath.cli.common import EXIT_MISMATCH

EDGES = ["nan", "-nan", "inf", "-inf", "1e308", "-1e308", "1e-308", "-1e-308", "5e-324", "0", "-0", "-1", "1e400",
         "1" * 400, "0." + "0" * 400 + "1", "1e-7", "1e7", "1e12", "0x10", "", " ", "1,2", "1_000", "--"]
HOSTILE = st.one_of(st.sampled_from(EDGES), st.floats(allow_nan=True, allow_infinity=True).map(repr),
                    st.integers(-10**40, 10**40).map(str))
PAIR = st.one_of(st.tuples(HOSTILE, HOSTILE).map(",".join), HOSTILE)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz")
    y, x = np.mgrid[0:9, 0:9] * 0.5
    np.save(folder / "t.npy", 1.0 + 0.4 * np.exp(-((x - 2) ** 2 + (y - 2) ** 2) / 3))
    (folder / "g.gcode").write_text("G21\nG90\nM82\nG1 X0.5 Y0.5 Z1.6 F1200\nG1 X3 Y3 E0.4\nG1 X3.5 Y0.5 E0.8\n")
    return folder


def _run(argv):
    """(exit code, stderr, files written) of ``nozzlepath argv`` in a fresh folder; any exception propagates."""
    with tempfile.TemporaryDirectory() as out:
        argv = [a.replace("OUT/", out + os.sep) for a in argv]
        err = io.StringIO()
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse: a value that is not a number at all
                code = exc.code
        return code, err.getvalue(), sorted(os.listdir(out))


def _holds(code, err, written, *named, reports_unprintable=False, reports_mismatch=False):
    """The contract: a result (0, or 3 unprintable) or a refusal (2) naming the flag; no traceback; no file on a
    refusal. ``reports_unprintable``: the verb's exit 3 is a result with its report (check), not a refusal;
    ``reports_mismatch``: exit 5, a file that leaves most of the surface uncovered, is too (simulate), with its
    warning."""
    assert code in (0, 2, 3) or (reports_mismatch and code == EXIT_MISMATCH and "do not line up" in err), (code, err)
    assert "Traceback" not in err and len(err) < 2000, err
    if code == 2 or (code == 3 and not reports_unprintable):
        assert written == [], (code, written, err)
    if code == 2 and "does not fit printer" not in err:  # a placement refusal gives the sizes, not a flag
        for word in named:
            assert word in err, (word, err)


FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
SLOW = settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

PLAN_FLAGS = ["--width", "--lambda-max", "--tol", "--reach-tol", "--angle", "--clearance", "--flow", "--feed",
              "--travel-feed", "--z-offset", "--retract", "--spacing", "--tip-diameter", "--half-angle",
              "--cone-height", "--aperture", "--filament-diameter", "--body-diameter"]
PLAN_PAIRS = ["--offset", "--origin", "--block"]


@FAST
@given(flag=st.sampled_from(PLAN_FLAGS + PLAN_PAIRS), data=st.data())
def test_plan_flags(inputs, flag, data):
    value = data.draw(PAIR if flag in PLAN_PAIRS else HOSTILE)
    code, err, written = _run(["plan", str(inputs / "t.npy"), "--spacing", "0.5", "-o", "OUT/o.gcode", "--json",
                               "OUT/o.json", "--quiet", "--allow-unprintable", f"{flag}={value}"])
    _holds(code, err, written, flag)


SLICE_FLAGS = ["--layer-height", "--first-layer-height", "--width", "--perimeters", "--infill-density",
               "--skin-layers", "--skin-height", "--min-bead-height", "--max-bead-height", "--skin-angle", "--top-tol",
               "--lambda-max", "--tol", "--z-hop", "--retract", "--retract-min-travel", "--feed", "--travel-feed",
               "--z-offset", "--bottom-layers", "--support-layers"]


@SLOW
@given(flag=st.sampled_from(SLICE_FLAGS), value=HOSTILE)
def test_slice_flags(inputs, flag, value):
    code, err, written = _run(["slice", str(inputs / "t.npy"), "--spacing", "0.5", "-o", "OUT/o.gcode", "--quiet",
                               "--allow-unprintable", f"{flag}={value}"])
    _holds(code, err, written, flag)


SIM_FLAGS = ["--z-offset", "--bead-width", "--bead-height", "--tol", "--clearance", "--overfill-share",
             "--interior-margin", "--spacing", "--filament-diameter"]


@FAST
@given(flag=st.sampled_from(SIM_FLAGS + ["--offset"]), data=st.data())
def test_simulate_flags(inputs, flag, data):
    value = data.draw(PAIR if flag == "--offset" else HOSTILE)
    code, err, written = _run(["simulate", str(inputs / "g.gcode"), "--surface", str(inputs / "t.npy"),
                               "--spacing", "0.5", "--json", "OUT/o.json", "--quiet", f"{flag}={value}"])
    _holds(code, err, written, flag, reports_mismatch=True)
    if code == EXIT_MISMATCH:
        assert written == ["o.json"]


@FAST
@given(flag=st.sampled_from(["--tol", "--half-angle", "--cone-height", "--tip-diameter", "--spacing", "--origin"]),
       data=st.data())
def test_check_and_zmap_flags(inputs, flag, data):
    value = data.draw(PAIR if flag == "--origin" else HOSTILE)
    code, err, written = _run(["check", str(inputs / "t.npy"), "--spacing", "0.5", "--json", "OUT/r.json",
                               f"{flag}={value}"])
    _holds(code, err, written, flag, reports_unprintable=True)
    if code == 3:
        assert written == ["r.json"]  # check's answer "unprintable" comes with its report
    if flag in ("--spacing", "--origin"):
        code, err, written = _run(["zmap", str(inputs / "t.npy"), "-o", "OUT/z.npz", f"{flag}={value}"])
        _holds(code, err, written, flag)


PROFILE_KEYS = ["retract_mm", "z_hop_mm", "max_z_mm", "first_layer_height_mm", "hotend_temp_c", "bed_temp_c",
                "fan_percent", "print_feed_mm_min", "travel_feed_mm_min", "retract_feed_mm_min", "bed_size_mm",
                "bed_origin_mm", "limits.accel_mm_s2", "limits.max_velocity_mm_s", "limits.max_feed_mm_s",
                "limits.max_accel_mm_s2", "limits.square_corner_velocity_mm_s", "limits.minimum_cruise_ratio",
                "limits.extruder_corner_velocity_mm_s", "limits.junction_deviation_mm"]
# TOML spells its special floats nan, inf, -inf; every other edge is written as a float TOML reads.
TOML_NUMBER = st.one_of(st.sampled_from(["nan", "inf", "-inf", "1e308", "-1e308", "1e-308", "0.0", "-1.0", "1e300",
                                         "1e-300", "1e7", "-0.0", "1" + "0" * 400 + ".0"]),
                        st.floats(allow_nan=False, allow_infinity=False).map(repr))
LISTS = {"bed_size_mm": 2, "bed_origin_mm": 2, "limits.max_feed_mm_s": 4, "limits.max_accel_mm_s2": 4}


@FAST
@given(key=st.sampled_from(PROFILE_KEYS), data=st.data())
def test_printer_profile_keys(inputs, key, data):
    n = LISTS.get(key)
    value = data.draw(TOML_NUMBER if n is None else st.lists(TOML_NUMBER, min_size=n, max_size=n).map(
        lambda v: "[" + ", ".join(v) + "]"))
    top, _, field = key.rpartition(".")
    lines = ['name = "fuzz"', 'flavour = "marlin2"', "bed_size_mm = [220.0, 220.0]"]
    lines = [line for line in lines if not line.startswith(field)] + ([f"{field} = {value}"] if not top else [])
    if top:
        lines += ["[limits]", f"{field} = {value}"]
    with tempfile.TemporaryDirectory() as folder:
        profile = os.path.join(folder, "fuzz.toml")
        with open(profile, "w") as fh:
            fh.write("\n".join(lines) + "\n")
        code, err, written = _run(["plan", str(inputs / "t.npy"), "--spacing", "0.5", "-o", "OUT/o.gcode",
                                   "--quiet", "--allow-unprintable", "--printer", profile])
    _holds(code, err, written, "--printer", profile, field)
