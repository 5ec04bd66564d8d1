"""The whole-part tuner against a Latin-hypercube grid over the same parameters, one simulator, one time model.

    python experiments/tune_whole_part.py [--parts dome wave saddle terrain dome-stl] [--printers ender3 mk3s]
                                          [--points 12] [--crop-mm 20] [--quality normal] [--seed 0]
                                          [--out experiments/results]

Parts (``--parts``): the shipped Z-maps ``dome``, ``wave`` and ``saddle`` (``examples/*.npy``, 0.1 mm), the shipped
mesh ``dome-stl`` (``examples/dome.stl``, its top envelope at 0.1 mm: faceted), and ``terrain``, a random smooth
tile of :func:`envs.surfaces.random_surface` (``--seed``; bumps, waves and ridges, slopes <= 35 deg). Each is the
central ``--crop-mm`` square of the surface (default 20 mm, a quarter of the shipped parts' area: one slice, G-code,
time and simulation takes about 7 s instead of 24 s on this machine's two shared cores, so that a grid fits).

For each part and printer (``--printers``: the printer's motion limits, z-hop, feeds per feature within its
speed and hotend flow limits and its flow for the tuner, as ``slice --printer P`` without ``--feed``; the point
tip, ``slice``'s default), every setting is measured the same way (:func:`optim.part_time.measure`:
``slice_part`` -> the G-code writer with the printer's start and end code ->
:func:`nozzlepath.gcode.motion.estimate_gcode` for the time and :func:`nozzlepath.sim.simulate.simulate` for the
top interior RMS and p99):

* tuner: :func:`optim.part_tune.tune_part` (one reference slice at ``slice``'s defaults, the GP) and
  :func:`optim.part_tune.verify_part` (the choice sliced and measured; refits and re-solves where it misses the
  target or its predicted RMS by more than 10 %); its wall time includes every slice it made;
* grid: ``--points`` settings of a scrambled Latin hypercube (``scipy.stats.qmc.LatinHypercube``, ``--seed``) over
  the tuner's seven parameters, in the box the GP searches: shells 1-4, body layer 0.07-0.25 mm (0.75 x the bore
  minus the thinnest bead), skin 0.07-0.15 mm, the lowest shell's thickest bead from the body layer plus the
  thinnest bead up to 0.3 mm, the top gap 0.5-1 x (width - skin), top tol 0.001-0.02 mm (log-uniform) and
  lambda_max 0.5-2 mm. A setting is feasible when its measured top interior RMS and p99 meet the tuner's targets
  (``--quality``'s RMS, p99 2.5 x it); the grid's best is its fastest feasible setting.

Reported per part and printer: the tuner's measured time against the grid's best feasible time (target: within
5 %), the tuner's wall time as a share of the grid's, the tuner's predicted against measured time and RMS for its
first solve (the error model's prior, constants measured on the shipped dome) and for the reported choice (refitted
on this part's slices), and ``slice``'s defaults (the reference slice). Writes ``tune_whole_part.{md,json,cmd}``
under ``--out`` (``tune_whole_part_QUALITY.*`` for another ``--quality``), again after every part and printer.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import shlex
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import cvxpy  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.stats import qmc  # noqa: E402

import nozzlepath  # noqa: E402
from envs.surfaces import SurfaceSpec, random_surface  # noqa: E402
from nozzlepath.cli.printer_args import profile_feeds  # noqa: E402
from nozzlepath.cli.slice import DEFAULT_MACHINE  # noqa: E402
from nozzlepath.cspace.nozzle import Nozzle  # noqa: E402
from nozzlepath.errors import NozzlePathError  # noqa: E402
from nozzlepath.fileio import write_text_atomic  # noqa: E402
from nozzlepath.gcode.printer import builtin_names, builtin_printer  # noqa: E402
from nozzlepath.paths.part.slice_params import QUALITY_RMS_MM, SliceParams  # noqa: E402
from nozzlepath.surface.load import load_surface  # noqa: E402
from nozzlepath.surface.zmap import ZMap  # noqa: E402
from optim.part_model import MAX_LAYER_SHARE  # noqa: E402
from optim.part_time import measure  # noqa: E402
from optim.part_tune import PartTuneParams, tune_part, verify_part  # noqa: E402

PARTS = {"dome": "examples/dome.npy", "wave": "examples/wave.npy", "saddle": "examples/saddle.npy",
         "terrain": None, "dome-stl": "examples/dome.stl"}
SPACING_MM = 0.1
#: The grid's box beyond the GP's own bounds: the thickest skin and the largest step tried, the tol range.
SKIN_RANGE_MM, TOL_RANGE_MM, LAMBDA_RANGE_MM, GAP_SHARE = (0.07, 0.15), (0.001, 0.02), (0.5, 2.0), (0.5, 1.0)


def cropped(zmap: ZMap, size_mm: float) -> ZMap:
    """The central ``size_mm`` square of ``zmap`` (the whole of it where it is smaller)."""
    n = int(round(size_mm / zmap.spacing_mm)) + 1
    ny, nx = zmap.shape
    i0, j0 = max(0, (ny - n) // 2), max(0, (nx - n) // 2)
    return ZMap(np.array(zmap.z[i0:i0 + n, j0:j0 + n]), zmap.spacing_mm)


def load_part(name: str, crop_mm: float, seed: int) -> ZMap:
    if name == "terrain":
        return random_surface(np.random.default_rng(seed), SurfaceSpec(size_mm=crop_mm, spacing_mm=SPACING_MM))
    return cropped(load_surface(os.path.join(ROOT, PARTS[name]), spacing_mm=SPACING_MM), crop_mm)


def grid_params(base: SliceParams, tune: PartTuneParams, u) -> SliceParams:
    """The slice parameters of one point ``u`` (7 numbers in [0, 1)) of the unit hypercube, in the GP's box."""
    min_bead = base.stair.min_bead_mm
    shells = tune.shells[min(int(u[0] * len(tune.shells)), len(tune.shells) - 1)]
    top_layer = MAX_LAYER_SHARE * tune.nozzle_mm
    layer = tune.min_layer_mm + u[1] * (top_layer - min_bead - tune.min_layer_mm)
    skin = SKIN_RANGE_MM[0] + u[2] * (SKIN_RANGE_MM[1] - SKIN_RANGE_MM[0])
    low = max(layer + min_bead, skin)
    max_bead = low + u[3] * (top_layer - low)
    gap = (GAP_SHARE[0] + u[4] * (GAP_SHARE[1] - GAP_SHARE[0])) * (base.layers.width_mm - skin)
    tol = math.exp(math.log(TOL_RANGE_MM[0]) + u[5] * math.log(TOL_RANGE_MM[1] / TOL_RANGE_MM[0]))
    lam = LAMBDA_RANGE_MM[0] + u[6] * (LAMBDA_RANGE_MM[1] - LAMBDA_RANGE_MM[0])
    stair = dataclasses.replace(base.stair, layer_mm=layer, skin_layers=shells, skin_mm=skin, max_bead_mm=max_bead)
    return dataclasses.replace(base, stair=stair, top_gap_mm=gap, top_tol_mm=tol, lambda_max_mm=lam)


