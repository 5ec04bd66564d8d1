"""``--target-rms`` and ``--quality``: the whole-part tuner's target on the command line, and ``slice``'s tuned
parameters.

The tuner lives in ``optim`` (it needs cvxpy, which ``nozzlepath`` does not), above the CLI in the pipeline:
:func:`tuned_slice_params` imports it inside the function, only when a target is given.
"""

from __future__ import annotations

from ..errors import ParameterError
from ..limits import TOLERANCE_MM
from ..paths.part.slice_params import QUALITY_RMS_MM


def add_target_args(group) -> None:
    """--target-rms and --quality, one or the other."""
    t = group.add_mutually_exclusive_group()
    t.add_argument("--target-rms", type=float, metavar="MM",
                   help="top interior RMS target: the whole-part tuner (optim.part_tune, needs cvxpy) chooses the "
                        "layer height, shells and their beads, the top's gap and tol and lambda_max for the printer "
                        "at the fastest predicted print time that meets it")
    t.add_argument("--quality", choices=tuple(QUALITY_RMS_MM),
                   help="the target by name: " + ", ".join(f"{k} {v:g} mm" for k, v in QUALITY_RMS_MM.items()))


def target_rms_mm(args) -> float | None:
    """The RMS target (mm) --target-rms or --quality gives, None when neither; ParameterError naming the flag."""
    if args.target_rms is not None:
        return TOLERANCE_MM.check("--target-rms", args.target_rms)
    return QUALITY_RMS_MM[args.quality] if args.quality else None


def tuned_slice_params(args, printer, params, machine):
    """``params`` with the tuner's verified choice for the surface of ``args`` on ``printer`` (unchanged without a
    target; :func:`optim.part_tune.verify_part` refits and re-solves where a slice misses the target), and the
    tuner's report (None without one)."""
    rms = target_rms_mm(args)
    if rms is None:
        return params, None
    if printer is None:
        raise ParameterError("--printer: --target-rms and --quality need a printer (its motion limits time the "
                             "part), got 'none'")
    from optim.part_tune import PartTuneParams, tune_part, verify_part  # optim sits above the CLI: only when asked

    from .common import nozzle_from_args, surface_from_args

    zmap, nozzle = surface_from_args(args), nozzle_from_args(args)
    result = tune_part(zmap, nozzle, printer, machine, PartTuneParams.for_printer(printer, rms), base=params)
    check = verify_part(result, zmap, nozzle, printer, machine)
    return check.result.slice_params, dict(check.result.to_dict(), **check.to_dict())
