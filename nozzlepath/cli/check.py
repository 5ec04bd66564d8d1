"""`nozzlepath check`: can this nozzle print this surface? Where not, why, and which nozzle would."""

from __future__ import annotations

from ..cspace.printability import DEFAULT_TOL_MM, check_printability, validate_tol
from ..errors import ParameterError
from ..fileio import check_outputs, json_bytes, png_bytes, write_outputs
from ..gcode.printer import DEFAULT_PRINTER, builtin_names
from .common import (
    EXIT_OK,
    EXIT_UNPRINTABLE,
    add_nozzle_args,
    add_surface_args,
    naming_flag,
    nozzle_from_args,
    require_nl_surface_memory,
    surface_from_args,
    surface_inputs,
)
from .paths import require_suffix
from .printer_args import printer_inputs


def add_parser(sub):
    p = sub.add_parser(
        "check",
        help="printability check: unreachable area, largest gap, limiting nozzle part, nozzle that would do",
        description="Exit 0 if the head leaves the whole surface within --tol (its tip face, cone and every part "
                    "above them: --toolhead printer checks the head of --printer), 3 if not.",
    )
    add_surface_args(p)
    add_nozzle_args(p)
    p.add_argument("--printer", metavar="NAME|FILE.toml|none",
                   help=f"printer whose head --toolhead printer checks: a built-in one ({', '.join(builtin_names())};"
                        f" default {DEFAULT_PRINTER}) or a TOML profile")
    p.add_argument("--tol", type=float, default=DEFAULT_TOL_MM, metavar="MM",
                   help=f"largest allowed gap between tip and surface (default {DEFAULT_TOL_MM})")
    p.add_argument("--json", metavar="REPORT", help="write the report as JSON")
    p.add_argument("--plot", metavar="GAP.png", help="plot surface, NL-surface and gap field")
    return p


def run(args) -> int:
    try:
        tol = validate_tol(args.tol)
    except ParameterError as exc:
        raise naming_flag(exc, {"tol_mm": "--tol"}) from None
    require_suffix(args.json, ".json", "--json")
    require_suffix(args.plot, ".png", "--plot")
    inputs = dict(surface_inputs(args), **printer_inputs(args))
    check_outputs(inputs, {"--json": args.json, "--plot": args.plot})
    zmap = surface_from_args(args)
    nozzle = nozzle_from_args(args)
    require_nl_surface_memory(zmap)
    from ..cspace.nlsurface import nl_surface  # numba: loaded once every argument is checked

    nls = nl_surface(zmap, nozzle)
    report = check_printability(nls, tol)
    from ..cspace.toolhead import head_dict, head_text

    print(f"head: {head_text(nozzle)}")
    print(report.summary())
    figure = None
    if args.plot:
        from ..plot.check import gap_figure

        figure = png_bytes(gap_figure(nls, report))
    data = dict(report.to_dict(), toolhead=head_dict(nozzle))
    write_outputs(inputs, {"--json": (args.json, json_bytes(data)) if args.json else None,
                           "--plot": (args.plot, figure) if args.plot else None})
    return EXIT_OK if report.printable else EXIT_UNPRINTABLE