def setting(sp: SliceParams) -> dict:
    s = sp.stair
    return {"skin_layers": s.skin_layers, "layer_height_mm": s.layer_mm, "skin_height_mm": s.skin_mm,
            "max_bead_height_mm": s.max_bead_mm, "top_gap_mm": sp.top_gap_mm, "top_tol_mm": sp.top_tol_mm,
            "lambda_max_mm": sp.lambda_max_mm}


def run_tuner(zmap, nozzle, printer, machine, base, tune) -> dict:
    t0 = time.perf_counter()
    result = tune_part(zmap, nozzle, printer, machine, tune, base=base)
    check = verify_part(result, zmap, nozzle, printer, machine)
    wall = time.perf_counter() - t0
    sol, m, ref = check.result.solution, check.measured, result.calibration.measured
    first = check.history[0]
    return {"wall_s": wall, "slices": 1 + len(check.history), "setting": setting(check.result.slice_params),
            "predicted_time_s": sol.time_s, "measured_time_s": m.time_s, "predicted_rms_mm": sol.rms_mm,
            "measured_rms_mm": m.rms_mm, "measured_p99_mm": m.p99_mm, "targets_met": not check.missed(),
            "first": first, "rounds": list(check.history), "active": list(sol.active),
            "defaults": {"time_s": ref.time_s, "rms_mm": ref.rms_mm, "p99_mm": ref.p99_mm}}


