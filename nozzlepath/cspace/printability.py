"""Printability: where the nozzle tip cannot reach the design surface, why, and which nozzle would.

The gap field G = z_NL - S (mm) over the part; where G > tol the tip cannot touch the design
surface without another part of the nozzle entering it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..checks import number
from ..tolerances import REL_EPS
from .nozzle import Nozzle

if TYPE_CHECKING:  # the kernels load where they run: `nozzlepath check --help` imports no numba
    from .nlsurface import NLSurface

DEFAULT_TOL_MM = 0.01
# Bisection on the half-angle stops when the bracket is this narrow (degrees).
HALF_ANGLE_RESOLUTION_DEG = 0.05
MIN_HALF_ANGLE_DEG = 0.5
MAX_HALF_ANGLE_DEG = 89.5


def validate_tol(tol_mm) -> float:
    return number("tol (mm)", tol_mm, low=0, low_open=True)


@dataclass(frozen=True)
class PrintabilityReport:
    """Facts of one printability check (mm, mm^2, degrees). ``to_dict`` gives the JSON keys."""

    printable: bool
    tol_mm: float
    part_area_mm2: float
    unreachable_area_mm2: float
    unreachable_fraction: float
    max_gap_mm: float
    max_gap_xy_mm: tuple[float, float] | None
    limiting_part: str | None
    max_slope_deg: float
    half_angle_deg: float
    max_printable_half_angle_deg: float | None
    no_cone_reason: str | None

    def to_dict(self) -> dict:
        return {
            "printable": self.printable,
            "tol_mm": self.tol_mm,
            "part_area_mm2": self.part_area_mm2,
            "unreachable_area_mm2": self.unreachable_area_mm2,
            "unreachable_fraction": self.unreachable_fraction,
            "max_gap_mm": self.max_gap_mm,
            "max_gap_xy_mm": None if self.max_gap_xy_mm is None else list(self.max_gap_xy_mm),
            "limiting_part": self.limiting_part,
            "max_slope_deg": self.max_slope_deg,
            "half_angle_deg": self.half_angle_deg,
            "max_printable_half_angle_deg": self.max_printable_half_angle_deg,
            "no_cone_reason": self.no_cone_reason,
        }

    def summary(self) -> str:
        """A short paragraph for people: the verdict, where and why, and the nozzle that would do."""
        lines = []
        if self.printable:
            lines.append(
                f"printable: yes. The nozzle reaches the whole part ({self.part_area_mm2:.4g} mm^2) within "
                f"tol {self.tol_mm:g} mm; the largest gap is {self.max_gap_mm:.4f} mm."
            )
        else:
            x, y = self.max_gap_xy_mm
            lines.append(
                f"printable: no. The nozzle cannot reach {self.unreachable_area_mm2:.4g} mm^2 "
                f"({100 * self.unreachable_fraction:.2f} % of the part) within tol {self.tol_mm:g} mm; the largest "
                f"gap is {self.max_gap_mm:.3f} mm at (x, y) = ({x:.2f}, {y:.2f}) mm, where the {self.limiting_part} "
                f"touches the surface first."
            )
        lines.append(f"Steepest slope of the surface: {self.max_slope_deg:.1f} deg.")
        if self.max_printable_half_angle_deg is not None:
            verb = "reaches" if self.printable else "would reach"
            aspect = 1 / (2 * math.tan(math.radians(self.max_printable_half_angle_deg)))
            lines.append(
                f"A cone half-angle of at most {self.max_printable_half_angle_deg:.1f} deg (an aspect ratio, "
                f"height over base diameter, of at least {aspect:.2f}; now {self.half_angle_deg:g} deg; other "
                f"parts unchanged) {verb} everything."
            )
        else:
            lines.append(f"No cone half-angle makes it printable: {self.no_cone_reason}.")
        return " ".join(lines)


def gap_field(nls: NLSurface) -> np.ndarray:
    """G = z_NL - S (mm) on the grid; NaN where there is no material."""
    return np.where(nls.zmap.mask, nls.z_nl - nls.zmap.z, np.nan)


def max_slope_deg(zmap) -> float:
    """Steepest slope of the design surface (degrees) from central differences over material nodes."""
    gy, gx = np.gradient(zmap.z, zmap.spacing_mm)
    slope = np.hypot(gx, gy)
    slope = slope[np.isfinite(slope)]
    return float(np.degrees(np.arctan(slope.max()))) if slope.size else 0.0


def limiting_part(nls: NLSurface, i: int, j: int) -> str:
    """Which part of the nozzle ('tip face', 'cone', 'shoulder', 'block') sets z_NL at node (i, j)."""
    from .nlsurface import envelope_height

    zm, noz = nls.zmap, nls.nozzle
    ii, jj = np.nonzero(zm.mask)
    h = zm.spacing_mm
    dx, dy = (jj - j) * h, (ii - i) * h
    t = envelope_height(noz, dx, dy, h)
    k = int(np.argmax(zm.z[ii, jj] - t))
    if noz.has_block:
        round_only = noz.replace(block_size_mm=None, block_height_mm=None)
        if t[k] < envelope_height(round_only, dx[k], dy[k], h):
            return "block"
    r = math.hypot(dx[k], dy[k])
    if r <= noz.tip_radius_mm:
        return "tip face"
    return "cone" if r <= noz.cone_radius_mm * (1 + REL_EPS) else "shoulder"


def _unreachable(nls: NLSurface, tol: float) -> np.ndarray:
    g = gap_field(nls)
    return np.nan_to_num(g, nan=0.0) > tol


def is_printable(zmap, nozzle: Nozzle, tol_mm: float) -> bool:
    from .nlsurface import nl_surface

    return not _unreachable(nl_surface(zmap, nozzle), tol_mm).any()


def max_printable_half_angle(zmap, nozzle: Nozzle, tol_mm: float, max_slope: float):
    """Largest half-angle (deg) printable with the nozzle's other parts unchanged, or (None, reason).

    Printability can only improve as the cone narrows (its envelope rises at every offset), so a
    bisection between a printable and an unprintable angle brackets the answer.
    """
    lo = MIN_HALF_ANGLE_DEG
    if not is_printable(zmap, nozzle.replace(half_angle_deg=lo), tol_mm):
        probe = nozzle.replace(half_angle_deg=lo, body_diameter_mm=None, block_size_mm=None, block_height_mm=None)
        if nozzle.tip_diameter_mm > 0 and not is_printable(zmap, probe, tol_mm):
            reason = (f"the flat tip face ({nozzle.tip_diameter_mm:g} mm) rests on the uphill side of slopes, "
                      f"leaving gaps over tol {tol_mm:g} mm on any surface this steep")
        elif max_slope > 89.0:
            reason = "a near-vertical wall cannot be reached by any 3-axis nozzle"
        elif is_printable(zmap, probe, tol_mm):
            reason = "the heater block or the shoulder touches the part before the tip reaches it"
        else:
            reason = f"the surface is too steep (up to {max_slope:.1f} deg) for any cone down to {lo:g} deg"
        return None, reason
    # Bracket upward from the slope's hint in growing steps: very wide cones reach across the whole
    # map and make each ITO costly, so they are only tried when the narrower ones print.
    step, hi = 2.0, min(max(90.0 - max_slope, lo) + 1.0, MAX_HALF_ANGLE_DEG)
    while is_printable(zmap, nozzle.replace(half_angle_deg=hi), tol_mm):
        if hi >= MAX_HALF_ANGLE_DEG:
            return hi, None
        lo, hi, step = hi, min(hi + step, MAX_HALF_ANGLE_DEG), 2 * step
    while hi - lo > HALF_ANGLE_RESOLUTION_DEG:
        mid = 0.5 * (lo + hi)
        if is_printable(zmap, nozzle.replace(half_angle_deg=mid), tol_mm):
            lo = mid
        else:
            hi = mid
    return lo, None


def check_printability(nls: NLSurface, tol_mm: float = DEFAULT_TOL_MM, *, suggest_nozzle: bool = True):
    """Printability of ``nls.zmap`` with ``nls.nozzle`` within ``tol_mm``.

    ``suggest_nozzle=False`` skips the half-angle search (several ITO evaluations) when the
    surface is printable; an unprintable surface always gets the suggestion.
    """
    tol = validate_tol(tol_mm)
    zm = nls.zmap
    g = np.nan_to_num(gap_field(nls), nan=-np.inf)
    bad = g > tol
    part_area = zm.part_area_mm2
    area = float(bad.sum()) * zm.spacing_mm**2
    i, j = np.unravel_index(int(np.argmax(g)), g.shape)
    max_gap = float(max(g[i, j], 0.0))
    printable = not bad.any()
    slope = max_slope_deg(zm)
    if printable and not suggest_nozzle:
        angle, reason = None, "not searched"
    else:
        angle, reason = max_printable_half_angle(zm, nls.nozzle, tol, slope)
    return PrintabilityReport(
        printable=printable,
        tol_mm=tol,
        part_area_mm2=part_area,
        unreachable_area_mm2=area,
        unreachable_fraction=area / part_area,
        max_gap_mm=max_gap,
        max_gap_xy_mm=(float(zm.x_mm[j]), float(zm.y_mm[i])),
        limiting_part=None if printable else limiting_part(nls, i, j),
        max_slope_deg=slope,
        half_angle_deg=nls.nozzle.half_angle_deg,
        max_printable_half_angle_deg=angle,
        no_cone_reason=reason,
    )
