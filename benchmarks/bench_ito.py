"""Inverse tool offset: nozzlepath's exact pyramid search next to scipy's grey_dilation brute force.

Each measurement runs in a fresh process, so peak memory (ru_maxrss above the process's baseline
after imports and input creation) belongs to that one computation. The surface is the shared dome
(R = 60 mm spherical cap on a 40 x 40 mm patch) with a gentle ripple, sampled at each spacing.

    python benchmarks/bench_ito.py            # grey_dilation at 2001 x 2001 estimated from a row strip
    python benchmarks/bench_ito.py --full     # run grey_dilation in full everywhere (minutes)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

from _machine import print_machine

CASES = [(401, 0.1), (1001, 0.05), (2001, 0.02)]
BLOCK = "20x16 mm block, 6 mm up"

CHILD = r"""
import json, resource, sys, time
import numpy as np
n, h, what, block, rows = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3], sys.argv[4] == "1", int(sys.argv[5])
x = np.arange(n) * h * 40.0 / ((n - 1) * h)
X, Y = np.meshgrid(x, x)
z = np.sqrt(60.0**2 - (X - 20) ** 2 - (Y - 20) ** 2) - 48.0 + 0.2 * np.sin(X) * np.cos(0.7 * Y)
from nozzlepath import Nozzle, ZMap, nl_surface
noz = Nozzle(block_size_mm=(20.0, 16.0), block_height_mm=6.0) if block else Nozzle()
zm = ZMap(z, h)
if what == "ours":
    nl_surface(ZMap(z[:50, :50], h), noz)  # compile outside the timing (numba caches to disk)
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
repeats = 3 if (what == "ours" or n <= 401) else 1
dt = cpu = float("inf")
for _ in range(repeats):  # best of `repeats`, as timeit does: the least disturbed run
    t0, c0 = time.perf_counter(), time.process_time()
    if what == "ours":
        out = nl_surface(zm, noz).z_nl
    else:
        from scipy.ndimage import grey_dilation
        r = int(noz.cone_radius_mm / h)
        di, dj = np.mgrid[-r:r + 1, -r:r + 1]
        inside = np.hypot(di, dj) <= noz.cone_radius_mm / h
        cone = np.where(inside, -np.hypot(di, dj) * h * noz.cone_slope, 0.0)
        zz = z if rows >= n else z[: rows + 2 * r]
        out = grey_dilation(zz, footprint=inside, structure=cone, mode="constant", cval=-np.inf)
    dt, cpu = min(dt, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
if rows < n:
    dt *= n / rows  # the strip's rows each cost the same as a full map's
    cpu *= n / rows
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"seconds": dt, "cpu_s": cpu, "peak_mb": peak / 1024, "extra_mb": (peak - base) / 1024}))
"""


def measure(n, h, what, block=False, rows=None):
    rows = rows or n
    env = dict(os.environ)
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(n), str(h), what, "1" if block else "0", str(rows)],
        capture_output=True, text=True, env=env, check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--full", action="store_true", help="run grey_dilation on the full 2001 x 2001 map too")
    args = ap.parse_args(argv)
    print_machine()
    print(f"{'map':>11} {'h mm':>5} {'nozzle':>18} | {'ours s':>7} {'cpu s':>6} {'MB':>5} | {'grey_dil s':>10} "
          f"{'cpu s':>7} {'MB':>5} | {'speed-up':>8} {'cpu ratio':>9}")
    for n, h in CASES:
        ours = measure(n, h, "ours")
        strip = None if (args.full or n <= 1001) else 200
        ref = measure(n, h, "scipy", rows=strip)
        note = " (est.)" if strip else ""
        print(f"{n:>5}x{n:<5} {h:>5} {'cone 40 deg, 2 mm':>18} | {ours['seconds']:7.3f} {ours['cpu_s']:6.3f} "
              f"{ours['extra_mb']:5.0f} | {ref['seconds']:10.2f} {ref['cpu_s']:7.2f} {ref['extra_mb']:5.0f} | "
              f"{ref['seconds'] / ours['seconds']:7.0f}x {ref['cpu_s'] / ours['cpu_s']:8.0f}x{note}")
    n, h = CASES[-1]
    ours = measure(n, h, "ours", block=True)
    print(f"{n:>5}x{n:<5} {h:>5} {'cone + 20x16 block':>18} | {ours['seconds']:7.3f} {ours['cpu_s']:6.3f} "
          f"{ours['extra_mb']:5.0f} | {'n/a':>10} {'':>7} {'':>5} |")
    print(f"\nours = nozzlepath.nl_surface (exact; numba threads: {os.environ.get('NUMBA_NUM_THREADS', 'all cores')}, "
          f"{os.cpu_count()} CPUs); grey_dil = scipy.ndimage.grey_dilation with the cone as structuring function "
          "(one thread); s = wall, cpu s = process CPU time (all threads), best of 3 for ours; MB = peak RSS growth; "
          f"block = {BLOCK}.")
    print("speed-up = wall-time ratio; cpu ratio = CPU-time ratio, the one that holds on a busy machine (threads "
          "that wait for a core count in wall time only).")
    print("(est.) = grey_dilation timed on a 200-row strip and scaled to the full map (its cost is the same per row).")


if __name__ == "__main__":
    main()
