"""`nozzlepath plan`: design surface -> collision-free non-planar XY-parallel toolpath -> G-code."""

from __future__ import annotations

import sys

from ..errors import ParameterError, SurfaceError
from ..fileio import check_outputs, json_bytes, png_bytes, read_input, write_outputs
from ..paths.toolpath import EXTRUSION_MODELS, PATTERNS, QUALITY, ExtrusionParams, MachineParams, PlanParams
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
    clearance_default_mm,
    machine_for_printer,
    printer_from_args,
    printer_inputs,
    travel_leg_mm,
    travel_report,
    travel_z_weight,
)

_P, _M = PlanParams(), MachineParams()


def add_parser(sub):
    p = sub.add_parser(
        "plan",
        help="plan non-planar XY-parallel toolpaths on the NL-surface and write G-code",
        description="Plan collision-free XY-parallel toolpaths (the paper's adaptive step and pick rule) "
                    "on the nozzle's C-space and write G-code (G0/G1). Exit 0 done, 2 bad input, "
                    "3 unprintable surface (unless --allow-unprintable). No file is written on failure.",
    )
    add_surface_args(p)
    add_nozzle_args(p)
    p.add_argument("-o", "--output", required=True, metavar="GCODE", help="G-code file to write (.gcode)")
    g = p.add_argument_group("planner (mm, degrees)")
    g.add_argument("--width", type=float, default=_P.width_mm, metavar="MM",
                   help=f"path width w, the largest pick spacing (default {_P.width_mm})")
    g.add_argument("--lambda-max", type=float, default=_P.lambda_max_mm, metavar="MM",
                   help=f"largest step length between NL-points (default {_P.lambda_max_mm})")
    g.add_argument("--tol", type=float, metavar="MM",
                   help=f"tolerance: chord sagitta and line check, and reach unless --reach-tol "
                        f"(default {_P.tol_mm}; 0.003 with --quality)")
    g.add_argument("--reach-tol", type=float, metavar="MM",
                   help="largest tip-to-design gap the printability check accepts (default: --tol)")
    g.add_argument("--angle", type=float, default=_P.angle_deg, metavar="DEG",
                   help="feed direction, degrees counter-clockwise from +x (default 0)")
    g.add_argument("--pattern", choices=PATTERNS,
                   help="oneway: every pass along +feed (the paper's, default); zigzag: alternate; "
                        "fall-line: paths along the surface's gradient, flat regions rastered")
    g.add_argument("--quality", action="store_true",
                   help="the smoothest top: --pattern fall-line --extrusion bead --bead-height 0.1 --tol 0.003 "
                        "(flags given explicitly win)")
    g.add_argument("--pick-schedule", metavar="V:S[,V:S...]",
                   help="from pick coordinate V (mm from the first pass) on, pick spacing at most S mm")
    g.add_argument("--allow-unprintable", action="store_true",
                   help="plan on the NL-surface even where the nozzle cannot reach the design (still collision-free)")
    g.add_argument("--no-perimeters", action="store_true",
                   help="leave out the boundary loops printed before the passes (the paper's passes alone)")
    g.add_argument("--clearance", type=float, metavar="MM",
                   help=f"travel height above everything the travel passes (default: the printer's z-hop; "
                        f"{_P.clearance_mm} with --printer none)")
    e = p.add_argument_group("extrusion")
    e.add_argument("--extrusion", choices=EXTRUSION_MODELS,
                   help="paper: dE = dl * d_n^2 / d_f^2 (eq. 2, default); bead: dE = w * h_bead * dl / (pi d_f^2 / 4) "
                        "(default of fall-line)")
    e.add_argument("--bead-height", type=float, metavar="MM",
                   help="bead height of --extrusion bead (default 0.2; 0.1 for fall-line)")
    e.add_argument("--flow", type=float, default=1.0, help="flow multiplier on every dE (default 1)")
    e.add_argument("--relative-e", action="store_true", help="relative E (M83) instead of absolute (M82)")
    e.add_argument("--retract", type=float, metavar="MM",
                   help="filament retracted before each travel and restored after it (default: the printer's; "
                        "0 with --printer none)")
    m = p.add_argument_group("machine")
    add_feed_args(m, _M)
    m.add_argument("--header", metavar="FILE", help="machine-specific start G-code placed before the generic header")
    m.add_argument("--footer", metavar="FILE", help="machine-specific end G-code placed after the generic footer")
    add_printer_args(p)
    add_report_args(p, json_help="write the plan report as JSON (keys in the README)",
                    plot_help="plot NL-points and NL-lines over the surface, and E per NL-point")
    return p


def _schedule(text):
    if text is None:
        return None
    pairs = []
    for item in str(text).replace(" ", "").split(","):
        try:
            v, s = item.split(":")
            pairs.append((float(v), float(s)))
        except ValueError:
            raise ParameterError(f"--pick-schedule must be V:S pairs separated by commas (mm), got {text!r}") from None
    return tuple(pairs)


def _read_text(path, flag):
    if path is None:
        return None
    raw = read_input(path, f"{flag} file", ParameterError)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{flag}: cannot read {path}: {exc}") from None


# Parameter field -> the flag that sets it, so a refusal names what the user typed.
_FLAGS = {"width_mm": "--width", "lambda_max_mm": "--lambda-max", "tol_mm": "--tol", "reach_tol_mm": "--reach-tol",
          "angle_deg": "--angle", "pick_schedule": "--pick-schedule", "clearance_mm": "--clearance",
          "flow": "--flow", "bead_height": "--bead-height", "feed_mm_min": "--feed",
          "travel_feed_mm_min": "--travel-feed", "retract_mm": "--retract", "z_offset_mm": "--z-offset",
          "offset_mm": "--offset", "bead_height_mm": "--bead-height",
          "no pass crosses the part": "--width/--angle (the part is narrower than one pick spacing)"}


