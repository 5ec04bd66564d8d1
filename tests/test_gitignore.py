"""``.gitignore`` hides what the documented commands write in the checkout, and no committed file."""

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Files the README's and the docs' commands write (at the repository root unless named otherwise).
OUTPUTS = ["dome.gcode", "dome.json", "top.gcode", "dome.png", "part.npz", "relief.npz", "NL.npy", "top.npy",
           "report.json", "dome-tune.json", "results.csv", "batch-out/results.csv", "batch-out/dome.gcode",
           "runs/step_length/ppo-seed0-20260101-000000/model.zip", "docs/_build/html/index.html",
           "docs/auto_examples/plot_tune.py"]


def _git(*args) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def checkout():
    if shutil.which("git") is None or _git("rev-parse", "--git-dir").returncode != 0:
        pytest.skip("not a git checkout")


def test_outputs_of_the_documented_commands_are_ignored(checkout):
    out = _git("check-ignore", "--no-index", *OUTPUTS)
    assert sorted(out.stdout.split()) == sorted(OUTPUTS)


def test_no_committed_file_is_hidden(checkout):
    hidden = _git("ls-files", "--cached", "--ignored", "--exclude-standard")
    assert hidden.returncode == 0 and hidden.stdout == ""
    out = _git("check-ignore", "--no-index", "examples/dome.npy", "tests/gcode/data/bare_bump_oneway.gcode",
               "experiments/results/compare_whole_part.json", "experiments/results/compare_planar_dome.png")
    assert out.stdout == ""
