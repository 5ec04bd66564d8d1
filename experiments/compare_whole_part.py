"""Whole parts with each printer's real head: PrusaSlicer's planar part against ``nozzlepath slice``, one simulator.

    python experiments/compare_whole_part.py [--parts dome wave ...] [--printers ender3 mk3s]
                                             [--layers 0.2 0.1 0.05] [--out experiments/results]

Parts (``--parts``, default all but ``faceted``): the shipped Z-maps ``dome``, ``wave`` and ``saddle``
(``examples/*.npy``), the shipped STL ``dome-stl`` (``examples/dome.stl``), PrusaSlicer's gallery shapes
``sphere``, ``torus``, ``bunny``, ``cone`` and ``M3x10_screw`` (``/usr/share/PrusaSlicer/shapes``), ``faceted`` (a
low-poly icosphere, 32 mm across and flattened to a quarter, cut to the round top a 40 deg cone reaches: the
point-tip experiment of issue 10), or any surface file (its name is its stem). Each part is the solid between the
bed (z = 0) and its top envelope S as ``nozzlepath slice`` reads it (a mesh: its lowest point on the bed, at the
default 0.1 mm spacing), so both slicers print the same solid: PrusaSlicer slices that Z-map's watertight solid
(:func:`nozzlepath.surface.stl.write_zmap_stl`; a part whose envelope reaches the bed stands on a 0.01 mm base) at
each ``--layers`` height with the body ``nozzlepath slice`` builds by default, as far as its CLI allows:
``--perimeters 2 --fill-density 15% --fill-pattern rectilinear --bottom-solid-layers 3`` (first layer 0.2 mm,
everything else its defaults, ``--center 100,100``). ``nozzlepath slice PART --printer P --toolhead printer``
runs with the printer's defaults and head (its start and end code) and ``--offset`` putting the part where
PrusaSlicer puts it; its exit code, wall and CPU time, conformal share (``top_regions``) and self-check collisions
are recorded, and a refused file (exit 4: the self-check found collisions; or any other failure, a run past
15 min included) is a row with the slicer's message.

Every file of a printer is measured the same way, with that printer's head (``--printers``; ``none``: the paper's
point tip, timed under the ``generic-marlin`` limits):

* top surface: :func:`nozzlepath.sim.simulate.simulate` with the head (the tip face irons its fresh beads) on the
  design's grid, RMS and p99 of |H - S| over the interior (1 mm in from the edge), and over the interior of the
  conformal region: the nodes ``slice`` prints with shells, reproduced with
  :func:`nozzlepath.paths.part.regions.top_regions` on the design's C-space with the head, as ``slice`` computes it
  (``slice``'s default reach tolerance and bead width; its share is checked against the slice report's);
* collisions: the simulator's check of every move against the material laid before it, with the full head
  (tol 0.01 mm, ``slice``'s), and its over-fill share;
* print time: :func:`nozzlepath.gcode.motion.estimate_gcode` (Klipper's planner, move for move) under the
  printer profile's limits for every file, PrusaSlicer's included; any ``M204`` / ``SET_VELOCITY_LIMIT`` line is
  left out of both files first, so that both run under the profile's acceleration (the count is in the JSON);
* slicing time: wall seconds of the slicer's command on this machine (2 shared cores: noisy).

Targets (issue 17), each said met or not: every part exit 0 with 0 collisions against the full head, sliced in
minutes (under 10); on dome, wave and saddle (and the shipped dome STL, a surface like them) the whole top's
interior RMS at most 1/2 of PrusaSlicer 0.05 mm's, the conformal region's at most 1/3 of it, the print time at
most 1.25x PrusaSlicer 0.2 mm's; on the gallery shapes a top no worse than PrusaSlicer's at ``slice``'s layer
height (0.2 mm). Writes ``compare_whole_part_heads.{md,json,cmd}`` under ``--out``, again after every part and
printer (a run cut short leaves what it finished); with other ``--printers`` than the default the names end
in ``_PRINTER``. Without ``prusa-slicer`` on PATH it says how to install it and
writes nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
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
from nozzlepath.cspace.nlsurface import nl_surface  # noqa: E402
from nozzlepath.cspace.nozzle import Nozzle  # noqa: E402
from nozzlepath.fileio import write_text_atomic  # noqa: E402
from nozzlepath.gcode.motion import estimate_gcode  # noqa: E402
from nozzlepath.gcode.printer import builtin_names, resolve_printer  # noqa: E402
from nozzlepath.gcode.read import parse_gcode  # noqa: E402
from nozzlepath.paths.part.regions import top_regions  # noqa: E402
from nozzlepath.paths.part.slice_params import LayerPlan, SliceParams, Staircase  # noqa: E402
from nozzlepath.sim.defaults import CollisionParams  # noqa: E402
from nozzlepath.sim.simulate import error_metrics, simulate  # noqa: E402
from nozzlepath.surface.load import load_surface  # noqa: E402
from nozzlepath.surface.stl import write_zmap_stl  # noqa: E402
from nozzlepath.surface.zmap import ZMap  # noqa: E402

PRUSA_BODY = ("--perimeters", "2", "--fill-density", "15%", "--fill-pattern", "rectilinear",
              "--bottom-solid-layers", "3")
GALLERY = "/usr/share/PrusaSlicer/shapes"
PARTS = {"dome": "examples/dome.npy", "wave": "examples/wave.npy", "saddle": "examples/saddle.npy",
         "dome-stl": "examples/dome.stl", **{k: f"{GALLERY}/{k}.stl" for k in
                                             ("sphere", "torus", "cone", "M3x10_screw", "bunny")}}
SURFACE_TARGET_PARTS = ("dome", "wave", "saddle", "dome-stl")
PRINTERS = ("ender3", "mk3s")
POINT_TIP_TIME_PROFILE = "generic-marlin"
SLICE_TIMEOUT_S = 900
MINUTES_TARGET_S = 600.0
BED_BASE_MM = 0.01  # the base under a part whose envelope reaches the bed (write_zmap_stl needs one)
TOL_MM = SliceParams().tol_mm
WIDTH_MM = LayerPlan().width_mm
LAYER_MM = Staircase().layer_mm
SLICE_METHOD = "nozzlepath slice"
LIMIT_LINE = re.compile(r"^\s*(M204\b|SET_VELOCITY_LIMIT\b)", re.IGNORECASE | re.MULTILINE)


def faceted_part(work: str) -> ZMap:
    """A mesh-like part: a low-poly icosphere (radius 16 mm, 320 faces) flattened to a quarter, read through
    nozzlepath's mesh input at 0.1 mm (its top envelope, dropped onto the bed), cut to the 0.9 R round top
    whose slopes a 40 deg cone reaches: a round part with a 5.7 mm wall and a faceted top up to 8 mm."""
    import trimesh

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


def print_time_s(text: str, limits) -> tuple[float, int]:
    """Klipper-exact print time (s) of ``text`` under ``limits``, its acceleration-setting lines left out; and how
    many there were."""
    kept, dropped = LIMIT_LINE.subn(";", text)
    est = estimate_gcode(kept, limits)
    return float(np.sum(est.move_time_s) + est.dwell_s), dropped


def prusa_estimate(text: str) -> str | None:
    m = re.search(r"estimated printing time \(normal mode\) = (.+)", text)
    return m.group(1).strip() if m else None


class Printer:
    """One printer of the run: its profile name, head (a point tip for ``none``), time limits and z-hop."""

    def __init__(self, name: str):
        profile = resolve_printer(name)
        self.name = name
        self.head = (profile.toolhead if profile is not None else None) or Nozzle()
        self.limits = (profile or resolve_printer(POINT_TIP_TIME_PROFILE)).limits
        self.head_name = self.head.name or "point tip"


def region_metrics(result, region, zmap) -> dict:
    """RMS and p99 of |H - S| over the interior nodes of ``region``."""
    m = error_metrics(result.error_mm, result.interior & region, zmap.spacing_mm,
                      result.report["scallop_window_nodes"])
    return {"rms_mm": m["rms_mm"], "p99_mm": m["p99_abs_mm"], "nodes": m["nodes"],
            "uncovered_share": m["uncovered_share"]}


def measure(gcode_path, zmap, frame, printer: Printer, conformal) -> dict:
    """Simulate ``gcode_path`` with the printer's head and time it under its limits."""
    with open(gcode_path, encoding="utf-8", errors="replace") as f:
        text = f.read()
    moves = parse_gcode(text, source=gcode_path)
    t0 = time.perf_counter()
    result = simulate(moves, zmap, frame, nozzle=printer.head, collision=CollisionParams(tol_mm=TOL_MM))
    sim_s = time.perf_counter() - t0
    rep = result.report
    c = rep["collisions"]
    seconds, dropped = print_time_s(text, printer.limits)
    whole = rep["interior"]
    return {
        "top_rms_mm": whole["rms_mm"], "top_p99_mm": whole["p99_abs_mm"],
        "top_uncovered_share": whole["uncovered_share"], "conformal": region_metrics(result, conformal, zmap),
        "planar": region_metrics(result, zmap.mask & ~conformal, zmap),
        "extruded_length_mm": rep["moves"]["extruded_length_mm"], "extruding_moves": rep["moves"]["extruding"],
        "moves": rep["moves"]["total"], "filament_mm": rep["bead"]["filament_mm"],
        "print_time_s": seconds, "limit_lines_dropped": dropped, "slicer_estimate": prusa_estimate(text),
        "simulate_s": sim_s, "collisions": c["collisions"], "collisions_by_part": c["by_part"],
        "worst_collision": c["worst"], "overfill_area_share": c["overfill"]["area_share"],
    }


