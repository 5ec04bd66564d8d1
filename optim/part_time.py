"""Slice, time and simulate one whole-part choice: the measurement the whole-part tuner calibrates on and verifies with.

:func:`measure` runs the slicer (:func:`nozzlepath.paths.part.slice.slice_part`), the one G-code writer with the
printer's start and end code, the printer's motion model (:func:`nozzlepath.gcode.motion.estimate_gcode`: the
Klipper planner, Z speed included) and the print simulator (top interior RMS and p99 of H - S), and splits the
time into the shares the model scales (:class:`TimeShares`): per ``;LAYER_CHANGE`` block, a planar layer's solid
infill (its count does not change with the layer height), the rest of the planar layers (their count goes as
1 / layer height), each inner shell and the top shell; every travel counts with the block it is in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nozzlepath.cspace.nozzle import Nozzle
from nozzlepath.gcode.printer import PrinterProfile
from nozzlepath.paths.part.slice_params import SliceParams
from nozzlepath.paths.toolpath import MachineParams
from nozzlepath.surface.zmap import ZMap

#: The G-code type of the planar layers' solid infill (:data:`nozzlepath.gcode.write.FEATURE_TYPES`).
SOLID_TYPE = "Solid infill"


@dataclass(frozen=True)
class TimeShares:
    """A print time split as the model scales it (s): ``body_var`` (perimeters, sparse infill and their travels of
    the planar layers), ``body_fixed`` (their solid infill, start and end code), ``inner`` (each inner shell's, a
    tuple, lowest first) and ``top`` (the top shell's)."""

    body_var_s: float
    body_fixed_s: float
    inner_s: tuple
    top_s: float

    @property
    def total_s(self) -> float:
        return self.body_var_s + self.body_fixed_s + sum(self.inner_s) + self.top_s


@dataclass(frozen=True)
class Measured:
    """One sliced choice, measured: print time (s) and its shares, top interior RMS and p99 (mm), the G-code."""

    time_s: float
    shares: TimeShares
    rms_mm: float
    p99_mm: float
    uncovered_share: float
    runs: int
    z_travel_mm: float
    gcode: str
    report: dict


def time_shares(text: str, printer: PrinterProfile, n_shells: int) -> TimeShares:
    """Split the motion model's time of ``text`` (written for ``printer``) into :class:`TimeShares`: the last
    ``n_shells`` ``;LAYER_CHANGE`` blocks are the shells, the ones before them the planar layers."""
    from nozzlepath.gcode.motion import estimate_gcode
    from nozzlepath.gcode.read import parse_gcode

    est = estimate_gcode(text, printer.limits, source="the tuned slice")
    moves = parse_gcode(text, source="the tuned slice")
    changes = np.array([k for k, raw in enumerate(text.splitlines(), start=1) if raw.startswith(";LAYER_CHANGE")])
    n_layers = changes.size - n_shells
    block = np.searchsorted(changes, est.line, side="right") - 1  # -1: the start code
    t = est.move_time_s
    end = changes.size
    last_move = block == end - 1
    # The end code follows the last run; its moves are those after the last extruding move of the file.
    after = np.zeros(t.shape, dtype=bool)
    extruding = np.flatnonzero(moves.deposit_mm > 0)
    if extruding.size:
        after[extruding[-1] + 1:] = True
    names = moves.feature_names
    solid = np.array([f >= 0 and names[f] == SOLID_TYPE for f in moves.feature])
    fixed = (block < 0) | (after & last_move) | ((block < n_layers) & (block >= 0) & solid)
    body_var = (block >= 0) & (block < n_layers) & ~fixed
    shell = np.where(fixed | (block < n_layers), -1, block - n_layers)
    inner = tuple(float(t[shell == j].sum()) for j in range(n_shells - 1))
    top = float(t[shell == n_shells - 1].sum()) if n_shells else 0.0
    return TimeShares(float(t[body_var].sum()), float(t[fixed].sum() + est.dwell_s), inner, top)


def machine_for(printer: PrinterProfile, machine: MachineParams, part, params: SliceParams) -> MachineParams:
    """``machine`` with the printer's retraction and the part centred on its bed (as ``slice`` places it); where
    ``machine`` prints features at their own feeds (``slice`` without ``--feed``: the profile's), the profile's
    feeds through the beads of ``params`` (their flow bound changes with the bead heights)."""
    from nozzlepath.cli.printer_args import machine_for_printer, profile_feeds

    if machine.feature_feeds_mm_min:
        machine = profile_feeds(machine, printer, params)
    return machine_for_printer(machine, printer, retract_given=False, offset_given=False, toolpath=part)


def measure(zmap: ZMap, nozzle: Nozzle, params: SliceParams, machine: MachineParams,
            printer: PrinterProfile) -> Measured:
    """Slice ``zmap`` with ``params``, write it for ``printer``, time it and simulate its top."""
    from nozzlepath.cli.printer_args import travel_report
    from nozzlepath.gcode.read import parse_gcode
    from nozzlepath.gcode.write import render_gcode
    from nozzlepath.paths.part.slice import report, slice_part
    from nozzlepath.sim.simulate import SimulationParams, simulate

    part = slice_part(zmap, nozzle, params)
    m = machine_for(printer, machine, part, params)
    rendered = render_gcode(part, m, printer)
    shares = time_shares(rendered.text, printer, part.n_shells)
    sim = simulate(parse_gcode(rendered.text, source="the tuned slice"), zmap,
                   SimulationParams(offset_mm=m.offset_mm, z_offset_mm=m.z_offset_mm,
                                    bead_width_mm=params.layers.width_mm), nozzle=nozzle)
    top = sim.report["interior"]
    rep = report(part, nozzle, feed_mm_min=m.feed_mm_min, travel_feed_mm_min=m.travel_feed_mm_min,
                 retract_mm=m.retract_mm, retract_feed_mm_min=m.retract_feed_mm_min,
                 retract_min_travel_mm=m.retract_min_travel_mm)
    z = travel_report(part.travels)["z_travel_mm"]
    return Measured(time_s=float(rendered.est_print_time_s), shares=shares, rms_mm=float(top["rms_mm"]),
                    p99_mm=float(top["p99_abs_mm"]), uncovered_share=float(top["uncovered_share"]),
                    runs=len(part.runs), z_travel_mm=z, gcode=rendered.text, report=rep)
