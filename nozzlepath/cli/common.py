"""Flags and plumbing shared by every CLI verb: surface and nozzle options, exit codes, error reporting."""

from __future__ import annotations

import argparse
import math
import sys

from ..checks import parse_pair
from ..cspace.nozzle import Nozzle, load_nozzle, nozzle_from_mapping
from ..errors import NozzlePathError, ParameterError, UnprintableError
from ..surface.zmap import load_zmap

EXIT_OK, EXIT_BAD_INPUT, EXIT_UNPRINTABLE = 0, 2, 3


def add_surface_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("surface", help="design surface: .npy (2-D heights, mm) or .npz (keys z, spacing, origin)")
    p.add_argument(
        "--spacing", type=float, default=None, metavar="MM",
        help="grid spacing of a .npy Z-map in mm (default 0.1; overrides an .npz's own)",
    )


def add_nozzle_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("nozzle (mm, degrees)")
    g.add_argument("--nozzle", metavar="FILE", help="TOML or JSON file with the nozzle fields; flags override it")
    g.add_argument("--tip-diameter", type=float, metavar="MM", help="flat tip face diameter (default 0 = point tip)")
    g.add_argument("--half-angle", type=float, metavar="DEG", help="cone half-angle from the nozzle axis (default 40)")
    g.add_argument("--cone-height", type=float, metavar="MM", help="cone height above the tip (default 2.0)")
    g.add_argument("--body-diameter", type=float, metavar="MM", help="shoulder at the cone top out to this diameter")
    g.add_argument("--block", metavar="WxD", help="heater block footprint W x D (x by y) in mm, e.g. 20x16")
    g.add_argument("--block-height", type=float, metavar="MM", help="height of the block's flat bottom above the tip")
    g.add_argument("--block-offset", metavar="DX,DY", help="block centre offset from the nozzle axis (default 0,0)")
    g.add_argument("--aperture", type=float, metavar="MM", help="aperture diameter d_n (default 0.4)")
    g.add_argument("--filament-diameter", type=float, metavar="MM", help="filament diameter d_f (default 1.75)")


_NOZZLE_FLAGS = ("tip_diameter", "half_angle", "cone_height", "body_diameter", "block", "block_height",
                 "block_offset", "aperture", "filament_diameter")


def nozzle_from_args(args) -> Nozzle:
    base = load_nozzle(args.nozzle) if args.nozzle else Nozzle()
    given = {k: getattr(args, k) for k in _NOZZLE_FLAGS if getattr(args, k) is not None}
    return nozzle_from_mapping(given, base=base) if given else base


def surface_from_args(args):
    return load_zmap(args.surface, spacing_mm=args.spacing)


def surface_inputs(args) -> dict:
    """The input files of a surface verb: flag -> path (None where not given), for ``fileio.check_outputs``."""
    return {"SURFACE": args.surface, "--nozzle": getattr(args, "nozzle", None)}


def run_guarded(func, args) -> int:
    """Run a verb; turn nozzlepath's refusals into a message on stderr and the documented exit code."""
    try:
        return func(args)
    except UnprintableError as exc:
        print(f"nozzlepath: unprintable: {exc}", file=sys.stderr)
        return EXIT_UNPRINTABLE
    except NozzlePathError as exc:  # InputError and every other deliberate refusal
        print(f"nozzlepath: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


def parse_xy(text, flag: str) -> tuple[float, float]:
    """'110,90' -> (110.0, 90.0) mm; ParameterError naming ``flag`` otherwise."""
    return parse_pair(text, flag, ",")


def _non_finite(value, key=""):
    """(key path, value) of every float in a nested report (dicts, lists) that is inf or NaN."""
    if isinstance(value, dict):
        return [bad for k, v in value.items() for bad in _non_finite(v, f"{key}.{k}" if key else str(k))]
    if isinstance(value, (list, tuple)):
        return [bad for k, v in enumerate(value) for bad in _non_finite(v, f"{key}[{k}]")]
    return [(key, value)] if isinstance(value, float) and not math.isfinite(value) else []


def require_finite_report(report: dict, hint: str) -> None:
    """ParameterError naming the report's non-finite numbers (their JSON cannot be written); call before any output.

    ``hint`` names the options whose out-of-range values lead there.
    """
    bad = _non_finite(report)
    if bad:
        listed = ", ".join(f"{k} = {v}" for k, v in bad)
        raise ParameterError(f"the report would hold non-finite numbers ({listed}): a value is out of the range "
                             f"of floating point ({hint})")
