"""`nozzlepath simulate GCODE --surface SURFACE`: the surface a G-code file would leave, and its error."""

from __future__ import annotations

import os
import sys

import numpy as np

from ..checks import number
from ..errors import GCodeError, ParameterError
from ..fileio import check_outputs, json_bytes, npy_bytes, png_bytes, write_outputs
from ..memory import COLLISION_BYTES_PER_NODE, GCODE_BYTES_PER_FILE_BYTE, SIM_BYTES_PER_DESIGN_NODE, require_memory
from ..sim.defaults import CONTACT_MM, DEFAULT_BEAD_WIDTH_MM, INTERIOR_MARGIN_MM, CollisionParams
from .common import (
    EXIT_MISMATCH,
    EXIT_OK,
    add_nozzle_args,
    add_surface_args,
    naming_flag,
    nozzle_from_args,
    parse_xy,
    require_finite_report,
    surface_from_args,
    surface_inputs,
)
from .paths import require_suffix

_C = CollisionParams()
#: simulate warns and exits EXIT_MISMATCH when more than this share of the part's nodes is left uncovered, or of the
#: extruding moves touches no grid node: a file sliced from the surface covers all of it but the edge's half bead.
MISMATCH_SHARE = 0.5
# SimulationParams field -> the flag that sets it.
_FLAGS = {"offset_mm": "--offset", "z_offset_mm": "--z-offset", "bead_width_mm": "--bead-width",
          "bead_height_mm": "--bead-height", "interior_margin_mm": "--interior-margin"}


def add_parser(sub):
    p = sub.add_parser(
        "simulate",
        help="simulate a G-code print over a design surface: top surface H and its error against S",
        description="Lay a bead along every extruding move of GCODE (any slicer's), take the highest bead top "
        "over each node of the design's grid, and measure H - S over the part and its interior. Exit 0; "
        f"{EXIT_MISMATCH} (with a warning, the report still written) when more than "
        f"{100 * MISMATCH_SHARE:.0f} % of the part is left uncovered or of the extruding moves misses the grid: "
        "the file and the surface do not line up (check --offset, --z-offset, --spacing) or the file prints another "
        "part.",
    )
    p.add_argument("gcode", help="G-code file (mm, G0/G1/G2/G3, absolute or relative E)")
    add_surface_args(p, "--surface")
    p.add_argument("--offset", default=None, metavar="X,Y",
                   help="G-code X,Y of grid node (0,0), as for plan (default: the file's '; nozzlepath placement:' "
                   "comment, which plan and slice write, else 0,0)")
    p.add_argument("--z-offset", type=float, default=None, metavar="MM",
                   help="G-code Z of design height 0 (plan adds it to every Z; default: the file's placement "
                   "comment, else 0)")
    p.add_argument("--bead-width", type=float, default=None, metavar="MM",
                   help=f"bead width for every move (default: the G-code's ;WIDTH: annotations, else "
                   f"{DEFAULT_BEAD_WIDTH_MM})")
    p.add_argument("--bead-height", type=float, default=None, metavar="MM",
                   help="bead height for every move (default: from the extruded volume and the width)")
    add_nozzle_args(p)  # its --filament-diameter turns E into volume (default 1.75)
    g = p.add_argument_group("collision check (every move against the material laid before it) and over-fill")
    g.add_argument("--tol", type=float, default=_C.tol_mm, metavar="MM",
                   help=f"penetration allowed to an extruding move or a vertical lift/descent (default {_C.tol_mm}); "
                        f"any move collides only beyond its allowance plus {CONTACT_MM} mm (the G-code's resolution)")
    g.add_argument("--clearance", type=float, default=_C.clearance_mm, metavar="MM",
                   help=f"distance a travel should keep from the material: closer travels are counted, apart from "
                        f"the collisions (default {_C.clearance_mm})")
    g.add_argument("--overfill-share", type=float, default=_C.overfill_share, metavar="SHARE",
                   help=f"a node over-fills when the plastic its layers cannot hold exceeds this share of their "
                        f"room (default {_C.overfill_share})")
    p.add_argument("--interior-margin", type=float, default=INTERIOR_MARGIN_MM, metavar="MM",
                   help=f"interior: nodes at least this far from the part's edge (default {INTERIOR_MARGIN_MM})")
    p.add_argument("--json", metavar="REPORT", help="write the metrics as JSON")
    p.add_argument("--plot", metavar="PNG", help="draw S, H and H - S side by side")
    p.add_argument("--heightmap", metavar="OUT.npy", help="write H (mm, NaN where uncovered) on the design's grid")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    return p


