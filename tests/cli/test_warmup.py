"""`nozzlepath warmup` compiles what the first slice of a real part needs: afterwards that slice meets no kernel
signature the warmup did not already have, so it loads every kernel from the cache and compiles none."""

import os
import subprocess
import sys

from nozzlepath.cli import main

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")

# In a fresh interpreter: the warmup, the numba signatures of every nozzlepath kernel then, the README's slice of
# the shipped STL (coarser, the same types), and the signatures it added.
SCRIPT = """
import os, sys
from numba.core.registry import CPUDispatcher
from nozzlepath.cli import main

def signatures():
    out = set()
    for name, module in list(sys.modules.items()):
        if name.startswith("nozzlepath"):
            for attr, value in vars(module).items():
                if isinstance(value, CPUDispatcher):
                    out |= {(name, attr, str(sig)) for sig in value.overloads}
    return out

assert main(["warmup"]) == 0
before = signatures()
out = sys.argv[1]
code = main(["slice", "examples/dome.stl", "--spacing", "0.4", "-o", out + "/d.gcode", "--json", out + "/d.json",
             "--quiet"])
assert code in (0, 4), code  # 4: the self-check refused the file, after every kernel ran
print("NEW", sorted(signatures() - before))
print("WARM", len(before))
"""


def test_warmup_writes_nothing_and_says_so(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["warmup"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("warm: the kernels of slice and simulate are compiled and cached") and out.count("\n") == 1
    assert os.listdir(tmp_path) == []


def test_the_first_real_slice_after_the_warmup_needs_no_new_kernel(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.path.abspath(ROOT))
    r = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "NEW []" in r.stdout, r.stdout
    # the kernels called from Python (slice's, the self-check's simulation); those they call are linked into them
    assert int(r.stdout.split("WARM ")[1]) >= 10
