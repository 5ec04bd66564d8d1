"""Planar slicing against nozzlepath's non-planar top pass, on the same part, with the same simulator.

    python experiments/compare_planar.py SURFACE.npy [SURFACE.npy ...] [--out experiments/results]

For each Z-map: write it as a watertight solid STL (surface on top, flat bottom ``--base`` mm below its
lowest point, vertical walls; :mod:`nozzlepath.surface.stl`), slice it with PrusaSlicer at each ``--layers``
height (first layer the same height, everything else PrusaSlicer's defaults, centred at 100,100),
plan it with ``nozzlepath plan`` (its defaults, then the "levers" settings below at each ``--angles``
feed direction), and simulate every G-code file on the design's grid with :func:`nozzlepath.sim.simulate`.
Writes ``compare_planar.csv`` (one row per method), ``compare_planar.md`` (the table, the alignment
check and the versions), ``compare_planar_<surface>.png`` (the error maps side by side) and
``compare_planar_<surface>_fall_line.png`` (the fall-line rows next to the best raster on their own
scale) and ``compare_planar.cmd`` (the command) under ``--out``.

Mapping PrusaSlicer's G-code back onto the grid: ``--center 100,100`` puts the centre of the part's
bounding box at XY (100, 100), so grid node (0, 0) is at G-code XY (100 - (nx - 1) h / 2, 100 - (ny - 1) h / 2)
for a full grid, and PrusaSlicer drops the part onto its bed, so design height z is at G-code Z = z - bottom.
The alignment is checked on a flat-topped part of the same grid (its top must come out level at
its design height, every interior node covered): the ``flat check`` row.

The levers: on a cross-slope of gradient m a level bead of width w at pick spacing s leaves H - S from
m (w/2 - s) to m w/2 (the uphill bead overhangs its neighbour), of RMS m sqrt((w - s)^2/4 + s^2/12),
smallest at s = 3w/4 (0.34 mm for the 0.45 mm bead): RMS m w / 4. A bead no taller than w - s leaves no
groove between neighbours, and a feed direction along the slope (or along lines the surface is
straight on) shrinks m and the chord error. So "levers" = ``--width 0.34 --extrusion bead
--bead-height 0.1`` at each feed angle. The tuner row asks ``python -m optim.tune`` (the cvxpy
geometric program) for its cheapest plan whose predicted cusp between beads stays within 0.03 mm,
over all feed angles, and simulates the G-code its ``--plan`` writes. The fall-line rows: ``--pattern
fall-line`` (its defaults: the bead model at 0.1 mm, tol 0.01) and ``--quality`` (the same at tol 0.003);
the tuner does not model the fall-line pattern (its program is over the raster's bands), so there is no
tuned fall-line row. The simulator's bead is 0.45 mm
wide for nozzlepath's files (PrusaSlicer's files carry their own ;WIDTH: annotations).

PrusaSlicer: ``apt-get install -y --no-install-recommends prusa-slicer`` (Debian/Ubuntu; these
results came from 2.5.0), or the AppImage from prusa3d.com with its folder on PATH. Without it the
experiment says so and writes nothing.
"""

from __future__ import annotations

import argparse
import csv
import io
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402

import nozzlepath  # noqa: E402
from nozzlepath.fileio import write_text_atomic  # noqa: E402
from nozzlepath.gcode.read import read_gcode  # noqa: E402
from nozzlepath.plot.simulate import plot_error_maps  # noqa: E402
from nozzlepath.sim.simulate import SimulationParams, simulate  # noqa: E402
from nozzlepath.surface.stl import write_zmap_stl  # noqa: E402
from nozzlepath.surface.zmap import ZMap, load_zmap  # noqa: E402

LEVERS = ("--width", "0.34", "--extrusion", "bead", "--bead-height", "0.1")
TUNER = ("--scallop", "0.03", "--angle", "auto", "--min-spacing", "0.1")
FALL_LINE = ("--pattern", "fall-line")
QUALITY = ("--quality",)
NOZZLEPATH_BEAD_WIDTH_MM = 0.45
CENTRE_MM = (100.0, 100.0)
COLUMNS = ("surface", "method", "interior_rms_mm", "interior_max_abs_mm", "interior_p99_abs_mm", "interior_mean_mm",
           "interior_volumetric_error_mm3", "interior_scallop_mm", "interior_uncovered_share", "top_surface_moves",
           "top_surface_length_mm", "extruding_moves", "bead_height_mm", "gcode_s", "simulate_s", "wall_s",
           "gcode_from")


