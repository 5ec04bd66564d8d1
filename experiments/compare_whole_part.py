"""Whole parts: PrusaSlicer's planar part against ``nozzlepath slice``, with one simulator and one time model.

    python experiments/compare_whole_part.py [SURFACE.npy ...] [--layers 0.2 0.1 0.05] [--out experiments/results]

Each part is the solid between the bed (z = 0) and the surface S: the shared dome, wave and saddle
(``examples/``) and a mesh-like part (``faceted``: a low-poly icosphere, 32 mm across and flattened, whose
top envelope nozzlepath's mesh input reads at 0.1 mm, cut to the round top a 40 deg cone reaches: a 29 mm
round part with a 5.7 mm wall and a faceted top up to 8 mm). PrusaSlicer slices the Z-map's own watertight
solid (:func:`nozzlepath.surface.stl.write_zmap_stl`, bottom at z = 0) at each ``--layers`` height with the
body ``nozzlepath slice`` builds by default, as far as its CLI allows: ``--perimeters 2 --fill-density 15%
--fill-pattern rectilinear --bottom-solid-layers 3``
(its top solid layers and everything else its defaults, first layer 0.2 mm, centred at 100,100).
``nozzlepath slice`` runs with its defaults (``--offset 50,50`` to place it). Every file is measured the
same way:

* top surface: :func:`nozzlepath.sim.simulate.simulate` on the design's grid (interior 1 mm in from the
  edge), RMS and p99 of |H - S|;
* extruded length and moves (extruding / all), the simulator's collision count (every move against the
  material laid before it, default nozzle: point tip, 40 deg, 2 mm cone) and its over-fill share;
* print time: :func:`nozzlepath.gcode.motion.estimate_gcode` (Klipper's planner, move for move) under the
  limits of the ``generic-marlin`` profile for every file, PrusaSlicer's included (its own estimate is in
  the JSON for reference);
* slicing time: wall seconds of the slicer's command on this machine (2 shared cores: noisy).

Targets (issue 10): nozzlepath's whole part at or below a third of PrusaSlicer 0.05 mm's top RMS, in at most
1.25x the print time of PrusaSlicer's 0.2 mm part. Writes ``compare_whole_part.{md,json,cmd}`` under ``--out``.
Without ``prusa-slicer`` on PATH it says how to install it and writes nothing; rows whose slicer fails are
written with the error instead of numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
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
from experiments.compare_planar import CENTRE_MM, prusa_frame, prusa_version, run_timed  # noqa: E402
from nozzlepath.fileio import write_text_atomic  # noqa: E402
from nozzlepath.gcode.motion import estimate_gcode  # noqa: E402
from nozzlepath.gcode.printer import resolve_printer  # noqa: E402
from nozzlepath.gcode.read import parse_gcode  # noqa: E402
from nozzlepath.sim.simulate import SimulationParams, simulate  # noqa: E402
from nozzlepath.surface.stl import write_zmap_stl  # noqa: E402
from nozzlepath.surface.zmap import ZMap, load_zmap  # noqa: E402

PRUSA_BODY = ("--perimeters", "2", "--fill-density", "15%", "--fill-pattern", "rectilinear",
              "--bottom-solid-layers", "3")
SLICE_OFFSET_MM = (50.0, 50.0)
TIME_PROFILE = "generic-marlin"
SURFACES = ("examples/dome.npy", "examples/wave.npy", "examples/saddle.npy")


def faceted_part(work: str) -> ZMap:
    """A mesh-like part: a low-poly icosphere (radius 16 mm, 320 faces) flattened to a quarter, read through
    nozzlepath's mesh input at 0.1 mm (its top envelope, dropped onto the bed), cut to the 0.9 R round top
    whose slopes a 40 deg cone reaches: a round part with a 5.7 mm wall and a faceted top up to 8 mm."""
    import trimesh

    from nozzlepath.surface.load import load_surface

    radius = 16.0
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    sphere.apply_scale((1.0, 1.0, 0.25))
    path = os.path.join(work, "faceted.stl")
    sphere.export(path)
    top = load_surface(path, spacing_mm=0.1)
    rows, cols = np.nonzero(top.mask)
    ci, cj = (rows.min() + rows.max()) / 2, (cols.min() + cols.max()) / 2
    i, j = np.mgrid[0:top.shape[0], 0:top.shape[1]]
    inside = np.hypot(i - ci, j - cj) * top.spacing_mm <= 0.9 * radius
    return ZMap(np.where(inside, top.z, np.nan), top.spacing_mm)


def print_time_s(text: str, limits) -> float:
    est = estimate_gcode(text, limits)
    return float(np.sum(est.move_time_s) + est.dwell_s)


def prusa_estimate(text: str) -> str | None:
    m = re.search(r"estimated printing time \(normal mode\) = (.+)", text)
    return m.group(1).strip() if m else None


def measure(name, method, gcode_path, zmap, params, slice_s, command, limits):
    with open(gcode_path, encoding="utf-8", errors="replace") as f:
        text = f.read()
    moves = parse_gcode(text, source=gcode_path)
    t0 = time.perf_counter()
    rep = simulate(moves, zmap, params).report
    sim_s = time.perf_counter() - t0
    c = rep["collisions"]
    return {
        "surface": name, "method": method,
        "interior_rms_mm": rep["interior"]["rms_mm"], "interior_p99_mm": rep["interior"]["p99_abs_mm"],
        "interior_uncovered_share": rep["interior"]["uncovered_share"],
        "extruded_length_mm": rep["moves"]["extruded_length_mm"], "extruding_moves": rep["moves"]["extruding"],
        "moves": rep["moves"]["total"], "filament_mm": rep["bead"]["filament_mm"],
        "print_time_s": print_time_s(text, limits), "slicer_estimate": prusa_estimate(text),
        "slice_s": slice_s, "simulate_s": sim_s,
        "collisions": c["collisions"], "worst_collision": c["worst"],
        "overfill_area_share": c["overfill"]["area_share"], "overfill_worst_share": c["overfill"]["worst_share"],
        "command": command,
    }


def compare(name, zmap, surface_path, args, prusa, work, limits, rows, log):
    stl = os.path.join(work, f"{name}.stl")
    bottom = write_zmap_stl(stl, zmap, base_mm=float(np.nanmin(zmap.z)))  # the solid from the bed up
    frame = prusa_frame(zmap, bottom)
    for layer in args.layers:
        g = os.path.join(work, f"{name}_prusa_{layer}.gcode")
        cmd = [prusa, "--export-gcode", "--layer-height", f"{layer}", "--first-layer-height", "0.2", *PRUSA_BODY,
               "--center", f"{CENTRE_MM[0]:g},{CENTRE_MM[1]:g}", "-o", g, stl]
        method = f"PrusaSlicer {layer} mm layers"
        rows.append(run_row(name, method, cmd, g, zmap, frame, limits, "prusa-slicer " + shlex.join(cmd[1:-3])))
        log(rows[-1])
    g = os.path.join(work, f"{name}_slice.gcode")
    cmd = [sys.executable, "-m", "nozzlepath", "slice", surface_path, "-o", g, "--quiet",
           "--offset", ",".join(f"{v:g}" for v in SLICE_OFFSET_MM)]
    params = SimulationParams(offset_mm=SLICE_OFFSET_MM)
    rows.append(run_row(name, "nozzlepath slice defaults", cmd, g, zmap, params, limits,
                        "nozzlepath slice SURFACE " + shlex.join(cmd[7:])))
    log(rows[-1])


def run_row(name, method, cmd, gcode_path, zmap, params, limits, command):
    try:
        slice_s = run_timed(cmd)
        return measure(name, method, gcode_path, zmap, params, slice_s, command, limits)
    except (RuntimeError, subprocess.TimeoutExpired, nozzlepath.NozzlePathError) as exc:
        return {"surface": name, "method": method, "error": str(exc).strip().splitlines()[-1][:300],
                "command": command}


def fmt(v, digits=4):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def verdicts(rows) -> list[str]:
    out = []
    for name in dict.fromkeys(r["surface"] for r in rows):
        by = {r["method"]: r for r in rows if r["surface"] == name}
        ours, fine, coarse = (by.get(k) for k in ("nozzlepath slice defaults", "PrusaSlicer 0.05 mm layers",
                                                   "PrusaSlicer 0.2 mm layers"))
        if not ours or "error" in ours:
            out.append(f"- {name}: no nozzlepath slice result ({(ours or {}).get('error', 'not run')}): "
                       f"both targets unmeasured.")
            continue
        parts = []
        if fine and "error" not in fine:
            ratio = ours["interior_rms_mm"] / fine["interior_rms_mm"]
            parts.append(f"top RMS {ours['interior_rms_mm']:.4f} mm = {ratio:.2f}x PrusaSlicer 0.05 mm's "
                         f"{fine['interior_rms_mm']:.4f} (target <= 0.33x: {'met' if ratio <= 1 / 3 else 'NOT met'})")
        if coarse and "error" not in coarse:
            ratio = ours["print_time_s"] / coarse["print_time_s"]
            parts.append(f"print time {ours['print_time_s'] / 60:.1f} min = {ratio:.2f}x PrusaSlicer 0.2 mm's "
                         f"{coarse['print_time_s'] / 60:.1f} min (target <= 1.25x: "
                         f"{'met' if ratio <= 1.25 else 'NOT met'})")
        parts.append(f"{ours['collisions']} collisions")
        out.append(f"- {name}: " + "; ".join(parts) + ".")
    return out


def markdown(rows, versions, command) -> str:
    head = ("| part | method | top RMS mm | top p99 mm | extruded m | extruding / all moves | print time min | "
            "slice s | collisions | over-filled area |")
    lines = ["# Whole part: PrusaSlicer planar against nozzlepath slice", "", f"Command: `{command}`", "",
             head, "|---" * 10 + "|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['surface']} | {r['method']} | failed: {r['error']} | | | | | | | |")
            continue
        lines.append(
            f"| {r['surface']} | {r['method']} | {fmt(r['interior_rms_mm'])} | {fmt(r['interior_p99_mm'], 3)} | "
            f"{r['extruded_length_mm'] / 1000:.1f} | {r['extruding_moves']} / {r['moves']} | "
            f"{r['print_time_s'] / 60:.1f} | {r['slice_s']:.1f} | {r['collisions']} | "
            f"{100 * r['overfill_area_share']:.1f} % |")
    lines += ["", "Targets:", "", *verdicts(rows), "",
              f"Print time: `nozzlepath.gcode.motion.estimate_gcode` under the `{TIME_PROFILE}` profile's limits for "
              "every file. Collisions: `nozzlepath simulate`'s check (default nozzle: point tip, 40 deg, 2 mm cone; "
              "tol 0.01 mm, travel clearance 0). Over-filled area: share of the covered part whose plastic exceeds its "
              "layers' room by over 50 %. Times are wall clock on 2 shared cores.", "",
              "Versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()), ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("surfaces", nargs="*", default=list(SURFACES), help="Z-maps (.npy, 0.1 mm)")
    ap.add_argument("--layers", type=float, nargs="+", default=[0.2, 0.1, 0.05], help="PrusaSlicer layer heights")
    ap.add_argument("--no-mesh", action="store_true", help="leave out the faceted mesh part")
    ap.add_argument("--out", default=os.path.join(ROOT, "experiments", "results"))
    args = ap.parse_args(argv)
    prusa = shutil.which("prusa-slicer")
    if prusa is None:
        print("compare_whole_part: prusa-slicer is not on PATH; install it with `apt-get install -y "
              "--no-install-recommends prusa-slicer` (Debian/Ubuntu) or the AppImage from prusa3d.com", file=sys.stderr)
        return 2
    limits = resolve_printer(TIME_PROFILE).limits
    tree = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT).stdout
    versions = {"nozzlepath": f"{nozzlepath.__version__} ({tree.strip()})", "PrusaSlicer": prusa_version(prusa),
                "python": platform.python_version(), "numpy": np.__version__}
    rows: list[dict] = []

    def log(row):
        print(json.dumps({k: row.get(k) for k in ("surface", "method", "interior_rms_mm", "print_time_s", "collisions",
                                                  "error")}), file=sys.stderr, flush=True)

    with tempfile.TemporaryDirectory() as work:
        parts = [(os.path.splitext(os.path.basename(p))[0], p) for p in args.surfaces]
        if not args.no_mesh:
            zmap = faceted_part(work)
            parts.append(("faceted", os.path.join(work, "faceted.npy")))
            np.save(parts[-1][1], zmap.z)
        for name, path in parts:
            compare(name, load_zmap(path), path, args, prusa, work, limits, rows, log)
    command = shlex.join(["python", "experiments/compare_whole_part.py", *(argv if argv is not None else sys.argv[1:])])
    os.makedirs(args.out, exist_ok=True)
    base = os.path.join(args.out, "compare_whole_part")
    write_text_atomic(base + ".json", json.dumps({"rows": rows, "versions": versions, "command": command}, indent=1)
                      + "\n")
    write_text_atomic(base + ".md", markdown(rows, versions, command))
    write_text_atomic(base + ".cmd", command + "\n")
    print(markdown(rows, versions, command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