def run_slice(cmd) -> tuple[int | None, float, float, str]:
    """(exit code, wall s, CPU s, stderr) of ``cmd`` run from the repository root; exit code None past the
    timeout (the command is killed)."""
    t0, cpu0 = time.perf_counter(), children_cpu_s()
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=SLICE_TIMEOUT_S, cwd=ROOT)
        rc, stderr = done.returncode, done.stderr
    except subprocess.TimeoutExpired:
        rc, stderr = None, f"no file after {SLICE_TIMEOUT_S} s (killed)"
    return rc, time.perf_counter() - t0, children_cpu_s() - cpu0, stderr


def children_cpu_s() -> float:
    """User + system CPU seconds of this process's finished children."""
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


def last_message(stderr: str) -> str:
    lines = [ln for ln in stderr.strip().splitlines() if ln.strip()]
    return lines[-1][:600] if lines else "(no message)"


class Part:
    """One part: its Z-map, PrusaSlicer's frame for it and its PrusaSlicer files (sliced once, for every
    printer)."""

    def __init__(self, name, path, zmap, work, prusa, layers):
        self.name, self.path, self.zmap, self.work = name, path, zmap, work
        stl = os.path.join(work, f"{name}.stl")
        low = float(np.nanmin(zmap.z))
        bottom = write_zmap_stl(stl, zmap, base_mm=low if low > 0 else BED_BASE_MM)  # the solid from the bed up
        self.frame = prusa_frame(zmap, bottom)
        self.prusa = {}
        for layer in layers:
            g = os.path.join(work, f"{name}_prusa_{layer}.gcode")
            cmd = [prusa, "--export-gcode", "--layer-height", f"{layer}", "--first-layer-height", "0.2", *PRUSA_BODY,
                   "--center", f"{CENTRE_MM[0]:g},{CENTRE_MM[1]:g}", "-o", g, stl]
            command = "prusa-slicer " + shlex.join(cmd[1:-3])
            try:
                self.prusa[layer] = (g, run_timed(cmd), command, None)
            except (RuntimeError, subprocess.TimeoutExpired) as exc:
                self.prusa[layer] = (g, None, command, str(exc).strip().splitlines()[-1][:300])


