"""The main job at a slicer's speed: `nozzlepath slice` against PrusaSlicer on the same parts, as a user waits.

Run from the repository root:  python benchmarks/bench_slice.py [--runs 3] [--rows point head bare surfaces]
[--surfaces dome] [--baseline DIR] [--timeout 1800]

Whole processes, start-up included, alternating (ours, PrusaSlicer, ours, ...) so that both see the same load:
``python -m nozzlepath slice PART -o OUT --printer ender3 --quiet`` of this checkout, and ``prusa-slicer
--export-gcode --layer-height 0.2 --nozzle-diameter 0.4 PART``. Rows: the shipped ``examples/dome.stl`` with the
point tip (slice's default), with the printer's real head (``--toolhead printer``; on the shipped dome the
self-check refuses that file, exit 4, after the whole job: timed all the same) and bare (``--printer none``), then
each ``--surfaces`` Z-map of ``../shared/surfaces`` (401 x 401 at 0.1 mm: ours slices the .npy, PrusaSlicer the
same solid as an STL); a row whose surface is absent is skipped with a note. ``--baseline DIR`` adds, in the same
rotation, the same command run with another checkout's code (``python -P`` with ``PYTHONPATH=DIR``, e.g. the main
branch before a change), on its own line.

Per row and slicer: the median over ``--runs`` of wall and CPU seconds (user + system of the process and its
children) and of the peak resident memory (MB), the exit codes, the ratios ours / PrusaSlicer, and each file's own
estimate of the print time (minutes; nan where no file was written). The machine line gives the load before the
runs, each row the load average when it ended. A process past ``--timeout`` seconds is killed, its exit reads
'timeout' and its wall time is the timeout (CPU and memory nan). PrusaSlicer's columns read "missing" where
``prusa-slicer`` is not on PATH (Debian: ``apt-get install prusa-slicer``).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time

from _machine import print_machine

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLES = os.path.join(ROOT, "examples")
SHARED_SURFACES = os.path.join(os.path.dirname(ROOT), "shared", "surfaces")
PRUSA_ARGS = ["--export-gcode", "--layer-height", "0.2", "--nozzle-diameter", "0.4"]
#: slice's exit code when the self-check refuses the file it made (the whole job ran).
EXIT_COLLISION = 4
_ESTIMATE = re.compile(r"estimated printing time \(normal mode\) = (?:(\d+)d )?(?:(\d+)h )?(?:(\d+)m )?(\d+)s")


#: Runs its arguments as a child and prints (wall s, CPU s, peak RSS kB, exit code). A small launcher: the kernel
#: starts a child's peak RSS at that of the process whose memory it was forked or spawned from (exec keeps the larger
#: of the two), and this benchmark's own (numpy, numba: about 250 MB) is above PrusaSlicer's 80 MB.
_LAUNCHER = """import os, sys, time
t0 = time.perf_counter()
pid = os.fork()
if pid == 0:
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)
    try:
        os.execvp(sys.argv[1], sys.argv[1:])
    finally:
        os._exit(127)
_, status, ru = os.wait4(pid, 0)
print(time.perf_counter() - t0, ru.ru_utime + ru.ru_stime, ru.ru_maxrss, os.waitstatus_to_exitcode(status))
"""


def run_process(cmd, env=None, timeout_s: float | None = None) -> tuple[float, float, float, int | None]:
    """(wall s, CPU s, peak RSS MB, exit code) of one whole process; exit code None where it ran past
    ``timeout_s`` and was killed (then CPU and RSS are NaN and the wall time is the timeout's)."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-S", "-c", _LAUNCHER, *cmd], stdout=subprocess.PIPE, env=env,
                            start_new_session=True, text=True)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        return time.perf_counter() - t0, float("nan"), float("nan"), None
    wall, cpu, rss_kb, code = out.split()
    return float(wall), float(cpu), float(rss_kb) / 1024.0, int(code)


def estimate_min(path) -> float:
    """The file's own '; estimated printing time (normal mode)' in minutes (NaN where it has none or is absent)."""
    if not os.path.exists(path):
        return float("nan")
    with open(path, encoding="utf-8", errors="replace") as f:
        m = _ESTIMATE.search(f.read())
    if m is None:
        return float("nan")
    return sum(int(v or 0) * k for v, k in zip(m.groups(), (86400, 3600, 60, 1), strict=True)) / 60.0


#: The rows --rows picks from, in the table's order.
ROWS = ("point", "head", "bare", "surfaces")


