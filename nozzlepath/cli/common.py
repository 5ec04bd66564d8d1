"""Flags and plumbing shared by every CLI verb: surface and nozzle options, exit codes, error reporting."""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import warnings

from ..checks import parse_pair
from ..cspace.nozzle import Nozzle, load_nozzle, nozzle_from_mapping
from ..errors import CollisionError, NozzleError, NozzlePathError, ParameterError, SurfaceWarning, UnprintableError
from ..fileio import INTERRUPTED
from ..limits import POSITION_MM
from ..memory import NL_SURFACE_BYTES_PER_NODE, require_memory
from ..surface.load import load_surface

EXIT_OK, EXIT_BAD_INPUT, EXIT_UNPRINTABLE, EXIT_COLLISION = 0, 2, 3, 4
#: simulate: the G-code leaves most of the surface uncovered (the file and the surface do not line up).
EXIT_MISMATCH = 5
#: Exit status of a call stopped by Ctrl-C (SIGINT): 128 + 2, as a shell reports a process killed by it.
EXIT_INTERRUPTED = 130


_SURFACE_HELP = ("design surface: Z-map .npy (2-D heights, mm) or .npz (keys z, spacing, origin), mesh (.stl .3mf "
                 ".obj .ply .off) or height image (.png .tif .tiff)")


def add_surface_args(p: argparse.ArgumentParser, flag: str | None = None) -> None:
    """The surface input (positional, or the option ``flag``) and the flags that turn a mesh or image into a Z-map."""
    if flag is None:
        p.add_argument("surface", help=_SURFACE_HELP)
    else:
        p.add_argument(flag, dest="surface", required=True, help=_SURFACE_HELP)
    g = p.add_argument_group("surface input (README: inputs)")
    g.add_argument("--spacing", type=float, metavar="MM",
                   help="grid spacing in mm of a .npy or a mesh's Z-map (default 0.1; overrides an .npz's own)")
    g.add_argument("--origin", metavar="X,Y", help="place grid node (0, 0) at X,Y mm (default: the input's own)")
    g.add_argument("--center", action="store_true", help="centre the part's bounding box on X,Y = 0,0")
    g.add_argument("--units", choices=("um", "mm", "cm", "m", "inch", "ft"),
                   help="unit of a mesh file's coordinates (default: a 3MF's own, else mm)")
    g.add_argument("--rotate-x", type=float, metavar="DEG", help="rotate a mesh about X first (degrees)")
    g.add_argument("--rotate-y", type=float, metavar="DEG", help="then about Y (degrees)")
    g.add_argument("--keep-z", action="store_true", help="keep a mesh's own z (default: its lowest point at z = 0)")
    g.add_argument("--size", metavar="W,H", help="an image's whole width and height in mm")
    g.add_argument("--pixel", type=float, metavar="MM", help="an image's pixel pitch in mm (default: a GeoTIFF's, "
                   "else 0.1)")
    g.add_argument("--height", type=float, metavar="MM", help="relief of a grey image, black to white (default 2)")
    g.add_argument("--base", type=float, metavar="MM", help="height of an image's black or lowest pixel (default 1)")
    g.add_argument("--invert", action="store_true", help="an image's dark is high (lithophanes)")
    g.add_argument("--z-scale", type=float, metavar="K", help="multiply an image's relief (GeoTIFF heights) by K")


