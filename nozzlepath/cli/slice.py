"""`nozzlepath slice`: the whole part, a planar body under conformal non-planar shells, as one G-code file."""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass

from ..errors import CollisionError, ParameterError, SurfaceError
from ..fileio import check_outputs, json_bytes, png_bytes, write_outputs
from ..paths.part.slice_params import INFILL_PATTERNS, TOP_PATTERNS, LayerPlan, SliceParams, Staircase
from ..paths.toolpath import MachineParams
from .common import (
    EXIT_OK,
    add_feed_args,
    add_nozzle_args,
    add_report_args,
    add_surface_args,
    naming_flag,
    nozzle_from_args,
    parse_xy,
    require_finite_report,
    require_nl_surface_memory,
    surface_from_args,
    surface_inputs,
)
from .paths import require_suffix
from .printer_args import (
    add_printer_args,
    check_design_fits,
    machine_for_printer,
    printer_from_args,
    printer_inputs,
    profile_feeds,
    travel_report,
)
from .tuned import add_target_args, tuned_slice_params

_S, _L, _P = Staircase(), LayerPlan(), SliceParams()
#: With --printer none a whole part prints at PrusaSlicer's perimeter speed (45 mm/s) unless --feed says otherwise
#: (with a printer: the profile's feeds per feature), and retracts only before travels of 2 mm or more
#: (PrusaSlicer's default ``retract_before_travel``).
DEFAULT_MACHINE = MachineParams(feed_mm_min=2700.0, retract_min_travel_mm=2.0)
_M = DEFAULT_MACHINE


def add_parser(sub):
    p = sub.add_parser(
        "slice",
        help="slice the whole part: planar layers under conformal non-planar skin shells, one G-code file",
        description="Slice the solid between the bed (z = 0) and the surface: planar layers with perimeters and "
                    "infill under --skin-layers conformal shells planned on the nozzle's C-space, every move "
                    "checked against everything printed before it with the full toolhead. Where the head cannot "
                    "leave the design, the top is printed in planar layers instead (a hybrid part). Exit 0 done, 2 "
                    "bad input, 3 a top not conformal everywhere with --require-conformal, 4 a collision left in "
                    "the file (an error: nothing is written). No file is written on failure.",
    )
    add_surface_args(p)
    add_nozzle_args(p)
    p.add_argument("-o", "--output", required=True, metavar="GCODE", help="G-code file to write (.gcode)")
    b = p.add_argument_group("planar body (mm, percent)")
    b.add_argument("--layer-height", type=float, default=_S.layer_mm, metavar="MM",
                   help=f"planar layer height (default {_S.layer_mm})")
    b.add_argument("--first-layer-height", type=float, default=_S.first_layer_mm, metavar="MM",
                   help=f"first layer height (default {_S.first_layer_mm})")
    b.add_argument("--width", type=float, default=_L.width_mm, metavar="MM",
                   help=f"bead width of every feature (default {_L.width_mm})")
    b.add_argument("--perimeters", type=int, default=_L.perimeters, metavar="N",
                   help=f"perimeter loops per layer and per shell (default {_L.perimeters})")
    b.add_argument("--infill-density", type=float, default=_L.infill_density_pct, metavar="PCT",
                   help=f"sparse infill density, percent (default {_L.infill_density_pct:g})")
    b.add_argument("--infill-pattern", choices=INFILL_PATTERNS, default=_L.infill_pattern,
                   help="rectilinear: lines at 45/135 deg alternating by layer (default); grid: both every layer")
    b.add_argument("--bottom-layers", type=int, default=_L.bottom_layers, metavar="N",
                   help=f"solid layers at the bottom (default {_L.bottom_layers})")
    b.add_argument("--support-layers", type=int, default=_L.support_layers, metavar="N",
                   help=f"solid layers right under the skin, wherever it lies on them (default {_L.support_layers})")
    s = p.add_argument_group("skin: conformal shells (mm, degrees)")
    s.add_argument("--skin-layers", type=int, default=_S.skin_layers, metavar="N",
                   help=f"number of shells (default {_S.skin_layers})")
    s.add_argument("--skin-height", type=float, default=_S.skin_mm, metavar="MM",
                   help=f"shell thickness (default {_S.skin_mm})")
    s.add_argument("--min-bead-height", type=float, default=_S.min_bead_mm, metavar="MM",
                   help=f"thinnest shell bead; thinner columns are left to the shell above (default {_S.min_bead_mm})")
    s.add_argument("--max-bead-height", type=float, default=_S.max_bead_mm, metavar="MM",
                   help=f"thickest shell bead; thicker columns get one more planar layer (default {_S.max_bead_mm})")
    s.add_argument("--skin-angle", type=float, default=_P.skin_angle_deg, metavar="DEG",
                   help="raster direction of the top shell; the shells below alternate by 90 (default 0)")
    s.add_argument("--top-pattern", choices=TOP_PATTERNS, default=_P.top_pattern,
                   help=f"pattern of the top shell (default {_P.top_pattern})")
    s.add_argument("--top-tol", type=float, default=_P.top_tol_mm, metavar="MM",
                   help=f"chord sagitta and line check of the fall-line top shell (default {_P.top_tol_mm})")
    s.add_argument("--lambda-max", type=float, default=_P.lambda_max_mm, metavar="MM",
                   help=f"largest step between NL-points on a shell (default {_P.lambda_max_mm})")
    s.add_argument("--tol", type=float, default=_P.tol_mm, metavar="MM",
                   help=f"chord sagitta and line check of the shells, and reach unless --reach-tol "
                        f"(default {_P.tol_mm})")
    s.add_argument("--reach-tol", type=float, metavar="MM",
                   help="largest tip-to-design gap the printability check accepts (default: --tol)")
    t = s.add_mutually_exclusive_group()
    t.add_argument("--require-conformal", action="store_true",
                   help="refuse (exit 3) a top the head cannot print conformally everywhere, instead of printing "
                        "planar top layers where it cannot")
    t.add_argument("--allow-unprintable", action="store_true",
                   help="shells over the whole top on the head's C-space, even where the head cannot leave the "
                        "design (default: planar top layers there)")
    m = p.add_argument_group("machine")
    m.add_argument("--z-hop", type=float, metavar="MM",
                   help=f"travel height above everything printed along a travel (default: the printer's z-hop; "
                        f"{_P.z_hop_mm} with --printer none)")
    m.add_argument("--retract", type=float, metavar="MM",
                   help="filament retracted before each travel and restored after it (default: the printer's; "
                        "0 with --printer none)")
    m.add_argument("--retract-min-travel", type=float, default=_M.retract_min_travel_mm, metavar="MM",
                   help="travels shorter than this are not retracted, as PrusaSlicer's retract_before_travel "
                        f"(default {_M.retract_min_travel_mm:g})")
    m.add_argument("--relative-e", action="store_true", help="relative E (M83) instead of absolute (M82)")
    add_feed_args(m, _M, profile_feeds=True)
    add_target_args(s)
    add_printer_args(p)
    add_report_args(p, json_help="write the slice report as JSON (keys in the README)",
                    plot_help="plot a cross-section of the part and the top shell's paths")
    return p