def compare(part: Part, printer: Printer, rows, log):
    zmap = part.zmap
    t0 = time.perf_counter()
    conformal = top_regions(nl_surface(zmap, printer.head), TOL_MM, WIDTH_MM).conformal
    regions_s = time.perf_counter() - t0
    share = float(conformal.sum() / zmap.mask.sum())
    base = {"part": part.name, "printer": printer.name, "head": printer.head_name}
    for layer, (g, slice_s, command, error) in part.prusa.items():
        row = dict(base, method=f"PrusaSlicer {layer} mm layers", layer_mm=layer, command=command)
        if error is None:
            row.update(slice_s=slice_s, exit_code=0, **measure(g, zmap, part.frame, printer, conformal))
        else:
            row.update(error=error)
        rows.append(row)
        log(row)
    g = os.path.join(part.work, f"{part.name}_{printer.name}_slice.gcode")
    report = os.path.join(part.work, f"{part.name}_{printer.name}_slice.json")
    for f in (g, report):
        if os.path.exists(f):
            os.remove(f)
    offset = ",".join(f"{v:.4f}" for v in part.frame.offset_mm)
    head = [] if printer.name == "none" else ["--toolhead", "printer"]
    args = ["--printer", printer.name, *head, "--offset", offset, "--quiet"]
    cmd = [sys.executable, "-m", "nozzlepath", "slice", part.path, "-o", g, "--json", report, *args]
    rc, wall, cpu, stderr = run_slice(cmd)
    row = dict(base, method=SLICE_METHOD, layer_mm=LAYER_MM, exit_code=rc, slice_s=wall, slice_cpu_s=cpu,
               conformal_share=share, regions_s=regions_s,
               command=shlex.join(["python", "-m", "nozzlepath", "slice", part.path, "-o", "OUT.gcode", *args]))
    if rc == 0:
        with open(report, encoding="utf-8") as f:
            rep = json.load(f)
        regions = rep.get("top_regions") or {}
        check = rep["self_check"]
        row.update(report_conformal_share=regions.get("conformal_share"),
                   planar_by_part_mm2=regions.get("planar_by_part_mm2"),
                   self_check_collisions=check["collisions"], self_check_top_rms_mm=check["top_interior"]["rms_mm"],
                   **measure(g, zmap, part.frame, printer, conformal))
    else:
        row.update(error=f"exit {rc}: {last_message(stderr)}" if rc is not None else last_message(stderr))
        m = re.search(r"found (\d+) moves pressing", stderr)
        row["self_check_collisions"] = int(m.group(1)) if m else None
    rows.append(row)
    log(row)


