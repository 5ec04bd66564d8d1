"""Toolpaths for the writer's tests, fixed in data/bump_toolpaths.npz (so a planner change cannot move them).

``data/bare_bump_{oneway,zigzag}.gcode`` are what the writer of commit 31b53a9 (before printer
profiles) wrote for them, with the title and placement lines of issue 20 in place of the old title; ``--printer
none`` must keep writing exactly these bytes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from nozzlepath.paths.toolpath import ExtrusionParams, MachineParams, Pass, PlanParams, Toolpath

DATA = Path(__file__).parent / "data"
BARE_MACHINES = {
    "oneway": MachineParams(),
    "zigzag": MachineParams(retract_mm=0.8, relative_e=True, offset_mm=(50, 60), z_offset_mm=0.25,
                            header="M104 S200\n", footer="M84\n"),
}


def stored_toolpath(name: str, **pass_fields) -> Toolpath:
    """The stored toolpath ``name`` ("oneway" or "zigzag"); ``pass_fields`` set typed fields on every pass."""
    d = np.load(DATA / "bump_toolpaths.npz")
    n = int(d[f"{name}_n"][0])
    passes = tuple(Pass(d[f"{name}_p{k}"], d[f"{name}_e{k}"], math.nan, k,
                        "perimeter" if d[f"{name}_kind{k}"][0] else "raster", **pass_fields) for k in range(n))
    travels = tuple(d[f"{name}_t{k}"] for k in range(n + 1))
    zmax = max(float(t[:, 2].max()) for t in travels)
    return Toolpath(passes=passes, travels=travels, params=PlanParams(), extrusion=ExtrusionParams(),
                    origin_mm=tuple(float(v) for v in d["origin"]), safe_z_mm=zmax, max_gouge_mm=0.0,
                    max_float_mm=0.0, printable=True, unreachable_fraction=0.0, n_lines=n, n_perimeters=1,
                    n_splits=0, n_breaks=0, min_pick_spacing_mm=0.45)