def prusa_version(exe) -> str:
    out = subprocess.run([exe, "--help"], capture_output=True, text=True, timeout=120).stdout
    for line in out.splitlines():
        if line.startswith("PrusaSlicer-"):
            return line.split()[0]
    return "PrusaSlicer (unknown version)"


def prusa_frame(zmap: ZMap, bottom_mm: float) -> SimulationParams:
    """Where PrusaSlicer's ``--center`` and bed drop put grid node (0, 0) and design height 0."""
    rows, cols = np.nonzero(zmap.mask)
    x, y = zmap.x_mm, zmap.y_mm
    cx = (x[cols.min()] + x[cols.max()]) / 2
    cy = (y[rows.min()] + y[rows.max()]) / 2
    offset = (CENTRE_MM[0] - cx + zmap.origin_mm[0], CENTRE_MM[1] - cy + zmap.origin_mm[1])
    return SimulationParams(offset_mm=offset, z_offset_mm=-bottom_mm)


def run_timed(cmd, output=None) -> float:
    """Run ``cmd`` from the repository root; its wall seconds. ``output``: a list that gets its stdout."""
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=ROOT)
    if done.returncode != 0:
        raise RuntimeError(f"{shlex.join(cmd)} failed ({done.returncode}):\n{done.stderr[-2000:]}")
    if output is not None:
        output.append(done.stdout)
    return time.perf_counter() - t0


def measure(surface_name, method, gcode_path, zmap, params, gcode_s, gcode_from):
    t0 = time.perf_counter()
    result = simulate(read_gcode(gcode_path), zmap, params)
    sim_s = time.perf_counter() - t0
    rep = result.report
    m, mv = rep["interior"], rep["moves"]
    row = {
        "surface": surface_name, "method": method,
        "interior_rms_mm": m["rms_mm"], "interior_max_abs_mm": m["max_abs_mm"], "interior_p99_abs_mm": m["p99_abs_mm"],
        "interior_mean_mm": m["mean_mm"], "interior_volumetric_error_mm3": m["volumetric_error_mm3"],
        "interior_scallop_mm": m["scallop_mm"], "interior_uncovered_share": m["uncovered_share"],
        "top_surface_moves": mv["top_surface"], "top_surface_length_mm": mv["top_surface_length_mm"],
        "extruding_moves": mv["extruding"], "bead_height_mm": rep["bead"]["height_mm"],
        "gcode_s": gcode_s, "simulate_s": sim_s, "wall_s": gcode_s + sim_s, "gcode_from": gcode_from,
    }
    return row, result.error_mm