def fmt(v, digits=4):
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def slice_time(r) -> str:
    """Wall seconds of the row's slicer command, with its CPU seconds where measured."""
    cpu = r.get("slice_cpu_s")
    return fmt(r.get("slice_s"), 0) + ("" if cpu is None else f" (CPU {cpu:.0f})")


def met(ok: bool) -> str:
    return "met" if ok else "NOT met"


def verdicts(rows) -> list[str]:
    out = []
    keys = dict.fromkeys((r["part"], r["printer"]) for r in rows)
    for name, printer in keys:
        by = {r["method"]: r for r in rows if r["part"] == name and r["printer"] == printer}
        ours = by.get(SLICE_METHOD)
        fine, coarse = by.get("PrusaSlicer 0.05 mm layers"), by.get("PrusaSlicer 0.2 mm layers")
        same = by.get(f"PrusaSlicer {LAYER_MM:g} mm layers")
        label = f"- {name}, {printer}:"
        if ours is None:
            out.append(f"{label} nozzlepath slice not run.")
            continue
        if "error" in ours:
            out.append(f"{label} exit 0 and 0 collisions NOT met: {ours['error']} ({slice_time(ours)} s); "
                       "every other target unmeasured.")
            continue
        clean = ours["self_check_collisions"] == 0 and ours["collisions"] == 0 and ours["slice_s"] < MINUTES_TARGET_S
        parts = [f"exit 0 in {ours['slice_s'] / 60:.1f} min wall, self-check {ours['self_check_collisions']} and "
                 f"simulated {ours['collisions']} collisions ({met(clean)})"]
        if name in SURFACE_TARGET_PARTS and fine and "error" not in fine:
            ref = fine["top_rms_mm"]
            ratio = ours["top_rms_mm"] / ref
            parts.append(f"whole-top RMS {ours['top_rms_mm']:.4f} mm = {ratio:.2f}x PrusaSlicer 0.05's {ref:.4f} "
                         f"(<= 0.5x: {met(ratio <= 0.5)})")
            c = ours["conformal"]["rms_mm"]
            if c is None:
                parts.append("no conformal interior (conformal target NOT met)")
            else:
                parts.append(f"conformal-region RMS {c:.4f} mm = {c / ref:.2f}x (<= 0.33x: {met(c / ref <= 1 / 3)})")
        if name in SURFACE_TARGET_PARTS and coarse and "error" not in coarse:
            ratio = ours["print_time_s"] / coarse["print_time_s"]
            parts.append(f"print time {ours['print_time_s'] / 60:.1f} min = {ratio:.2f}x PrusaSlicer 0.2's "
                         f"{coarse['print_time_s'] / 60:.1f} min (<= 1.25x: {met(ratio <= 1.25)})")
        if name not in SURFACE_TARGET_PARTS and same and "error" not in same:
            ok = ours["top_rms_mm"] <= same["top_rms_mm"]
            parts.append(f"whole-top RMS {ours['top_rms_mm']:.4f} mm vs PrusaSlicer {LAYER_MM:g}'s "
                         f"{same['top_rms_mm']:.4f} (no worse: {met(ok)})")
        out.append(f"{label} " + "; ".join(parts) + ".")
    return out