def _naming_flag(exc: ParameterError) -> ParameterError:
    return naming_flag(exc, _FLAGS)


def params_from_args(args):
    """(PlanParams, ExtrusionParams, MachineParams) from the flags; ParameterError naming the flag, before any work."""
    try:
        return _params(args)
    except ParameterError as exc:
        raise _naming_flag(exc) from None


def _params(args):
    pick = lambda value, key, plain: value if value is not None else (QUALITY[key] if args.quality else plain)  # noqa: E731
    pattern = pick(args.pattern, "pattern", _P.pattern)
    fall = pattern == "fall-line"
    model = args.extrusion if args.extrusion is not None else ("bead" if fall or args.quality else "paper")
    bead_height = args.bead_height
    if bead_height is None and model == "bead" and (fall or args.quality):
        bead_height = QUALITY["bead_height_mm"]
    plan_params = PlanParams(
        width_mm=args.width, lambda_max_mm=args.lambda_max, tol_mm=pick(args.tol, "tol_mm", _P.tol_mm),
        angle_deg=args.angle, pattern=pattern, pick_schedule_mm=_schedule(args.pick_schedule),
        allow_unprintable=args.allow_unprintable, reach_tol_mm=args.reach_tol,
        clearance_mm=args.clearance if args.clearance is not None else clearance_default_mm(
            printer_from_args(args), _P.clearance_mm),
        travel_z_weight=travel_z_weight(printer_from_args(args), args.travel_feed),
        travel_leg_mm=travel_leg_mm(printer_from_args(args), args.travel_feed),
        perimeters=not args.no_perimeters,
    )
    extrusion = ExtrusionParams(model=model, flow=args.flow, bead_height_mm=bead_height)
    machine = MachineParams(
        feed_mm_min=args.feed, travel_feed_mm_min=args.travel_feed,
        retract_mm=args.retract if args.retract is not None else _M.retract_mm,
        relative_e=args.relative_e,
        offset_mm=parse_xy(args.offset, "--offset") if args.offset is not None else (0.0, 0.0),
        z_offset_mm=args.z_offset, header=_read_text(args.header, "--header"),
        footer=_read_text(args.footer, "--footer"),
    )
    return plan_params, extrusion, machine


def run(args) -> int:
    plan_params, extrusion, machine = params_from_args(args)
    printer = printer_from_args(args)
    require_suffix(args.output, ".gcode", "-o/--output")
    require_suffix(args.json, ".json", "--json")
    require_suffix(args.plot, ".png", "--plot")
    inputs = dict(surface_inputs(args), **{"--header": args.header, "--footer": args.footer}, **printer_inputs(args))
    outputs = {"-o/--output": args.output, "--json": args.json, "--plot": args.plot}
    check_outputs(inputs, outputs)
    zmap = surface_from_args(args)
    require_nl_surface_memory(zmap)
    nozzle = nozzle_from_args(args)
    from ..cspace.toolhead import head_dict
    from ..gcode.write import render_gcode  # numba: loaded once every argument is checked
    from ..paths.top.planner import plan

    check_design_fits(zmap, printer, machine, offset_given=args.offset is not None, inset_mm=plan_params.width_mm)
    try:
        toolpath = plan(zmap, nozzle, plan_params, extrusion=extrusion, progress=not args.quiet)
    except (ParameterError, SurfaceError) as exc:  # a value only the surface shows to be out of range
        raise _naming_flag(exc) from None
    machine = machine_for_printer(machine, printer, retract_given=args.retract is not None,
                                  offset_given=args.offset is not None, toolpath=toolpath)
    try:
        rendered = render_gcode(toolpath, machine, printer)
    except ParameterError as exc:  # a feed written as F0, a part off the bed
        raise _naming_flag(exc) from None
    text = rendered.text
    report = toolpath.report(machine)
    report.update(travel_report(toolpath.travels), printer=printer.name if printer else "none",
                  offset_mm=list(machine.offset_mm), toolhead=head_dict(nozzle))
    if rendered.est_print_time_s is not None:
        report["est_print_time_s"] = rendered.est_print_time_s
    require_finite_report(report, "--feed, --travel-feed, --retract, --clearance")
    figure = None
    if args.plot:
        from ..plot.plan import plot_plan

        figure = png_bytes(plot_plan(toolpath, zmap))
    write_outputs(inputs, {"-o/--output": (args.output, text.encode("utf-8")),
                           "--json": (args.json, json_bytes(report)) if args.json else None,
                           "--plot": (args.plot, figure) if args.plot else None})
    r = report
    print(f"planned {r['n_passes']} passes on {r['n_lines']} raster lines, {r['n_points']} NL-points; "
          f"extruded path {r['extrude_length_mm']:.1f} mm, travel {r['travel_length_mm']:.1f} mm, "
          f"E {r['e_total']:.3f} mm; max deviation {r['max_deviation_mm']:.4f} mm; "
          f"about {r['est_print_time_s']:.0f} s -> {args.output}")
    if not r["printable"]:
        from ..cspace.printability import percent_text

        print(f"warning: the nozzle cannot reach {percent_text(r['unreachable_fraction'])} % of the part "
              "(planned on the NL-surface anyway: collision-free, but off the design there)", file=sys.stderr)
    return EXIT_OK