def cases(surfaces, printer: str, work: str, rows_wanted) -> tuple[list[tuple], list[str]]:
    """(rows, notes): each row (name, head, our slice arguments after the input, our input, PrusaSlicer's STL)."""
    stl = os.path.join(EXAMPLES, "dome.stl")
    rows = []
    if "point" in rows_wanted:
        rows.append(("dome.stl", "point tip", ["--printer", printer], stl, stl))
    if "head" in rows_wanted:
        rows.append(("dome.stl", "real head", ["--printer", printer, "--toolhead", "printer"], stl, stl))
    if "bare" in rows_wanted:
        rows.append(("dome.stl", "bare", ["--printer", "none"], stl, stl))
    notes = []
    for name in surfaces if "surfaces" in rows_wanted else ():
        npy = os.path.join(SHARED_SURFACES, f"{name}.npy")
        if not os.path.exists(npy):
            notes.append(f"{name}.npy: skipped, {npy} is absent (the shared 401 x 401 surfaces are not in a clone)")
            continue
        import numpy as np

        from nozzlepath import ZMap
        from nozzlepath.surface.stl import write_zmap_stl

        zmap = ZMap(np.load(npy), 0.1)
        part_stl = os.path.join(work, f"{name}.stl")
        write_zmap_stl(part_stl, zmap, base_mm=float(np.nanmin(zmap.z)))  # bottom at z = 0, as slice's part
        rows.append((f"{name}.npy", "point tip", ["--printer", printer], npy, part_stl))
    return rows, notes


def _median(runs, k) -> float:
    """Median of column ``k``; a killed run counts with its wall time (a lower bound: its exit reads timeout)."""
    return statistics.median(r[k] for r in runs)


def _codes(runs) -> str:
    codes = sorted({"timeout" if r[3] is None else str(r[3]) for r in runs})
    return "/".join(codes)


def _row(label, runs, est, prusa) -> str:
    o = [_median(runs, k) for k in range(3)]
    text = f"{label:33} | {o[0]:7.2f} {o[1]:7.2f} {o[2]:5.0f} {_codes(runs):>7} {est:7.1f} | "
    if prusa is None:
        return text + f"{'missing':>7} {'':>6} {'':>5} {'':>7} | {'':>6} {'':>6} {'':>5}"
    p = [_median(prusa[0], k) for k in range(3)]
    return text + (f"{p[0]:7.2f} {p[1]:6.2f} {p[2]:5.0f} {prusa[1]:7.1f} | "
                   f"{o[0] / p[0]:6.1f} {o[1] / p[1]:6.1f} {o[2] / p[2]:5.1f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--surfaces", nargs="*", default=["dome"], help="shared 401 x 401 Z-maps to add (dome wave "
                    "saddle peaks; default dome)")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--printer", default="ender3")
    ap.add_argument("--rows", nargs="*", choices=ROWS, default=list(ROWS), help="which rows (default all)")
    ap.add_argument("--baseline", help="another checkout whose code runs the same commands in the same rotation")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds before a process is killed")
    args = ap.parse_args(argv)
    prusa = shutil.which("prusa-slicer")
    pythonpath = os.environ.get("PYTHONPATH", "")
    envs = {"ours": dict(os.environ, PYTHONPATH=ROOT + os.pathsep + pythonpath)}
    if args.baseline:
        envs["baseline"] = dict(os.environ, PYTHONPATH=os.path.abspath(args.baseline) + os.pathsep + pythonpath)
    print_machine()
    head = (f"{'part, head':33} | {'ours s':>7} {'CPU s':>7} {'MB':>5} {'exit':>7} {'est min':>7} | "
            f"{'Prusa s':>7} {'CPU s':>6} {'MB':>5} {'est min':>7} | {'wall x':>6} {'CPU x':>6} {'MB x':>5}")
    print(head)
    print("-" * len(head))
    with tempfile.TemporaryDirectory() as work:
        rows, notes = cases(args.surfaces, args.printer, work, args.rows)
        for name, head_name, extra, ours_in, stl in rows:
            prusa_out = os.path.join(work, "prusa.gcode")
            prusa_cmd = None if prusa is None else [prusa, *PRUSA_ARGS, stl, "-o", prusa_out]
            runs = {who: [] for who in envs}
            theirs = []
            for _ in range(args.runs):
                for who, env in envs.items():
                    out = os.path.join(work, f"{who}.gcode")
                    if os.path.exists(out):
                        os.remove(out)
                    cmd = [sys.executable, "-P", "-m", "nozzlepath", "slice", ours_in, "-o", out, *extra, "--quiet"]
                    runs[who].append(run_process(cmd, env, args.timeout))
                if prusa_cmd is not None:
                    theirs.append(run_process(prusa_cmd, timeout_s=args.timeout))
            their = None if prusa_cmd is None else (theirs, estimate_min(prusa_out))
            for who in envs:
                label = f"{name}, {head_name}" + ("" if who == "ours" else " (baseline)")
                print(_row(label, runs[who], estimate_min(os.path.join(work, f"{who}.gcode")), their), flush=True)
            print(f"{'':33} | load average at the row's end: {' '.join(f'{v:.1f}' for v in os.getloadavg())}",
                  flush=True)
        for note in notes:
            print(note)
    load = " ".join(f"{v:.1f}" for v in os.getloadavg())
    print(f"\nmedians of {args.runs} whole-process runs each, alternating; ours: slice --printer {args.printer} "
          f"(real head: --toolhead printer; exit {EXIT_COLLISION}: the self-check refused the file after the whole "
          f"job); PrusaSlicer {' '.join(PRUSA_ARGS)} (its defaults otherwise); x = ours / PrusaSlicer; "
          f"load after: {load}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