def markdown(rows, versions, command) -> str:
    head = ("| part | printer | method | exit | slice s | conformal share | top RMS mm | top p99 mm | "
            "conformal RMS mm | conformal p99 mm | print time min | collisions | extruded m | moves |")
    lines = ["# Whole part with each printer's real head: PrusaSlicer planar against nozzlepath slice", "",
             f"Command: `{command}`", "", head, "|---" * 14 + "|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['part']} | {r['printer']} | {r['method']} | {fmt(r.get('exit_code'))} | "
                         f"{slice_time(r)} | {fmt(r.get('conformal_share'), 3)} | failed: {r['error']} "
                         f"| | | | | {fmt(r.get('self_check_collisions'))} (self-check) | | |")
            continue
        c = r["conformal"]
        coll = str(r["collisions"])
        if r["method"] == SLICE_METHOD:
            coll += f" (self-check {r['self_check_collisions']})"
        lines.append(
            f"| {r['part']} | {r['printer']} | {r['method']} | {r['exit_code']} | {slice_time(r)} | "
            f"{fmt(r.get('conformal_share'), 3)} | {fmt(r['top_rms_mm'])} | {fmt(r['top_p99_mm'], 3)} | "
            f"{fmt(c['rms_mm'])} | {fmt(c['p99_mm'], 3)} | {r['print_time_s'] / 60:.1f} | {coll} | "
            f"{r['extruded_length_mm'] / 1000:.1f} | {r['extruding_moves']} / {r['moves']} |")
    lines += ["", "Targets (issue 17):", "", *verdicts(rows), "",
              "Top RMS / p99: |H - S| over the interior (1 mm in from the edge) of the whole top, and of the conformal "
              "region (the nodes `slice` prints with shells, from `top_regions` with the head; PrusaSlicer's rows "
              "over the same nodes). Every file simulated with the printer's head (tip face ironing its fresh "
              "beads), collisions with the full head (tol 0.01 mm). Print time: `estimate_gcode` under the "
              "printer profile's limits for every file (M204 / SET_VELOCITY_LIMIT lines left out of both). Slice "
              "s: wall clock of the slicer's command on 2 shared cores (noisy); nozzlepath's includes its own "
              "self-check. PrusaSlicer slices the same Z-map solid once per part (its slice s repeats per printer).",
              "", "Versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()), ""]
    return "\n".join(lines)


def part_list(names, work):
    out = []
    for name in names:
        if name == "faceted":
            path = os.path.join(work, "faceted.npy")
            zmap = faceted_part(work)
            np.save(path, zmap.z)
            out.append((name, path, zmap))
            continue
        path = PARTS.get(name, name)
        out.append((name if name in PARTS else os.path.splitext(os.path.basename(name))[0], path,
                    load_surface(os.path.join(ROOT, path))))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--parts", nargs="+", default=list(PARTS),
                    help=f"part names ({', '.join(PARTS)}, faceted) or surface files (default: all names)")
    ap.add_argument("--printers", nargs="+", default=list(PRINTERS), choices=(*builtin_names(), "none"),
                    help="printer profiles whose head and limits to use (default: ender3 mk3s)")
    ap.add_argument("--layers", type=float, nargs="+", default=[0.2, 0.1, 0.05], help="PrusaSlicer layer heights")
    ap.add_argument("--out", default=os.path.join(ROOT, "experiments", "results"))
    args = ap.parse_args(argv)
    prusa = shutil.which("prusa-slicer")
    if prusa is None:
        print("compare_whole_part: prusa-slicer is not on PATH; install it with `apt-get install -y "
              "--no-install-recommends prusa-slicer` (Debian/Ubuntu) or the AppImage from prusa3d.com", file=sys.stderr)
        return 2
    missing = [n for n in args.parts if n != "faceted" and not os.path.exists(os.path.join(ROOT, PARTS.get(n, n)))]
    if missing:
        print(f"compare_whole_part: --parts: no such part or file: {', '.join(missing)}", file=sys.stderr)
        return 2
    printers = [Printer(p) for p in args.printers]
    tree = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT).stdout
    versions = {"nozzlepath": f"{nozzlepath.__version__} ({tree.strip()})", "PrusaSlicer": prusa_version(prusa),
                "python": platform.python_version(), "numpy": np.__version__}
    command = shlex.join(["python", "experiments/compare_whole_part.py", *(argv if argv is not None else sys.argv[1:])])
    suffix = "" if args.printers == list(PRINTERS) else "_" + "_".join(args.printers)
    base = os.path.join(args.out, "compare_whole_part_heads" + suffix)
    os.makedirs(args.out, exist_ok=True)
    rows: list[dict] = []
    started = time.perf_counter()

    def log(row):
        keys = ("part", "printer", "method", "exit_code", "slice_s", "top_rms_mm", "print_time_s", "collisions",
                "error")
        print(f"[{time.perf_counter() - started:7.0f} s] " + json.dumps({k: row.get(k) for k in keys}),
              file=sys.stderr, flush=True)

    def write():
        write_text_atomic(base + ".json", json.dumps({"rows": rows, "versions": versions, "command": command},
                                                     indent=1) + "\n")
        write_text_atomic(base + ".md", markdown(rows, versions, command))
        write_text_atomic(base + ".cmd", command + "\n")

    with tempfile.TemporaryDirectory() as work:
        for name, path, zmap in part_list(args.parts, work):
            part = Part(name, path, zmap, work, prusa, args.layers)
            for printer in printers:
                compare(part, printer, rows, log)
                write()
    print(markdown(rows, versions, command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
