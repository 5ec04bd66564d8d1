"""`nozzlepath simulate GCODE --surface SURFACE`: the surface a G-code file would leave, and its error."""

from __future__ import annotations

import os
import sys

from ..fileio import check_outputs, json_bytes, npy_bytes, png_bytes, write_outputs
from ..gcode.read import read_gcode
from ..sim.simulate import DEFAULT_BEAD_WIDTH_MM, INTERIOR_MARGIN_MM, SimulationParams, simulate
from .common import EXIT_OK, add_surface_args, parse_xy, require_finite_report, surface_from_args
from .paths import require_suffix


def add_parser(sub):
    p = sub.add_parser(
        "simulate",
        help="simulate a G-code print over a design surface: top surface H and its error against S",
        description="Lay a bead along every extruding move of GCODE (any slicer's), take the highest bead top "
        "over each node of the design's grid, and measure H - S over the part and its interior.",
    )
    p.add_argument("gcode", help="G-code file (mm, G0/G1/G2/G3, absolute or relative E)")
    add_surface_args(p, "--surface")
    p.add_argument("--offset", default="0,0", metavar="X,Y",
                   help="G-code X,Y of grid node (0,0), as for plan (default 0,0)")
    p.add_argument("--z-offset", type=float, default=0.0, metavar="MM",
                   help="G-code Z of design height 0 (plan adds it to every Z; default 0)")
    p.add_argument("--bead-width", type=float, default=None, metavar="MM",
                   help=f"bead width for every move (default: the G-code's ;WIDTH: annotations, else "
                   f"{DEFAULT_BEAD_WIDTH_MM})")
    p.add_argument("--bead-height", type=float, default=None, metavar="MM",
                   help="bead height for every move (default: from the extruded volume and the width)")
    p.add_argument("--filament-diameter", type=float, default=1.75, metavar="MM",
                   help="filament diameter that turns E into volume (default 1.75)")
    p.add_argument("--interior-margin", type=float, default=INTERIOR_MARGIN_MM, metavar="MM",
                   help=f"interior: nodes at least this far from the part's edge (default {INTERIOR_MARGIN_MM})")
    p.add_argument("--json", metavar="REPORT", help="write the metrics as JSON")
    p.add_argument("--plot", metavar="PNG", help="draw S, H and H - S side by side")
    p.add_argument("--heightmap", metavar="OUT.npy", help="write H (mm, NaN where uncovered) on the design's grid")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    return p


def _summary(report) -> str:
    mv, bead = report["moves"], report["bead"]
    lines = [
        f"moves: {mv['total']} ({mv['extruding']} extruding, {mv['retractions']} retractions); "
        f"top surface formed by {mv['top_surface']} moves, {mv['top_surface_length_mm']:.1f} mm",
        f"bead: width {bead['width_mm']:.3f} mm ({bead['width_source']}), height {bead['height_mm']:.3f} mm "
        f"({bead['height_source']}; 5-95 %: {bead['height_p5_mm']:.3f}-{bead['height_p95_mm']:.3f})",
    ]
    for name in ("part", "interior"):
        m = report[name]
        if m["rms_mm"] is None:
            lines.append(f"{name}: no covered node ({m['nodes']} nodes)")
            continue
        lines.append(
            f"{name}: RMS {m['rms_mm']:.4f} mm, mean |e| {m['mean_abs_mm']:.4f}, p95 {m['p95_abs_mm']:.4f}, "
            f"p99 {m['p99_abs_mm']:.4f}, max {m['max_abs_mm']:.4f} mm, volume {m['volumetric_error_mm3']:.2f} mm^3, "
            f"scallop {m['scallop_mm']:.4f} mm, uncovered {100 * m['uncovered_share']:.2f} %"
        )
    return "\n".join(lines)


def run(args) -> int:
    offset = parse_xy(args.offset, "--offset")
    params = SimulationParams(offset_mm=offset, z_offset_mm=args.z_offset, bead_width_mm=args.bead_width,
                              bead_height_mm=args.bead_height, filament_diameter_mm=args.filament_diameter,
                              interior_margin_mm=args.interior_margin)
    require_suffix(args.json, ".json", "--json")
    require_suffix(args.plot, ".png", "--plot")
    require_suffix(args.heightmap, ".npy", "--heightmap")
    inputs = {"GCODE": args.gcode, "--surface": args.surface}
    check_outputs(inputs, {"--json": args.json, "--plot": args.plot, "--heightmap": args.heightmap})
    zmap = surface_from_args(args)
    progress = not args.quiet and sys.stderr.isatty()
    moves = read_gcode(args.gcode, progress=progress)
    result = simulate(moves, zmap, params, progress=progress)
    report = dict(result.report, gcode=os.fspath(args.gcode), surface=os.fspath(args.surface))
    require_finite_report(report, "--z-offset, --offset, --spacing")
    if report["part"]["rms_mm"] is None:
        print("nozzlepath: warning: no bead covers the design's grid; check --offset (the G-code X,Y of grid "
              "node (0,0)) and --spacing", file=sys.stderr)
    figure = None
    if args.plot:  # drawn before any file is written
        from ..plot.simulate import simulation_figure

        figure = png_bytes(simulation_figure(zmap, result, title=os.path.basename(args.gcode)))
    write_outputs(inputs, {"--json": (args.json, json_bytes(report)) if args.json else None,
                           "--heightmap": (args.heightmap, npy_bytes(result.height_mm)) if args.heightmap else None,
                           "--plot": (args.plot, figure) if args.plot else None})
    print(_summary(report))
    return EXIT_OK
