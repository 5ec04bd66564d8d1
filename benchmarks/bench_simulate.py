"""How long `nozzlepath simulate` takes: reading G-code, laying beads, metrics, for 10k to 300k moves.

    python benchmarks/bench_simulate.py [--sizes 10000,100000,300000] [--diagonals 1000,4000]
                                        [--gcode FILE --surface NPY --offset X,Y ...]

Target (issue 4): a 100k-move file simulates in a few seconds. Each synthetic row writes a non-planar
zigzag raster over the shared dome (401 x 401 nodes, 0.1 mm): lines 0.45 mm apart, split into
segments of equal length so that the file holds the requested number of extruding moves, with the
nozzle tip on the surface, absolute E. A ``--diagonals`` row lays that many beads corner to corner across the
dome's box (56.6 mm each, 0.01 mm higher each pass): the worst case of a bead's bounding box against its band.
The last two columns are the throughput of the whole (read + simulate): moves and mm of bead per second.
"read" is :func:`read_gcode` (Python, per line), "beads" the
bead geometry and the numba rasteriser alone (compiled before timing), "collisions" the collision check
and over-fill alone (:func:`nozzlepath.sim.collision.check_collisions`, default nozzle), "simulate" the whole
:func:`simulate` (beads, metrics and the check); "total" = read + simulate, what the CLI spends. A ``--gcode``
row times a given file (e.g. PrusaSlicer output) the same way.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402
from _machine import print_machine  # noqa: E402

from nozzlepath.cspace.nozzle import Nozzle  # noqa: E402
from nozzlepath.deposit.bead import bead_area_mm2  # noqa: E402
from nozzlepath.gcode.read import read_gcode  # noqa: E402
from nozzlepath.sim.collision import check_collisions  # noqa: E402
from nozzlepath.sim.simulate import SimulationParams, beads_from_moves, rasterise, shift_mm, simulate  # noqa: E402
from nozzlepath.surface.zmap import load_zmap  # noqa: E402

SURFACE = os.path.join(ROOT, "examples", "dome.npy")


def raster_gcode(zmap, n_moves: int, spacing_mm: float = 0.45) -> str:
    """A zigzag raster over the Z-map with about ``n_moves`` extruding moves, tip on the surface."""
    x0, x1, y0, y1 = zmap.extent_mm
    lanes = np.arange(y0, y1 + 1e-9, spacing_mm)
    per_lane = max(1, math.ceil(n_moves / lanes.size))
    xs = np.linspace(x0, x1, per_lane + 1)
    area = bead_area_mm2(0.45, 0.2)
    fil = math.pi / 4 * 1.75**2
    out, e = ["G21", "G90", "M82", "G92 E0"], 0.0
    for k, y in enumerate(lanes):
        row = min(int(round((y - y0) / zmap.spacing_mm)), zmap.shape[0] - 1)
        cols = np.clip(np.round((xs - x0) / zmap.spacing_mm).astype(int), 0, zmap.shape[1] - 1)
        z = zmap.z[row, cols]
        order = range(xs.size) if k % 2 == 0 else range(xs.size - 1, -1, -1)
        first = True
        prev = None
        for j in order:
            if first:
                out.append(f"G0 X{xs[j]:.3f} Y{y:.3f} Z{z[j]:.3f}")
                first = False
            else:
                e += area * math.dist(prev, (xs[j], y, z[j])) / fil
                out.append(f"G1 X{xs[j]:.3f} Y{y:.3f} Z{z[j]:.3f} E{e:.5f}")
            prev = (xs[j], y, z[j])
    return "\n".join(out) + "\n"


def diagonal_gcode(zmap, n_moves: int) -> str:
    """``n_moves`` extruding moves from corner to corner of the Z-map's box and back, above its highest point."""
    x0, x1, y0, y1 = zmap.extent_mm
    top = float(np.nanmax(zmap.z)) + 0.2
    fil = math.pi / 4 * 1.75**2
    de = bead_area_mm2(0.45, 0.2) * math.hypot(x1 - x0, y1 - y0) / fil
    out = ["G21", "G90", "M83", f"G0 X{x0:.3f} Y{y0:.3f} Z{top:.3f}"]
    for k in range(n_moves):
        x, y = (x1, y1) if k % 2 == 0 else (x0, y0)
        out.append(f"G1 X{x:.3f} Y{y:.3f} Z{top + 0.01 * (k + 1):.3f} E{de:.5f}")
    return "\n".join(out) + "\n"