def run_grid(zmap, nozzle, printer, machine, base, tune, points) -> tuple[list, float]:
    rows, wall = [], 0.0
    for u in points:
        sp = grid_params(base, tune, u)
        t0 = time.perf_counter()
        row = {"setting": setting(sp)}
        try:
            m = measure(zmap, nozzle, sp, machine, printer)
        except NozzlePathError as exc:
            row.update(error=f"{type(exc).__name__}: {exc}", feasible=False)
        else:
            row.update(time_s=m.time_s, rms_mm=m.rms_mm, p99_mm=m.p99_mm,
                       feasible=bool(m.rms_mm <= tune.rms_mm and m.p99_mm <= tune.p99_mm))
        row["wall_s"] = time.perf_counter() - t0
        wall += row["wall_s"]
        rows.append(row)
    return rows, wall


def compare(name, zmap, printer_name, rms_mm, points, log) -> dict:
    printer = builtin_printer(printer_name)
    base = SliceParams(z_hop_mm=printer.z_hop_mm)
    machine = profile_feeds(DEFAULT_MACHINE, printer, base)  # measure re-derives them for each setting's beads
    tune = PartTuneParams.for_printer(printer, rms_mm)
    nozzle = Nozzle()
    row = {"part": name, "printer": printer_name, "shape": list(zmap.shape)}
    try:
        row["tuner"] = run_tuner(zmap, nozzle, printer, machine, base, tune)
    except NozzlePathError as exc:
        row["tuner"] = {"error": f"{type(exc).__name__}: {exc}"}
    log(f"{name} {printer_name} tuner: {json.dumps({k: v for k, v in row['tuner'].items() if k != 'rounds'})}")
    row["grid"], row["grid_wall_s"] = run_grid(zmap, nozzle, printer, machine, base, tune, points)
    feasible = [g for g in row["grid"] if g["feasible"]]
    row["grid_best"] = min(feasible, key=lambda g: g["time_s"]) if feasible else None
    t = row["tuner"]
    if row["grid_best"] is not None and "measured_time_s" in t:
        row["time_vs_grid"] = t["measured_time_s"] / row["grid_best"]["time_s"]
    if "wall_s" in t:
        row["wall_share"] = t["wall_s"] / row["grid_wall_s"]
    log(f"{name} {printer_name} grid: {len(feasible)}/{len(points)} feasible, best "
        f"{row['grid_best'] and row['grid_best']['time_s']}, {row['grid_wall_s']:.0f} s")
    return row


def fmt(v, digits=4) -> str:
    return "-" if v is None else f"{v:.{digits}f}" if isinstance(v, float) else str(v)


def pct(a, b) -> str:
    return "-" if a is None or b is None or not b else f"{100.0 * (a - b) / b:+.1f} %"