# Parameter field (as the messages name it) -> the flag that sets it (the longest name a message starts with wins).
_FLAGS = {"first_layer_height_mm": "--first-layer-height", "layer_height_mm": "--layer-height",
          "skin_layers": "--skin-layers", "skin_height_mm": "--skin-height", "min_bead_height_mm": "--min-bead-height",
          "max_bead_height_mm": "--max-bead-height", "width_mm": "--width", "perimeters": "--perimeters",
          "infill_density_pct": "--infill-density", "bottom_layers": "--bottom-layers",
          "support_layers": "--support-layers", "lambda_max_mm": "--lambda-max", "top_tol_mm": "--top-tol",
          "tol_mm": "--tol", "reach_tol_mm": "--reach-tol", "skin_angle_deg": "--skin-angle", "z_hop_mm": "--z-hop",
          "feed_mm_min": "--feed", "travel_feed_mm_min": "--travel-feed", "retract_mm": "--retract",
          "retract_min_travel_mm": "--retract-min-travel", "offset_mm": "--offset", "rms_mm": "--target-rms",
          "z_offset_mm": "--z-offset", "layer heights": "--layer-height/--first-layer-height",
          "skin_height_mm and min_bead_height_mm": "--skin-height/--min-bead-height",
          "skin_height_mm and max_bead_height_mm": "--skin-height/--max-bead-height",
          "max_bead_height_mm and width_mm": "--max-bead-height/--width",
          "layer heights and width_mm": "--layer-height/--first-layer-height/--width",
          "no pass crosses the part": "--width/--skin-angle (the part is narrower than one pick spacing)"}


def _naming_flag(exc: ParameterError) -> ParameterError:
    return naming_flag(exc, _FLAGS)