def add_nozzle_args(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("nozzle (mm, degrees)")
    g.add_argument("--nozzle", metavar="FILE", help="TOML or JSON file with the nozzle fields; flags override it")
    g.add_argument("--toolhead", metavar="NAME|FILE.toml|printer|none",
                   help="a whole toolhead instead of --nozzle: a TOML file with a [toolhead] table, a built-in "
                        "printer's head (ender3, mk3s, ...), 'printer' for the head of --printer, or 'none' for the "
                        "nozzle flags alone; the nozzle flags override it (default: none, the paper's point tip; "
                        "docs: toolheads, hybrid)")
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


# How a Nozzle refusal starts -> the fields it is about (longest first where one name starts another).
_NOZZLE_MESSAGE_FIELDS = (("tip_diameter", ("tip_diameter",)), ("half_angle", ("half_angle",)),
                          ("cone_height", ("cone_height",)), ("body_diameter", ("body_diameter",)),
                          ("block_height", ("block_height",)), ("block_offset", ("block_offset",)),
                          ("block offset", ("block_offset",)), ("block", ("block",)),
                          ("a heater block", ("block", "block_height")), ("aperture", ("aperture",)),
                          ("filament_diameter", ("filament_diameter",)))


def add_feed_args(group, machine, *, profile_feeds: bool = False) -> None:
    """--feed, --travel-feed, --offset, --z-offset: the machine flags of every verb that writes G-code
    (defaults from ``machine``, a MachineParams; with ``profile_feeds`` --feed defaults to None, the printer
    profile's feeds per feature)."""
    if profile_feeds:
        group.add_argument("--feed", type=float, metavar="MM_MIN",
                           help="print feed rate of every G1 move (default: the printer profile's feed for each "
                                "feature, within its speed and hotend flow limits; "
                                f"{machine.feed_mm_min:g} with --printer none)")
    else:
        group.add_argument("--feed", type=float, default=machine.feed_mm_min, metavar="MM_MIN",
                           help=f"print feed rate of G1 moves (default {machine.feed_mm_min:g})")
    group.add_argument("--travel-feed", type=float, default=machine.travel_feed_mm_min, metavar="MM_MIN",
                       help=f"travel feed rate of G0 moves (default {machine.travel_feed_mm_min:g})")
    group.add_argument("--offset", metavar="X,Y", help="G-code X,Y of grid node (0, 0) in mm (default: the part "
                       "centred on the printer's bed; 0,0 with --printer none); written into the file's placement "
                       "comment, which simulate reads")
    group.add_argument("--z-offset", type=float, default=machine.z_offset_mm, metavar="MM",
                       help="added to every Z (default 0)")


def add_report_args(p: argparse.ArgumentParser, *, json_help: str, plot_help: str) -> None:
    """The "reports" group: --json, --plot and --quiet."""
    o = p.add_argument_group("reports")
    o.add_argument("--json", metavar="REPORT", help=json_help)
    o.add_argument("--plot", metavar="PNG", help=plot_help)
    o.add_argument("--quiet", action="store_true", help="no progress bar")


def toolhead_from_args(args) -> Nozzle | None:
    """The head ``--toolhead`` names; None for the nozzle flags alone (not given, or ``--toolhead none``).
    NozzleError naming the flag.

    The printer's head is not yet the default: with a flat tip face the planner's descending runs leave end caps
    that later runs press into, which the self-check refuses (docs: hybrid), so the default stays the point tip.
    """
    from ..cspace.toolhead import load_toolhead
    from ..gcode.printer import builtin_names, builtin_printer, resolve_printer

    spec = getattr(args, "toolhead", None)
    if spec is None or spec == "none":
        return None

    if args.nozzle:
        raise NozzleError("--toolhead: give --nozzle FILE or --toolhead, not both")
    try:
        if spec.endswith(".toml"):
            return load_toolhead(spec)
        if spec == "printer":
            if not hasattr(args, "printer"):
                raise NozzleError(f"'printer' names the head of --printer, which this verb does not take; name a "
                                  f"built-in printer's head ({', '.join(builtin_names())}) or a .toml file")
            printer = resolve_printer(args.printer)
            if printer is None:
                raise NozzleError("'printer' with --printer none: a bare toolpath has no printer, so no head")
            head, source = printer.toolhead, f"printer {printer.name!r}"
        elif spec in builtin_names():
            head, source = builtin_printer(spec).toolhead, f"built-in printer {spec!r}"
        else:
            raise NozzleError(f"{spec!r} is no built-in printer ({', '.join(builtin_names())}), 'printer' or a "
                              ".toml file")
    except (NozzleError, ParameterError) as exc:
        raise NozzleError(f"--toolhead: {exc}") from None
    if head is None:
        raise NozzleError(f"--toolhead: {source} declares no [toolhead]")
    return head


def nozzle_from_args(args) -> Nozzle:
    """The nozzle of ``--nozzle FILE`` or ``--toolhead`` with the nozzle flags over it; a refusal names the flag the
    user typed."""
    head = toolhead_from_args(args)
    base = head if head is not None else load_nozzle(args.nozzle) if args.nozzle else Nozzle()
    given = {k: getattr(args, k) for k in _NOZZLE_FLAGS if getattr(args, k) is not None}
    try:
        return nozzle_from_mapping(given, base=base) if given else base
    except NozzleError as exc:
        text = str(exc)
        fields = next((f for start, f in _NOZZLE_MESSAGE_FIELDS if text.startswith(start)), ())
        flags = [f"--{k.replace('_', '-')}" for k in fields if k in given]
        if flags:
            raise NozzleError(f"{'/'.join(flags)}: {text}") from None
        raise


def surface_from_args(args):
    """The ZMap of ``args.surface`` with the surface flags; SurfaceWarnings are printed to stderr."""
    options = dict(
        spacing_mm=args.spacing, origin_mm=parse_xy(args.origin, "--origin") if args.origin else None,
        center=args.center, units=args.units, rotate_x_deg=args.rotate_x, rotate_y_deg=args.rotate_y,
        keep_z=args.keep_z, size_mm=parse_pair(args.size, "--size", low=0, low_open=True) if args.size else None,
        pixel_mm=args.pixel, height_mm=args.height, base_mm=args.base, invert=args.invert, z_scale=args.z_scale,
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SurfaceWarning)
        zmap = load_surface(args.surface, **options)
    for w in caught:
        if issubclass(w.category, SurfaceWarning):
            print(f"nozzlepath: warning: {w.message}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return zmap


def naming_flag(exc: ParameterError, flags: dict) -> ParameterError:
    """``exc`` with the flag the user typed in front, where its message starts with a field name of ``flags``
    (field name -> flag; the longest name that matches wins)."""
    text = str(exc)
    key = next((k for k in sorted(flags, key=len, reverse=True) if text.startswith(k)), None)
    return exc if key is None else ParameterError(f"{flags[key]}: {text}")


def require_nl_surface_memory(zmap) -> None:
    """Refuse, before the work, an NL-surface of ``zmap`` larger than the free memory (naming the grid)."""
    ny, nx = zmap.shape
    half = max(2, int(((nx * ny) ** 0.5) / 2))
    require_memory(nx * ny * NL_SURFACE_BYTES_PER_NODE, f"the NL-surface of a {nx} x {ny} grid",
                   f"give a mesh a coarser --spacing or an image fewer pixels (e.g. {half} x {half} nodes need a "
                   "quarter)")


def surface_inputs(args) -> dict:
    """The input files of a surface verb: flag -> path (None where not given), for ``fileio.check_outputs``."""
    head = getattr(args, "toolhead", None)
    return {"SURFACE": args.surface, "--nozzle": getattr(args, "nozzle", None),
            "--toolhead": head if head is not None and head.endswith(".toml") else None}


def interrupted() -> int:
    """Say "interrupted" on stderr (one line, no traceback) and return :data:`EXIT_INTERRUPTED`."""
    print("nozzlepath: interrupted", file=sys.stderr)
    return EXIT_INTERRUPTED


def _on_sigint(signum, frame):
    """Python's own Ctrl-C (``KeyboardInterrupt``), remembered in :data:`~nozzlepath.fileio.INTERRUPTED`."""
    INTERRUPTED.set()
    raise KeyboardInterrupt


def _quiet_unraisable(previous):
    """An ``unraisablehook`` that drops the KeyboardInterrupt a ctypes callback could not raise (the handler
    has recorded it; Python would print its traceback) and passes everything else to ``previous``."""
    def hook(unraisable):
        if not (isinstance(unraisable.exc_value, KeyboardInterrupt) and INTERRUPTED.is_set()):
            previous(unraisable)
    return hook


def run_guarded(func, args) -> int:
    """Run a verb; turn nozzlepath's refusals into a message on stderr and the documented exit code.

    Ctrl-C becomes :func:`interrupted` (exit 130); :func:`~nozzlepath.fileio.write_outputs` has then left
    none of the call's outputs behind. A Ctrl-C counts even where a library swallowed its ``KeyboardInterrupt``
    (the handler remembers it: no output is written and the call still exits 130). Running out of memory is a
    message and exit 2.
    """
    own = threading.current_thread() is threading.main_thread() and \
        signal.getsignal(signal.SIGINT) is signal.default_int_handler
    INTERRUPTED.clear()
    hook = sys.unraisablehook
    if own:
        signal.signal(signal.SIGINT, _on_sigint)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # a mask inherited from the parent process
        sys.unraisablehook = _quiet_unraisable(hook)
    try:
        code = func(args)
    except KeyboardInterrupt:
        code = EXIT_INTERRUPTED
    except MemoryError:  # a size no limit caught before the work: still a message, not a traceback
        print("nozzlepath: error: out of memory: the work needs more memory than this machine has free; give the "
              "surface a coarser --spacing (or a smaller image or mesh); no output was written", file=sys.stderr)
        code = EXIT_BAD_INPUT
    except UnprintableError as exc:
        print(f"nozzlepath: unprintable: {exc}", file=sys.stderr)
        code = EXIT_UNPRINTABLE
    except CollisionError as exc:
        print(f"nozzlepath: collision: {exc}", file=sys.stderr)
        code = EXIT_COLLISION
    except NozzlePathError as exc:  # InputError and every other deliberate refusal
        print(f"nozzlepath: error: {exc}", file=sys.stderr)
        code = EXIT_BAD_INPUT
    finally:
        if own:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            sys.unraisablehook = hook
    if code == EXIT_INTERRUPTED or INTERRUPTED.is_set():
        INTERRUPTED.clear()
        return interrupted()
    return code


def parse_xy(text, flag: str) -> tuple[float, float]:
    """'110,90' -> (110.0, 90.0) mm, each within :data:`~nozzlepath.limits.POSITION_MM`; ParameterError naming
    ``flag`` otherwise."""
    return parse_pair(text, flag, ",", low=POSITION_MM.low, high=POSITION_MM.high)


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