def time_file(path, zmap, params):
    t0 = time.perf_counter()
    moves = read_gcode(path)
    t1 = time.perf_counter()
    beads = beads_from_moves(moves, params)
    rasterise(beads, zmap)
    t2 = time.perf_counter()
    check_collisions(moves, beads, zmap.shape, zmap.spacing_mm, shift_mm(params), Nozzle())
    t3 = time.perf_counter()
    simulate(moves, zmap, params)
    t4 = time.perf_counter()
    return moves, t1 - t0, t2 - t1, t3 - t2, t4 - t3


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sizes", default="10000,100000,300000", help="extruding moves per synthetic file")
    p.add_argument("--diagonals", default="1000,4000", help="moves per file of corner-to-corner diagonals")
    p.add_argument("--gcode", help="also time this G-code file")
    p.add_argument("--surface", default=SURFACE, help="Z-map for --gcode (default: the shared dome)")
    p.add_argument("--offset", default="0,0", help="G-code X,Y of grid node (0,0) for --gcode")
    p.add_argument("--z-offset", type=float, default=0.0, help="G-code Z of design height 0 for --gcode")
    args = p.parse_args(argv)
    print_machine()
    zmap = load_zmap(SURFACE)
    params = SimulationParams(bead_width_mm=0.45)
    # Compile (or load from the numba cache) outside the timings.
    with tempfile.TemporaryDirectory() as tmp:
        warm = os.path.join(tmp, "warm.gcode")
        with open(warm, "w") as fh:
            fh.write(raster_gcode(zmap, 100))
        time_file(warm, zmap, params)
        rows = []
        for n in (int(v) for v in args.sizes.split(",")):
            path = os.path.join(tmp, f"raster_{n}.gcode")
            with open(path, "w") as fh:
                fh.write(raster_gcode(zmap, n))
            rows.append(("synthetic raster, dome", os.path.getsize(path), *time_file(path, zmap, params)))
        for n in (int(v) for v in args.diagonals.split(",") if v):
            path = os.path.join(tmp, f"diagonals_{n}.gcode")
            with open(path, "w") as fh:
                fh.write(diagonal_gcode(zmap, n))
            rows.append(("diagonals, dome's box", os.path.getsize(path), *time_file(path, zmap, params)))
        if args.gcode:
            gz = load_zmap(args.surface)
            ox, oy = (float(v) for v in args.offset.split(","))
            gp = SimulationParams(offset_mm=(ox, oy), z_offset_mm=args.z_offset)
            rows.append((os.path.basename(args.gcode), os.path.getsize(args.gcode), *time_file(args.gcode, gz, gp)))
    print(f"{'file':<28} {'MB':>6} {'moves':>8} {'extruding':>9} {'read s':>7} {'beads s':>8} "
          f"{'collisions s':>12} {'simulate s':>10} {'total s':>8} {'moves/s':>8} {'bead mm/s':>10}")
    for name, size, moves, t_read, t_beads, t_coll, t_sim in rows:
        total = t_read + t_sim
        bead_mm = float(moves.length_3d_mm[moves.extruding].sum())
        print(f"{name:<28} {size / 1e6:>6.1f} {len(moves):>8} {int(moves.extruding.sum()):>9} {t_read:>7.2f} "
              f"{t_beads:>8.2f} {t_coll:>12.2f} {t_sim:>10.2f} {total:>8.2f} {len(moves) / total:>8.0f} "
              f"{bead_mm / total:>10.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
