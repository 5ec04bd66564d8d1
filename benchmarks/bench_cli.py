"""CLI start-up and whole-command wall time: what a user waits for, process start to exit.

Each command runs ``--repeat`` times as its own process (``python -m nozzlepath ...``) after one untimed run
that loads the numba caches; the table gives the median wall time and the median CPU time (user + system) of
the process. References in the same run: a bare interpreter, ``import numba`` alone, and every verb's
parser built at once (what ``--help`` did before the verbs were imported on demand).

The main job's first run after install: ``nozzlepath slice examples/dome.stl --json`` with an empty numba cache (a fresh
``NUMBA_CACHE_DIR``: every kernel compiles, as on a fresh install; ``--cold-repeat`` runs, each with its own empty
cache) beside the same command once that cache is filled (warm: the kernels load from it), and the documented
way round: ``nozzlepath warmup`` on an empty cache, then the first slice.

    python benchmarks/bench_cli.py [--repeat 5] [--cold-repeat 1] [--skip-cold]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

from _machine import print_machine

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOME = os.path.join(ROOT, "examples", "dome.npy")
STL = os.path.join(ROOT, "examples", "dome.stl")


def run_once(cmd, codes, env=None) -> tuple[float, float]:
    """(wall s, CPU s) of one process running ``cmd`` (in ``env``, default ours); raises if its exit code is not
    in ``codes``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode not in codes:
        raise RuntimeError(f"{' '.join(cmd)} exited {out.returncode}: {out.stderr[-500:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed runs per command (median reported)")
    ap.add_argument("--cold-repeat", type=int, default=1, help="cold slices of the STL, each on an empty cache")
    ap.add_argument("--skip-cold", action="store_true", help="leave out the cold and warm slice of the STL")
    args = ap.parse_args(argv)
    print_machine()
    py = [sys.executable]
    cli = py + ["-m", "nozzlepath"]
    with tempfile.TemporaryDirectory() as tmp:
        cases = [
            ("python -c pass (reference)", py + ["-c", "pass"], (0,)),
            ("python -c 'import numba' (reference)", py + ["-c", "import numba"], (0,)),
            ("every verb's parser built (--help until now)",
             py + ["-c", "from nozzlepath.cli import build_parser; build_parser()"], (0,)),
            ("nozzlepath --help", cli + ["--help"], (0,)),
            ("nozzlepath check --help", cli + ["check", "--help"], (0,)),
            ("nozzlepath slice --help", cli + ["slice", "--help"], (0,)),
            ("nozzlepath simulate --help", cli + ["simulate", "--help"], (0,)),
            ("nozzlepath check --tol -1 (argument error)", cli + ["check", DOME, "--tol", "-1"], (2,)),
            ("nozzlepath check dome 401x401", cli + ["check", DOME], (0,)),
            ("nozzlepath plan dome 401x401", cli + ["plan", DOME, "-o", os.path.join(tmp, "d.gcode"), "--quiet"],
             (0,)),
        ]
        print(f"{'command':44} {'wall s':>7} {'cpu s':>7}   (median of {args.repeat} processes)")
        for label, cmd, codes in cases:
            run_once(cmd, codes)  # untimed: numba caches loaded (written if stale)
            walls, cpus = zip(*(run_once(cmd, codes) for _ in range(args.repeat)), strict=True)
            print(f"{label:44} {statistics.median(walls):7.3f} {statistics.median(cpus):7.3f}")
        if not args.skip_cold:
            # the README's first command (its --json adds the self-check's simulation)
            slice_stl = cli + ["slice", STL, "-o", os.path.join(tmp, "dome.gcode"), "--json",
                               os.path.join(tmp, "dome.json"), "--quiet"]
            cold, cache = [], ""
            for k in range(args.cold_repeat):
                cache = os.path.join(tmp, f"numba-cache-{k}")
                cold.append(run_once(slice_stl, (0,), env=dict(os.environ, NUMBA_CACHE_DIR=cache)))
            warm = [run_once(slice_stl, (0,), env=dict(os.environ, NUMBA_CACHE_DIR=cache)) for _ in range(args.repeat)]
            warm_env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(tmp, "numba-cache-warmup"))
            warmup = [run_once(cli + ["warmup"], (0,), env=warm_env)]
            after = [run_once(slice_stl, (0,), env=warm_env)]
            for label, runs in (("slice dome.stl, cold (empty numba cache)", cold),
                                ("slice dome.stl, warm (cache filled)", warm),
                                ("nozzlepath warmup (empty numba cache)", warmup),
                                ("slice dome.stl, first after the warmup", after)):
                walls, cpus = zip(*runs, strict=True)
                print(f"{label:44} {statistics.median(walls):7.3f} {statistics.median(cpus):7.3f}"
                      f"   ({len(runs)} run{'s' if len(runs) > 1 else ''})")
            print(f"cold / warm: {statistics.median(c[0] for c in cold) / statistics.median(w[0] for w in warm):.2f}x "
                  f"wall, {statistics.median(c[1] for c in cold) / statistics.median(w[1] for w in warm):.2f}x CPU")
    return 0


if __name__ == "__main__":
    sys.exit(main())