def params_from_args(args, printer) -> tuple[SliceParams, MachineParams]:
    """(SliceParams, MachineParams) from the flags and the printer; ParameterError naming the flag, before any work."""
    hop = args.z_hop if args.z_hop is not None else (_P.z_hop_mm if printer is None else printer.z_hop_mm)
    try:
        stair = Staircase(first_layer_mm=args.first_layer_height, layer_mm=args.layer_height,
                          skin_layers=args.skin_layers, skin_mm=args.skin_height,
                          min_bead_mm=args.min_bead_height, max_bead_mm=args.max_bead_height)
        layers = LayerPlan(width_mm=args.width, perimeters=args.perimeters, infill_density_pct=args.infill_density,
                           infill_pattern=args.infill_pattern, bottom_layers=args.bottom_layers,
                           support_layers=args.support_layers)
        params = SliceParams(stair=stair, layers=layers, lambda_max_mm=args.lambda_max, tol_mm=args.tol,
                             reach_tol_mm=args.reach_tol, skin_angle_deg=args.skin_angle, top_pattern=args.top_pattern,
                             top_tol_mm=args.top_tol,
                             allow_unprintable=args.allow_unprintable,
                             require_conformal=args.require_conformal, z_hop_mm=hop)
        machine = MachineParams(feed_mm_min=_M.feed_mm_min if args.feed is None else args.feed,
                                travel_feed_mm_min=args.travel_feed,
                                retract_mm=args.retract if args.retract is not None else _M.retract_mm,
                                retract_min_travel_mm=args.retract_min_travel,
                                relative_e=args.relative_e,
                                offset_mm=parse_xy(args.offset, "--offset") if args.offset is not None else (0.0, 0.0),
                                z_offset_mm=args.z_offset)
        if args.feed is None and printer is not None:  # the profile's feeds rule unless --feed is given
            machine = profile_feeds(machine, printer, params)
    except ParameterError as exc:
        raise _naming_flag(exc) from None
    return params, machine


def self_check(text: str, zmap, nozzle, params: SliceParams, machine: MachineParams, *, quiet: bool,
               moves=None) -> dict:
    """The written file read back and simulated: collisions against the material laid before each move, over-fill
    and the top surface's error (``simulate``'s keys; README, section slice). ``moves``: the file's moves where
    the writer has read them already (:attr:`~nozzlepath.gcode.write.Rendered.moves`)."""
    from ..gcode.read import parse_gcode
    from ..sim.collision import CollisionParams
    from ..sim.simulate import SimulationParams, simulate

    if moves is None:
        moves = parse_gcode(text, source="the sliced part")
    else:
        moves = dataclasses.replace(moves, source="the sliced part")
    sim = simulate(moves, zmap, SimulationParams(offset_mm=machine.offset_mm, z_offset_mm=machine.z_offset_mm,
                                                 bead_width_mm=params.layers.width_mm),
                   nozzle=nozzle, collision=CollisionParams(tol_mm=params.tol_mm, clearance_mm=0.5 * params.z_hop_mm),
                   progress=not quiet)
    c, top = sim.report["collisions"], sim.report["interior"]
    return {"collisions": c["collisions"], "extruding_collisions": c["extruding_collisions"],
            "travel_collisions": c["travel_collisions"], "travels_within_clearance": c["travels_within_clearance"],
            "contact_mm": c["contact_mm"], "worst": c["worst"], "tol_mm": c["tol_mm"],
            "clearance_mm": c["clearance_mm"], "overfill_area_share": c["overfill"]["area_share"],
            "top_interior": {k: top[k] for k in ("uncovered_share", "rms_mm", "p99_abs_mm", "max_abs_mm")}}


@dataclass(frozen=True)
class Sliced:
    """What one ``slice`` call makes before any file is written: the part, its Z-map, the G-code text and the
    report (README, section slice)."""

    part: object
    zmap: object
    text: str
    report: dict
    nozzle: object


