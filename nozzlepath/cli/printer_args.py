"""``--printer`` for every verb that writes G-code: the profile, its defaults, placement and the report keys."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import ParameterError
from ..gcode.printer import DEFAULT_PRINTER, FEED_KEYS, PrinterProfile, builtin_names, resolve_printer

#: Run features laid as conformal shells (their tallest bead is the lowest shell's thickest); the rest are planar.
SHELL_FEATURES = ("skin", "top_skin", "skin_perimeter")


def add_printer_args(p) -> None:
    g = p.add_argument_group("printer")
    g.add_argument("--printer", metavar="NAME|FILE.toml|none",
                   help=f"printer profile: a built-in one ({', '.join(builtin_names())}; default {DEFAULT_PRINTER}), "
                        "a TOML file, or 'none' for the bare toolpath (no start/end code, annotations or feed "
                        "limits). With a printer the part is centred on the bed unless --offset is given")


def printer_from_args(args) -> PrinterProfile | None:
    """The profile ``--printer`` names (None for 'none'); ParameterError naming the flag."""
    try:
        return resolve_printer(args.printer)
    except ParameterError as exc:
        raise ParameterError(f"--printer: {exc}") from None


def printer_inputs(args) -> dict:
    """The profile file among a call's inputs (so no output overwrites it)."""
    spec = args.printer
    return {"--printer": spec} if spec is not None and spec.endswith(".toml") else {}


def clearance_default_mm(printer: PrinterProfile | None, plain_mm: float) -> float:
    """Travel clearance when none is given: the printer's z-hop, else ``plain_mm``."""
    return plain_mm if printer is None else printer.z_hop_mm


def travel_z_weight(printer: PrinterProfile | None, travel_feed_mm_min: float) -> float:
    """XY travel speed over Z speed on ``printer`` (the cost of 1 mm of Z in mm of XY); 0 without a printer."""
    if printer is None or not travel_feed_mm_min > 0:  # a bad feed is refused by MachineParams, naming it
        return 0.0
    lim = printer.limits
    xy = min(travel_feed_mm_min / 60.0, lim.max_velocity_mm_s, lim.max_feed_mm_s[0], lim.max_feed_mm_s[1])
    return xy / lim.max_feed_mm_s[2]


def travel_leg_mm(printer: PrinterProfile | None, travel_feed_mm_min: float) -> float:
    """What starting and stopping a travel leg costs on ``printer``, in mm of XY travel (v^2 / a); 0 without one."""
    if printer is None or not travel_feed_mm_min > 0:
        return 0.0
    lim = printer.limits
    xy = min(travel_feed_mm_min / 60.0, lim.max_velocity_mm_s, lim.max_feed_mm_s[0], lim.max_feed_mm_s[1])
    return xy * xy / lim.accel_mm_s2


def machine_for_printer(machine, printer: PrinterProfile | None, *, retract_given: bool, offset_given: bool,
                        toolpath=None):
    """``machine`` with the printer's retraction (unless given) and, with a toolpath, the part centred on its bed."""
    if printer is None:
        return machine
    changes = {"retract_feed_mm_min": printer.retract_feed_mm_min}
    if not retract_given:
        changes["retract_mm"] = printer.retract_mm
    if toolpath is not None and not offset_given:
        from ..gcode.write import centred_offset_mm

        changes["offset_mm"] = centred_offset_mm(toolpath, printer)
    return dataclasses.replace(machine, **changes)


def profile_feeds(machine, printer: PrinterProfile, params):
    """``machine`` printing every feature at ``printer``'s feed for it (:meth:`PrinterProfile.feature_feed_mm_min`),
    each lowered to the printer's XY speed limit and to its hotend's flow (``max_flow_mm3_s``) through the
    feature's tallest bead of ``params`` (a SliceParams: the planar layers' height, or the lowest shell's thickest
    bead) at the bead width; ``feed_mm_min`` (features without a key) is the print feed, lowered the same way."""
    lim = printer.limits
    xy = 60.0 * min(lim.max_velocity_mm_s, lim.max_feed_mm_s[0], lim.max_feed_mm_s[1])
    w, stair = params.layers.width_mm, params.stair
    planar_mm, shell_mm = max(stair.first_layer_mm, stair.layer_mm), max(stair.max_bead_mm, stair.skin_mm)

    def bounded(feed, height_mm):
        flow = math.inf if printer.max_flow_mm3_s is None else 60.0 * printer.max_flow_mm3_s / (w * height_mm)
        return min(feed, xy, flow)

    feeds = tuple((f, bounded(printer.feature_feed_mm_min(f), shell_mm if f in SHELL_FEATURES else planar_mm))
                  for features in FEED_KEYS.values() for f in features)
    return dataclasses.replace(machine, feed_mm_min=bounded(printer.print_feed_mm_min, max(planar_mm, shell_mm)),
                               feature_feeds_mm_min=feeds)


def check_design_fits(zmap, printer: PrinterProfile | None, machine, *, offset_given: bool, inset_mm: float) -> None:
    """Refuse, before any planning, a design that cannot fit ``printer``'s bed (ParameterError, as after slicing).

    The design's material box (grid nodes with a height) is placed as the G-code will be: at ``machine.offset_mm``
    with ``offset_given``, else centred on the bed; its XY box shrunk by ``inset_mm`` on each side (a toolpath may
    stay that far inside the design's edge) and its top lowered by it (the top lies on the design within a
    tolerance) must fit, or no toolpath of it can. The toolpath's own box is checked again when it is written.
    """
    if printer is None or not zmap.mask.any():
        return
    rows, cols = np.flatnonzero(zmap.mask.any(axis=1)), np.flatnonzero(zmap.mask.any(axis=0))
    h = zmap.spacing_mm
    lo, hi = np.array([cols[0] * h, rows[0] * h]), np.array([cols[-1] * h, rows[-1] * h])
    if offset_given:
        shift = np.asarray(machine.offset_mm, float)
    else:
        centre = 0.5 * (np.asarray(printer.bed_origin_mm) + np.asarray(printer.bed_max_mm))
        shift = centre - 0.5 * (lo + hi)
    top = float(np.nanmax(zmap.z)) + machine.z_offset_mm

    def box(inset):
        (x0, y0), (x1, y1) = lo + shift + inset, np.maximum(hi - inset, lo + inset) + shift
        return (float(x0), float(y0), 0.0), (float(x1), float(y1), top - inset)

    try:
        printer.check_fits(box(inset_mm))
    except ParameterError:
        printer.check_fits(box(0.0))  # the message gives the design's own box (it cannot fit either)
        raise


def travel_report(travels) -> dict:
    """``lifts`` (travels that rise) and ``z_travel_mm`` (the sum of |dz| over every travel, mm)."""
    dz = [np.diff(np.asarray(t, float)[:, 2]) for t in travels]
    return {"lifts": int(sum(bool((d > 0).any()) for d in dz)),
            "z_travel_mm": float(sum(np.abs(d).sum() for d in dz))}