def compare_surface(path, args, prusa, work, rows, notes, log):
    name = os.path.splitext(os.path.basename(path))[0]
    zmap = load_zmap(path)
    stl = os.path.join(work, f"{name}.stl")
    bottom = write_zmap_stl(stl, zmap, base_mm=args.base)
    frame = prusa_frame(zmap, bottom)
    errors = {}
    # Alignment: a flat-topped part on the same grid, its top at the surface's highest point.
    flat = ZMap(np.where(zmap.mask, np.nanmax(zmap.z), np.nan), zmap.spacing_mm, zmap.origin_mm)
    flat_stl = os.path.join(work, f"{name}_flat.stl")
    flat_bottom = write_zmap_stl(flat_stl, flat, base_mm=args.base)
    layer0 = args.layers[0]
    g = os.path.join(work, f"{name}_flat.gcode")
    cmd = [prusa, "--export-gcode", "--layer-height", f"{layer0}", "--first-layer-height", f"{layer0}",
           "--center", f"{CENTRE_MM[0]:g},{CENTRE_MM[1]:g}", "-o", g, flat_stl]
    row, _ = measure(name, f"flat check, PrusaSlicer {layer0} mm", g, flat, prusa_frame(flat, flat_bottom),
                     run_timed(cmd), "prusa-slicer " + shlex.join(cmd[1:-3]))
    rows.append(row)
    log(row)
    for layer in args.layers:
        g = os.path.join(work, f"{name}_prusa_{layer}.gcode")
        cmd = [prusa, "--export-gcode", "--layer-height", f"{layer}", "--first-layer-height", f"{layer}",
               "--center", f"{CENTRE_MM[0]:g},{CENTRE_MM[1]:g}", "-o", g, stl]
        method = f"PrusaSlicer {layer} mm layers"
        row, err = measure(name, method, g, zmap, frame, run_timed(cmd), "prusa-slicer " + shlex.join(cmd[1:-3]))
        rows.append(row)
        errors[method] = (row, err)
        log(row)
    variants = [("nozzlepath plan defaults", ())]
    variants += [(f"nozzlepath levers, angle {a:g}", (*LEVERS, "--angle", f"{a:g}")) for a in args.angles]
    variants += [("nozzlepath fall-line defaults", FALL_LINE), ("nozzlepath plan --quality", QUALITY)]
    for method, extra in variants:
        g = os.path.join(work, f"{name}_np_{len(errors)}.gcode")
        # --printer none: the bare toolpath, grid node (0, 0) at G-code (0, 0), as the simulation maps it
        cmd = [sys.executable, "-m", "nozzlepath", "plan", path, "-o", g, "--quiet", "--printer", "none", *extra]
        params = SimulationParams(bead_width_mm=NOZZLEPATH_BEAD_WIDTH_MM)
        made_by = "nozzlepath plan SURFACE " + shlex.join(extra)
        row, err = measure(name, method, g, zmap, params, run_timed(cmd), made_by)
        rows.append(row)
        errors[method] = (row, err)
        log(row)
    if not args.no_tuner:
        g = os.path.join(work, f"{name}_tuned.gcode")
        cmd = [sys.executable, "-m", "optim.tune", path, "--plan", g, "--quiet", *TUNER]
        method = "optim.tune " + " ".join(TUNER)
        printed = []
        try:
            tune_s = run_timed(cmd, printed)
        except RuntimeError as exc:
            notes.append(f"{name}: the tuner found no plan: {str(exc).splitlines()[-1]}")
            print(notes[-1], file=sys.stderr)
        else:
            notes.append(f"{name}: the tuner's choice, as it prints it:\n\n```\n{printed[0].rstrip()}\n```")
            row, err = measure(name, method, g, zmap, SimulationParams(bead_width_mm=NOZZLEPATH_BEAD_WIDTH_MM),
                               tune_s, "python -m optim.tune SURFACE --plan GCODE " + shlex.join(TUNER))
            rows.append(row)
            errors[method] = (row, err)
            log(row)
    panels = {f"{k}\nRMS {r['interior_rms_mm']:.4f} mm, {r['top_surface_moves']} top moves": e
              for k, (r, e) in errors.items()}
    plot_error_maps(zmap, panels,
                    os.path.join(args.out, f"compare_planar_{name}.png"),
                    title=f"{name}: simulated top surface H - design S (interior metrics 1 mm in from the edge)")
    # the fall-line top next to the best raster (levers at its best angle), on their own colour scale
    rms = {k: r["interior_rms_mm"] for k, (r, _) in errors.items()}
    levers = min((k for k in errors if k.startswith("nozzlepath levers")), key=rms.get)
    pick = [levers, "nozzlepath fall-line defaults", "nozzlepath plan --quality"]
    label = {k: f"{k}\nRMS {r['interior_rms_mm']:.4f}, p99 {r['interior_p99_abs_mm']:.4f} mm, "
                f"{r['top_surface_moves']} top moves" for k, (r, _) in errors.items()}
    plot_error_maps(zmap, {label[k]: errors[k][1] for k in pick},
                    os.path.join(args.out, f"compare_planar_{name}_fall_line.png"), ncols=3,
                    title=f"{name}: H - S of the fall-line top and the best raster (colour scale: their largest p99)")