def slice_from_args(args, printer, params: SliceParams, machine: MachineParams) -> Sliced:
    """The work of ``nozzlepath slice`` for parsed ``args`` whose flags :func:`params_from_args` has checked: the
    surface loaded, sliced, written as G-code for ``printer``, reported and self-checked with the full head
    (``report["self_check"]``). Writes nothing; refusals are ParameterErrors naming the flag, a file the self-check
    finds a collision in a CollisionError."""
    from ..cspace.toolhead import head_dict
    from ..gcode.write import render_gcode
    from ..paths.part.slice import report as slice_report
    from ..paths.part.slice import slice_part

    zmap = surface_from_args(args)
    require_nl_surface_memory(zmap)
    nozzle = nozzle_from_args(args)
    check_design_fits(zmap, printer, machine, offset_given=args.offset is not None, inset_mm=params.layers.width_mm)
    try:
        part = slice_part(zmap, nozzle, params, progress=not args.quiet)
    except (ParameterError, SurfaceError) as exc:  # a value only the surface shows to be out of range
        raise _naming_flag(exc) from None
    machine = machine_for_printer(machine, printer, retract_given=args.retract is not None,
                                  offset_given=args.offset is not None, toolpath=part)
    try:
        rendered = render_gcode(part, machine, printer)
    except ParameterError as exc:  # a feed written as F0, a part off the bed
        raise _naming_flag(exc) from None
    report = slice_report(part, nozzle, feed_mm_min=machine.feed_mm_min,
                          travel_feed_mm_min=machine.travel_feed_mm_min, retract_mm=machine.retract_mm,
                          retract_feed_mm_min=machine.retract_feed_mm_min,
                          retract_min_travel_mm=machine.retract_min_travel_mm)
    report.update(travel_report(part.travels), printer=printer.name if printer else "none", toolhead=head_dict(nozzle),
                  offset_mm=list(machine.offset_mm), z_offset_mm=machine.z_offset_mm,  # the file's placement comment
                  feeds_mm_min=dict(machine.feature_feeds_mm_min))
    if rendered.est_print_time_s is not None:
        report["est_print_time_s"] = rendered.est_print_time_s
    if part.regions is not None:
        report["top_regions"] = part.regions.to_dict()
    report["self_check"] = check = self_check(rendered.text, zmap, nozzle, params, machine,
                                                  quiet=args.quiet, moves=rendered.moves)
    if check["collisions"]:
        w = check["worst"]
        raise CollisionError(
            f"the self-check of the sliced file found {check['collisions']} moves pressing into material printed "
            f"before them with the head {nozzle.name or 'of the nozzle flags'!r} (worst {w['penetration_mm']:.3f} "
            f"mm, a {w['kind']} move{' by the ' + w['part'] if w.get('part') else ''}, G-code line {w['line']}); "
            "no file was written: a file that presses the head into the part must not be printed (docs: hybrid, "
            "'What is left', for the cases the planner does not yet avoid)", check)
    require_finite_report(report, "--feed, --travel-feed, --retract, --z-hop")
    return Sliced(part=part, zmap=zmap, text=rendered.text, report=report, nozzle=nozzle)


def run(args) -> int:
    printer = printer_from_args(args)
    params, machine = params_from_args(args, printer)
    require_suffix(args.output, ".gcode", "-o/--output")
    require_suffix(args.json, ".json", "--json")
    require_suffix(args.plot, ".png", "--plot")
    inputs = dict(surface_inputs(args), **printer_inputs(args))
    outputs = {"-o/--output": args.output, "--json": args.json, "--plot": args.plot}
    check_outputs(inputs, outputs)
    params, tuned = tuned_slice_params(args, printer, params, machine)
    if tuned is not None and machine.feature_feeds_mm_min:  # the profile's feeds through the chosen beads
        machine = profile_feeds(machine, printer, params)
    sliced = slice_from_args(args, printer, params, machine)
    report = sliced.report
    if tuned is not None:
        report["tuned"] = tuned
    figure = None
    if args.plot:
        from ..plot.slice import plot_slice

        figure = png_bytes(plot_slice(sliced.part, sliced.zmap))
    write_outputs(inputs, {"-o/--output": (args.output, sliced.text.encode("utf-8")),
                           "--json": (args.json, json_bytes(report)) if args.json else None,
                           "--plot": (args.plot, figure) if args.plot else None})
    r = report
    from ..cspace.toolhead import head_text

    print(f"head: {head_text(sliced.nozzle)}")
    print(f"sliced {r['layers']} planar layers and {r['shells']} shells: {r['runs']} runs, "
          f"{r['moves']['total']} moves; extruded path {r['extruded_length_mm']:.0f} mm, "
          f"filament {r['filament_mm']:.0f} mm; "
          f"about {r['est_print_time_s'] / 60:.0f} min -> {args.output}")
    regions = r.get("top_regions")
    if regions and regions["planar_area_mm2"] > 0 and not params.allow_unprintable:
        from ..cspace.printability import percent_text

        why = ", ".join(f"{name} {area:.0f} mm^2" for name, area in
                        sorted(regions["planar_by_part_mm2"].items(), key=lambda kv: -kv[1]))
        print(f"top: {percent_text(regions['conformal_share'])} % conformal shells, the rest planar layers where "
              f"the head cannot leave the design ({why}; --plot shows where)")
    elif not r["printable"]:
        from ..cspace.printability import percent_text

        print(f"warning: the head cannot leave {percent_text(r['unreachable_fraction'])} % of the top on the "
              "design (printed on its C-space anyway with --allow-unprintable, off the design there)",
              file=sys.stderr)
    return EXIT_OK