def markdown(rows, meta) -> str:
    out = ["# The whole-part tuner against a Latin-hypercube grid", "",
           f"`{meta['command']}`", "",
           f"Central {meta['crop_mm']:g} mm square of each part at 0.1 mm, point tip, the profile's feeds per "
           f"feature (as `slice --printer P` prints without `--feed`); target top interior RMS {meta['rms_mm']:g} mm "
           f"(`--quality {meta['quality']}`), p99 {2.5 * meta['rms_mm']:g} mm; {meta['points']} grid points per "
           "part and printer (a small grid: 7 parameters). Times: the motion model (Klipper's planner) under the "
           "profile's limits. Wall times on 2 shared cores (nice 10): noisy.", "",
           "| part | printer | tuner time s | grid best s | tuner / grid | feasible | tuner RMS mm | slices | "
           "tuner wall / grid wall | defaults s / RMS |",
           "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        t, b = r["tuner"], r["grid_best"]
        nf = sum(g["feasible"] for g in r["grid"])
        if "error" in t:
            out.append(f"| {r['part']} | {r['printer']} | refused: {t['error']} | {fmt(b and b['time_s'], 0)} | - | "
                       f"{nf}/{len(r['grid'])} | - | - | - | - |")
            continue
        d = t["defaults"]
        out.append(
            f"| {r['part']} | {r['printer']} | {t['measured_time_s']:.0f} | {fmt(b and b['time_s'], 0)} | "
            f"{fmt(r.get('time_vs_grid'), 3)} | {nf}/{len(r['grid'])} | {t['measured_rms_mm']:.4f}"
            f"{'' if t['targets_met'] else ' (missed)'} | {t['slices']} | {fmt(r.get('wall_share'), 2)} | "
            f"{d['time_s']:.0f} / {d['rms_mm']:.4f} |")
    out += ["", "Predicted against measured (first solve: the error model's prior, constants measured on the "
            "shipped dome; reported: the choice after refits on this part's slices):", "",
            "| part | printer | first: RMS pred / meas | first: time pred / meas | reported: RMS pred / meas | "
            "reported: time pred / meas | choice |",
            "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        t = r["tuner"]
        if "error" in t:
            continue
        f, s = t["first"], t["setting"]
        out.append(
            f"| {r['part']} | {r['printer']} | {f['predicted_rms_mm']:.4f} / {f['measured_rms_mm']:.4f} "
            f"({pct(f['predicted_rms_mm'], f['measured_rms_mm'])}) | {f['predicted_time_s']:.0f} / "
            f"{f['measured_time_s']:.0f} ({pct(f['predicted_time_s'], f['measured_time_s'])}) | "
            f"{t['predicted_rms_mm']:.4f} / {t['measured_rms_mm']:.4f} "
            f"({pct(t['predicted_rms_mm'], t['measured_rms_mm'])}) | {t['predicted_time_s']:.0f} / "
            f"{t['measured_time_s']:.0f} ({pct(t['predicted_time_s'], t['measured_time_s'])}) | "
            f"{s['skin_layers']} x {s['skin_height_mm']:.3f} mm, layers {s['layer_height_mm']:.3f}, gap "
            f"{s['top_gap_mm']:.3f}, tol {s['top_tol_mm']:.4f} |")
    out += ["", "Versions: " + ", ".join(f"{k} {v}" for k, v in meta["versions"].items()), ""]
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--parts", nargs="+", default=list(PARTS), choices=tuple(PARTS))
    ap.add_argument("--printers", nargs="+", default=["ender3", "mk3s"], choices=builtin_names())
    ap.add_argument("--points", type=int, default=12, help="grid points per part and printer (default 12)")
    ap.add_argument("--crop-mm", type=float, default=20.0, help="side of the central square sliced (default 20)")
    ap.add_argument("--quality", default="normal", choices=tuple(QUALITY_RMS_MM))
    ap.add_argument("--seed", type=int, default=0, help="the terrain's and the hypercube's seed (default 0)")
    ap.add_argument("--out", default=os.path.join(ROOT, "experiments", "results"))
    args = ap.parse_args(argv)
    if args.points < 1 or not args.crop_mm > 0:
        ap.error("--points must be >= 1 and --crop-mm > 0")
    rms_mm = QUALITY_RMS_MM[args.quality]
    points = qmc.LatinHypercube(d=7, seed=args.seed).random(args.points)
    tree = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT).stdout
    command = shlex.join(["python", "experiments/tune_whole_part.py", *(argv if argv is not None else sys.argv[1:])])
    meta = {"command": command, "crop_mm": args.crop_mm, "quality": args.quality, "rms_mm": rms_mm,
            "points": args.points, "seed": args.seed,
            "versions": {"nozzlepath": f"{nozzlepath.__version__} ({tree.strip()})",
                         "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
                         "cvxpy": cvxpy.__version__}}
    base = os.path.join(args.out, "tune_whole_part" + ("" if args.quality == "normal" else "_" + args.quality))
    os.makedirs(args.out, exist_ok=True)
    started = time.perf_counter()

    def log(text):
        print(f"[{time.perf_counter() - started:6.0f} s] {text}", file=sys.stderr, flush=True)

    rows = []
    for name in args.parts:
        zmap = load_part(name, args.crop_mm, args.seed)
        for printer in args.printers:
            rows.append(compare(name, zmap, printer, rms_mm, points, log))
            meta["wall_s"] = time.perf_counter() - started
            write_text_atomic(base + ".json", json.dumps({"rows": rows, **meta}, indent=1) + "\n")
            write_text_atomic(base + ".md", markdown(rows, meta))
            write_text_atomic(base + ".cmd", command + "\n")
    print(markdown(rows, meta))
    return 0


if __name__ == "__main__":
    sys.exit(main())