def fmt(v, digits=4):
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def markdown(rows, notes, versions, command) -> str:
    out = io.StringIO()
    out.write("# Planar slicing against nozzlepath's non-planar top pass\n\n")
    out.write(f"Command (from the repository root): `{command}`\n\n")
    out.write("Versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()) + "\n\n")
    out.write("Interior = nodes at least 1 mm from the part's edge. Top moves/length: the moves whose bead forms "
              "the simulated top surface somewhere on the part. Times: G-code (slicing or planning, wall clock, "
              "2 shared cores) and simulation.\n\n")
    head = ("surface", "method", "RMS mm", "p99 mm", "max mm", "mean mm", "vol. err mm^3", "scallop mm", "top moves",
            "top length mm", "extruding moves", "G-code s", "simulate s")
    keys = ("surface", "method", "interior_rms_mm", "interior_p99_abs_mm", "interior_max_abs_mm", "interior_mean_mm",
            "interior_volumetric_error_mm3", "interior_scallop_mm", "top_surface_moves", "top_surface_length_mm",
            "extruding_moves", "gcode_s", "simulate_s")
    out.write("| " + " | ".join(head) + " |\n|" + "---|" * len(head) + "\n")
    for r in rows:
        cells = []
        for k in keys:
            v = r[k]
            one_decimal = k in ("top_surface_length_mm", "gcode_s", "simulate_s", "interior_volumetric_error_mm3")
            cells.append(fmt(v, 1 if one_decimal else 4))
        out.write("| " + " | ".join(cells) + " |\n")
    for note in notes:
        out.write(f"\n{note}\n")
    return out.getvalue()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("surfaces", nargs="+", help="Z-maps (.npy, 0.1 mm spacing, or .npz)")
    p.add_argument("--out", default=os.path.join(ROOT, "experiments", "results"), help="results folder")
    p.add_argument("--layers", default="0.2,0.1,0.05", help="PrusaSlicer layer heights, mm (default 0.2,0.1,0.05)")
    p.add_argument("--angles", default="0,45,90", help="feed directions of the levers rows, degrees (default 0,45,90)")
    p.add_argument("--base", type=float, default=1.0, help="solid below the surface's lowest point, mm (default 1)")
    p.add_argument("--keep", metavar="DIR", help="keep the STL and G-code files in DIR")
    p.add_argument("--no-tuner", action="store_true", help="leave out the optim.tune row")
    args = p.parse_args(argv)
    args.layers = [float(v) for v in args.layers.split(",")]
    args.angles = [float(v) for v in args.angles.split(",")]
    prusa = shutil.which("prusa-slicer")
    if prusa is None:
        print("compare_planar: prusa-slicer is not on PATH, so there is no planar baseline; skipping. Install it "
              "with `apt-get install -y --no-install-recommends prusa-slicer` (Debian/Ubuntu) or put the "
              "PrusaSlicer AppImage's folder on PATH.", file=sys.stderr)
        return 0
    os.makedirs(args.out, exist_ok=True)
    git = ["git", "-C", ROOT]
    head = subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run([*git, "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                           text=True).stdout.strip()
    tree = f"git {head or 'unknown'}" + (", modified working tree" if dirty else "")
    versions = {"nozzlepath": f"{nozzlepath.__version__} ({tree})", "PrusaSlicer": prusa_version(prusa),
                "numpy": np.__version__, "python": platform.python_version()}
    rows, notes = [], []

    def log(r):
        print(f"{r['surface']:<8} {r['method']:<34} RMS {r['interior_rms_mm']:.4f}  max {r['interior_max_abs_mm']:.4f}"
              f"  top moves {r['top_surface_moves']:>6}  {r['wall_s']:.1f} s", file=sys.stderr, flush=True)

    with tempfile.TemporaryDirectory() as tmp:
        work = args.keep or tmp
        os.makedirs(work, exist_ok=True)
        for path in args.surfaces:
            compare_surface(path, args, prusa, work, rows, notes, log)
    command = "python experiments/compare_planar.py " + shlex.join(argv if argv is not None else sys.argv[1:])
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    write_text_atomic(os.path.join(args.out, "compare_planar.csv"), buf.getvalue())
    write_text_atomic(os.path.join(args.out, "compare_planar.md"), markdown(rows, notes, versions, command))
    write_text_atomic(os.path.join(args.out, "compare_planar.cmd"), command + "\n")
    print(markdown(rows, notes, versions, command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
