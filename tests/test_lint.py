import os
import shutil
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_ruff_finds_nothing():
    ruff = shutil.which("ruff")
    assert ruff, "ruff is a test dependency (pip install -e '.[test]')"
    out = subprocess.run([ruff, "check", "--no-cache", ROOT], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