def _summary(report) -> str:
    mv, bead = report["moves"], report["bead"]
    p = report["placement"]
    lines = [
        f"placement: offset {_xy(p['offset_mm'])} mm ({p['offset_from']}), z-offset {p['z_offset_mm']:g} mm "
        f"({p['z_offset_from']})",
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
    c = report["collisions"]
    worst = c["worst"]
    lines.append(f"collisions: {c['collisions']} moves ({c['extruding_collisions']} extruding, "
                 f"{c['travel_collisions']} travel/vertical; tol {c['tol_mm']} mm, contact {c['contact_mm']} mm); "
                 f"{c['travels_within_clearance']} travels closer than the clearance {c['clearance_mm']} mm"
                 + ("" if worst is None else f"; worst: line {worst['line']} ({worst['kind']}, {worst['part']}), "
                    f"{worst['penetration_mm']:.4f} mm into the material laid before it"))
    if c["collisions"]:
        parts = ", ".join(f"{name} {n}" for name, n in sorted(c["by_part"].items(), key=lambda kv: -kv[1]) if n)
        face = c["face"]
        lines.append(f"collisions by the head part that presses deepest: {parts}"
                     + (f" (a {face['diameter_mm']} mm tip face: the last {face['fresh_window_mm']} mm of its own run "
                        "is fresh, ironed, not a collision)" if face["diameter_mm"] > 0 else ""))
    o = c["overfill"]
    if o["area_share"] is not None:
        lines.append(f"over-fill: {100 * o['area_share']:.2f} % of the covered part holds more than "
                     f"{100 * o['share_threshold']:.0f} % more plastic than its layers' room; worst "
                     f"{o['worst_excess_mm']:.4f} mm of plastic per area, {100 * o['worst_share']:.0f} % "
                     f"(line {o['worst_line']})")
    return "\n".join(lines)


def _require_memory(path, zmap, moves=None, params=None) -> None:
    """Refuse a simulation larger than the free memory before the work: the G-code's bytes and the design's grid
    (before reading the file), and with its ``moves`` the collision grid over their beads' box."""
    try:
        size = os.stat(path).st_size
    except OSError:
        size = 0  # read_gcode says why it cannot read the file
    ny, nx = zmap.shape
    need = size * GCODE_BYTES_PER_FILE_BYTE + ny * nx * SIM_BYTES_PER_DESIGN_NODE
    what = f"simulating {os.fspath(path)} ({size / 2**20:.3g} MiB) on a {nx} x {ny} grid"
    if moves is not None and moves.extruding.any():
        ext = moves.extruding
        xy = np.concatenate([moves.start_mm[ext, :2], moves.end_mm[ext, :2]]) - np.asarray(params.offset_mm)
        widths = moves.width_mm[ext]
        width = params.bead_width_mm or float(np.nanmax(widths, initial=DEFAULT_BEAD_WIDTH_MM))
        span = xy.max(axis=0) - xy.min(axis=0) + width + 4 * zmap.spacing_mm
        cnx, cny = (span / zmap.spacing_mm + 1).tolist()
        need += cnx * cny * COLLISION_BYTES_PER_NODE
        what += f" with its beads' {span[0]:.1f} x {span[1]:.1f} mm collision grid"
    require_memory(need, what, "give the surface a coarser --spacing (a collision grid as fine as the design's "
                   "over the beads' box) or simulate a part of the file")


def _placement(args, header) -> dict:
    """Where the grid lies in the file (mm) and where each value came from: a flag wins over the file's
    placement comment (``header``: ``((x, y), z)`` or None), which wins over 0."""
    (hx, hy), hz = header if header is not None else ((None, None), None)
    offset, offset_from = ((list(parse_xy(args.offset, "--offset")), "--offset") if args.offset is not None
                           else ([hx, hy], "G-code header") if header is not None else ([0.0, 0.0], "default"))
    z, z_from = ((args.z_offset, "--z-offset") if args.z_offset is not None
                 else (hz, "G-code header") if header is not None else (0.0, "default"))
    return {"offset_mm": offset, "z_offset_mm": z, "offset_from": offset_from, "z_offset_from": z_from}


def _params(placement: dict, args, nozzle):
    """SimulationParams at ``placement`` with the flags' bead and margin; ParameterError as SimulationParams has it."""
    from ..sim.simulate import SimulationParams

    return SimulationParams(offset_mm=tuple(placement["offset_mm"]), z_offset_mm=placement["z_offset_mm"],
                            bead_width_mm=args.bead_width, bead_height_mm=args.bead_height,
                            filament_diameter_mm=nozzle.filament_diameter_mm, interior_margin_mm=args.interior_margin)


def run(args) -> int:
    from ..gcode.placement import read_file_placement
    from ..gcode.read import read_gcode
    from ..sim.simulate import simulate

    nozzle = nozzle_from_args(args)
    try:
        _params(_placement(args, None), args, nozzle)  # the flags, before any file is read
    except ParameterError as exc:
        raise naming_flag(exc, _FLAGS) from None
    collision = CollisionParams(tol_mm=number("--tol", args.tol, low=0.0, high=1000.0),
                                clearance_mm=number("--clearance", args.clearance, low=0.0, high=1000.0),
                                overfill_share=number("--overfill-share", args.overfill_share, low=0.0, low_open=True,
                                                      high=1000.0))
    require_suffix(args.json, ".json", "--json")
    require_suffix(args.plot, ".png", "--plot")
    require_suffix(args.heightmap, ".npy", "--heightmap")
    inputs = {"GCODE": args.gcode, "--surface": args.surface, "--nozzle": args.nozzle,
              "--toolhead": surface_inputs(args)["--toolhead"]}
    check_outputs(inputs, {"--json": args.json, "--plot": args.plot, "--heightmap": args.heightmap})
    zmap = surface_from_args(args)
    progress = not args.quiet and sys.stderr.isatty()
    _require_memory(args.gcode, zmap)
    moves = read_gcode(args.gcode, progress=progress)
    placement = _placement(args, read_file_placement(args.gcode))
    try:
        params = _params(placement, args, nozzle)
    except ParameterError as exc:  # the flags passed above: a value of the file's placement comment
        raise GCodeError(f"{args.gcode}: its placement comment: {exc}") from None
    _require_memory(args.gcode, zmap, moves, params)
    result = simulate(moves, zmap, params, nozzle=nozzle, collision=collision, progress=progress)
    from ..cspace.toolhead import head_dict

    report = dict(result.report, gcode=os.fspath(args.gcode), surface=os.fspath(args.surface),
                  toolhead=head_dict(nozzle), placement=placement)
    require_finite_report(report, "--z-offset, --offset, --spacing")
    figure = None
    if args.plot:  # drawn before any file is written
        from ..plot.simulate import simulation_figure

        figure = png_bytes(simulation_figure(zmap, result, title=os.path.basename(args.gcode)))
    write_outputs(inputs, {"--json": (args.json, json_bytes(report)) if args.json else None,
                           "--heightmap": (args.heightmap, npy_bytes(result.height_mm)) if args.heightmap else None,
                           "--plot": (args.plot, figure) if args.plot else None})
    print(_summary(report))
    uncovered, mv = report["part"]["uncovered_share"], report["moves"]
    if (uncovered is not None and uncovered > MISMATCH_SHARE) or mv["outside_grid"] > MISMATCH_SHARE * mv["extruding"]:
        print(f"nozzlepath: warning: {100 * (uncovered or 0):.1f} % of the part is left uncovered and "
              f"{mv['outside_grid']} of {mv['extruding']} extruding moves touch no grid node: GCODE and --surface do "
              f"not line up (offset {_xy(placement['offset_mm'])} from {placement['offset_from']}, z-offset "
              f"{placement['z_offset_mm']:g} from {placement['z_offset_from']}; --offset is the G-code X,Y of grid "
              f"node (0,0)), or --spacing differs from the slice's; exit {EXIT_MISMATCH}", file=sys.stderr)
        return EXIT_MISMATCH
    return EXIT_OK


def _xy(v) -> str:
    return f"{v[0]:g},{v[1]:g}"
