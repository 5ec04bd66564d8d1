"""Printability: where the head cannot leave the design surface, why, and which nozzle would.

The gap field G = L - S (mm) over the part, L the lowest top the head can leave (:mod:`nozzlepath.cspace.reach`:
the C-space z_NL itself for a point tip, eroded by the face for a flat tip face); where G > tol the head cannot
leave the design without another part of it entering the design.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..limits import TOLERANCE_MM
from ..tolerances import REL_EPS
from .nozzle import Nozzle
from .reach import face_position, reach_gap

if TYPE_CHECKING:  # the kernels load where they run: `nozzlepath check --help` imports no numba
    from .nlsurface import NLSurface

DEFAULT_TOL_MM = 0.01
# Bisection on the half-angle stops when the bracket is this narrow (degrees).
HALF_ANGLE_RESOLUTION_DEG = 0.05
MIN_HALF_ANGLE_DEG = 0.5
MAX_HALF_ANGLE_DEG = 89.5
#: Thinnest wall (mm) around the aperture that a cone can have: a real cone is at least the aperture plus this
#: wall in radius at its top, which bounds the narrowest half-angle suggested.
MIN_WALL_MM = 0.2
# Bisections on a block height or a diameter stop at this resolution (mm); on a block's scale at this ratio.
LENGTH_RESOLUTION_MM = 0.05
SCALE_RESOLUTION = 0.01
PARTS = ("tip face", "cone", "shoulder", "block")


def percent_text(fraction) -> str:
    """``fraction`` (0..1) as a percentage with three significant digits, never a zero that is not one.

    >>> percent_text(0.246), percent_text(6.25e-7), percent_text(1.0), percent_text(0.0)
    ('24.6', '0.0000625', '100', '0')
    """
    p = 100.0 * float(fraction)
    if p <= 0:
        return "0"
    return f"{p:.{max(0, 2 - math.floor(math.log10(p)))}f}"


def min_real_half_angle_deg(nozzle: Nozzle) -> float:
    """Narrowest half-angle (deg) of a cone that can exist: its top at least the aperture plus :data:`MIN_WALL_MM`
    in radius (the tip face's radius and the cone's height as given)."""
    rise = nozzle.aperture_mm / 2 + MIN_WALL_MM - nozzle.tip_radius_mm
    if rise <= 0:
        return MIN_HALF_ANGLE_DEG
    return max(MIN_HALF_ANGLE_DEG, math.degrees(math.atan(rise / nozzle.cone_height_mm)))


def max_half_angle_deg(nozzle: Nozzle) -> float:
    """Widest half-angle (deg) the search tries with the nozzle's other parts unchanged: :data:`MAX_HALF_ANGLE_DEG`,
    or less where a shoulder (``body_diameter_mm``) must stay at least as wide as the cone's top."""
    if nozzle.body_diameter_mm is None:
        return MAX_HALF_ANGLE_DEG
    widest = math.degrees(math.atan((nozzle.body_diameter_mm / 2 - nozzle.tip_radius_mm) / nozzle.cone_height_mm))
    while 2 * nozzle.replace(body_diameter_mm=None, half_angle_deg=widest).cone_radius_mm > nozzle.body_diameter_mm:
        widest -= 1e-9  # the tangent's rounding may put the cone's top a hair outside the shoulder
    return min(widest, MAX_HALF_ANGLE_DEG)


def validate_tol(tol_mm) -> float:
    return TOLERANCE_MM.check("tol_mm", tol_mm)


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
    unreachable_by_part_mm2: dict | None = None
    max_gap_part: str | None = None
    fixes: tuple = ()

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
            "unreachable_by_part_mm2": self.unreachable_by_part_mm2,
            "max_gap_part": self.max_gap_part,
            "fixes": [dict(f) for f in self.fixes],
        }

    def _shares(self) -> str:
        """', the block keeps the tip from 23.4 % of the part, the cone from 1.2 %' (largest first)."""
        if not self.unreachable_by_part_mm2:
            return ""
        parts = sorted(((a, p) for p, a in self.unreachable_by_part_mm2.items() if a > 0), reverse=True)
        listed = ", ".join(f"the {p} from {percent_text(a / self.part_area_mm2)} %" for a, p in parts)
        return f"; {listed.replace(' from ', ' keeps the tip from ', 1)} of the part" if parts else ""

    def summary(self) -> str:
        """A short paragraph for people: the verdict, where and why, and the nozzle that would do."""
        lines = []
        if self.printable:
            lines.append(
                f"printable: yes. The head reaches the whole part ({self.part_area_mm2:.4g} mm^2) within "
                f"tol {self.tol_mm:g} mm; the largest gap is {self.max_gap_mm:.4f} mm."
            )
        else:
            x, y = self.max_gap_xy_mm
            lines.append(
                f"printable: no. The head cannot reach {self.unreachable_area_mm2:.4g} mm^2 "
                f"({percent_text(self.unreachable_fraction)} % of the part) within tol {self.tol_mm:g} mm"
                + self._shares() + f"; the largest gap is {self.max_gap_mm:.3f} mm at (x, y) = ({x:.2f}, {y:.2f}) "
                f"mm, where the {self.max_gap_part or self.limiting_part} touches the surface first."
            )
            lines.extend(f["text"] for f in self.fixes)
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
    """G = L - S (mm) on the grid (:func:`nozzlepath.cspace.reach.reach_gap`); NaN where there is no material."""
    return reach_gap(nls)


def max_slope_deg(zmap) -> float:
    """Steepest slope of the design surface (degrees) from central differences over material nodes."""
    gy, gx = np.gradient(zmap.z, zmap.spacing_mm)
    slope = np.hypot(gx, gy)
    slope = slope[np.isfinite(slope)]
    return float(np.degrees(np.arctan(slope.max()))) if slope.size else 0.0


def part_names(nozzle: Nozzle) -> tuple[str, ...]:
    """The names :func:`part_field` labels with: :data:`PARTS`, then the name of each of ``nozzle.parts``."""
    return PARTS + tuple(p.name for p in nozzle.parts)


def limiting_part(nls: NLSurface, i: int, j: int) -> str:
    """Which part of the nozzle ('tip face', 'cone', 'shoulder', 'block' or a head part's name) sets z_NL at node
    (i, j)."""
    from .nlsurface import envelope_height

    zm, noz = nls.zmap, nls.nozzle
    ii, jj = np.nonzero(zm.mask)
    h = zm.spacing_mm
    dx, dy = (jj - j) * h, (ii - i) * h
    t = envelope_height(noz, dx, dy, h)
    k = int(np.argmax(zm.z[ii, jj] - t))
    if noz.parts and t[k] < envelope_height(noz.replace(parts=()), dx[k], dy[k], h):
        return next(p.name for p in noz.parts if envelope_height(noz.replace(parts=(p,)), dx[k], dy[k], h) <= t[k])
    if noz.has_block:
        round_only = noz.replace(block_size_mm=None, block_height_mm=None, parts=())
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


def _half_angle_test(zmap, nozzle: Nozzle, tol: float, nls: NLSurface | None = None):
    """``ok(angle)``: ``is_printable(zmap, nozzle.replace(half_angle_deg=angle), tol)``, with the work that
    monotonicity leaves.

    A narrower cone's envelope is nowhere lower (in floats too: each sample's S - T only falls), so an angle
    narrower than a printable one prints, one wider than an unprintable one does not, and otherwise only the
    nodes that the nearest wider angle tried leaves unreachable can be unreachable. For a point tip only they are
    searched, exactly (by the grid ITO's own ``pyramid.search_grid``, the other nodes marked as settled), on one
    copy of the samples' max-pyramid for every angle (its slope rows, which only prune, left open). A face's gap
    at a node depends on its neighbours' C-space, and an angle wider than all tried takes a whole NL-surface.
    ``nls``: the NL-surface of ``nozzle`` itself, when there is one.
    """
    from .nlsurface import nl_surface
    from .pyramid import kernel_params, search_grid

    tried = {}  # angle (deg) -> flat indices of the material nodes unreachable with it
    flat = []  # [(pyramid with open slope rows, offs, shapes)] once an NL-surface is at hand

    def learn(surface: NLSurface) -> np.ndarray:
        if not flat:
            pyr, offs, shapes = surface.pyramids
            open_rows = np.full_like(pyr, np.inf)
            open_rows[0] = pyr[0]
            flat.append((open_rows, offs, shapes))
        return np.flatnonzero(_unreachable(surface, tol))

    if nls is not None:
        tried[nozzle.half_angle_deg] = learn(nls)

    def ok(angle: float) -> bool:
        if any(b >= angle and not u.size for b, u in tried.items()):
            return True
        if any(b <= angle and u.size for b, u in tried.items()):
            return False
        wider = [b for b in tried if b > angle]
        noz = nozzle.replace(half_angle_deg=angle)
        if wider and nozzle.tip_diameter_mm == 0:  # a face's gap at a node depends on its neighbours' C-space
            idx = tried[min(wider)]
            skip = np.ones(zmap.shape, dtype=np.bool_)
            skip.flat[idx] = False
            z_nl = search_grid(*flat[0], kernel_params(noz, zmap.spacing_mm), skip).ravel()[idx]
            tried[angle] = idx[z_nl - zmap.z.ravel()[idx] > tol]
        else:
            tried[angle] = learn(nl_surface(zmap, noz))
        return not tried[angle].size

    return ok


def max_printable_half_angle(zmap, nozzle: Nozzle, tol_mm: float, max_slope: float, nls: NLSurface | None = None):
    """Largest half-angle (deg) printable with the nozzle's other parts unchanged, or (None, reason).

    Printability can only improve as the cone narrows (its envelope rises at every offset), so a
    bisection between a printable and an unprintable angle brackets the answer. Only cones that can
    exist are suggested (:func:`min_real_half_angle_deg`); where only a narrower one would print, the
    reason says so. ``nls``: the NL-surface of ``nozzle``, if at hand (it spares work, not a result).
    """
    ok = _half_angle_test(zmap, nozzle, tol_mm, nls)
    widest = max_half_angle_deg(nozzle)
    real = min(min_real_half_angle_deg(nozzle), widest)
    if real > MIN_HALF_ANGLE_DEG and not ok(real) and ok(MIN_HALF_ANGLE_DEG):
        lo, hi = MIN_HALF_ANGLE_DEG, real
        while hi - lo > HALF_ANGLE_RESOLUTION_DEG:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if ok(mid) else (lo, mid)
        top = nozzle.replace(half_angle_deg=lo).cone_radius_mm
        return None, (f"no real cone can: it would take a half-angle of at most {lo:.1f} deg, a cone {top:.2f} mm "
                      f"in radius at its {nozzle.cone_height_mm:g} mm top, narrower than the {nozzle.aperture_mm:g} "
                      f"mm aperture plus a {MIN_WALL_MM:g} mm wall (at least {real:.1f} deg)")
    lo = real
    if not ok(lo):
        probe = nozzle.replace(half_angle_deg=lo, body_diameter_mm=None, block_size_mm=None, block_height_mm=None,
                               parts=())
        if nozzle.tip_diameter_mm > 0 and not is_printable(zmap, probe, tol_mm):
            reason = (f"the flat tip face ({nozzle.tip_diameter_mm:g} mm) is wider than the surface's hollows: it "
                      f"leaves them filled over tol {tol_mm:g} mm whatever the cone")
        elif max_slope > 89.0:
            reason = "a near-vertical wall cannot be reached by any 3-axis nozzle"
        elif is_printable(zmap, probe, tol_mm):
            reason = "the heater block or the shoulder touches the part before the tip reaches it"
        else:
            reason = f"the surface is too steep (up to {max_slope:.1f} deg) for any cone down to {lo:.1f} deg"
        return None, reason
    # Bracket upward from the slope's hint in growing steps: very wide cones reach across the whole
    # map and make each ITO costly, so they are only tried when the narrower ones print.
    step, hi = 2.0, min(max(90.0 - max_slope, lo) + 1.0, widest)
    while ok(hi):
        if hi >= widest:
            return hi, None
        lo, hi, step = hi, min(hi + step, widest), 2 * step
    while hi - lo > HALF_ANGLE_RESOLUTION_DEG:
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo, None


# Two C-space heights closer than this (mm) are one: the same sample under the same envelope.
_SAME_MM = 1e-9


def part_field(nls: NLSurface) -> np.ndarray:
    """(ny, nx) int8: index into :func:`part_names` of the nozzle part that sets z_NL at each node.

    z_NL is the maximum over the parts of each part's own inverse offset, so a node belongs to a head part
    (``nozzle.parts``, the first that does) where the whole head stands higher than without its parts and that
    part alone lifts the nozzle as high, to the block where the nozzle stands higher than the nozzle without its
    block, to the shoulder where the round part stands higher than the cone alone, and to the tip face where the
    face alone is as high as the cone.
    """
    from .nlsurface import nl_surface

    zm, noz = nls.zmap, nls.nozzle
    label = np.full(zm.shape, PARTS.index("cone"), dtype=np.int8)
    z_all = nls.z_nl
    z_base = nl_surface(zm, noz.replace(parts=())).z_nl if noz.parts else z_all
    for k, part in enumerate(noz.parts):
        alone = nl_surface(zm, noz.replace(parts=(part,))).z_nl
        label[(z_all > z_base + _SAME_MM) & (label < len(PARTS)) & (alone >= z_all - _SAME_MM)] = len(PARTS) + k
    round_only = noz.replace(block_size_mm=None, block_height_mm=None, parts=())
    z_round = nl_surface(zm, round_only).z_nl if noz.has_block else z_base
    if noz.has_block:
        label[(label < len(PARTS)) & (z_base > z_round + _SAME_MM)] = PARTS.index("block")
    cone_only = round_only.replace(body_diameter_mm=None)
    z_cone = z_round
    if noz.body_diameter_mm is not None:
        z_cone = nl_surface(zm, cone_only).z_nl
        label[(label == PARTS.index("cone")) & (z_round > z_cone + _SAME_MM)] = PARTS.index("shoulder")
    if noz.tip_diameter_mm > 0:
        z_face = nl_surface(zm, cone_only.replace(cone_height_mm=1e-6)).z_nl
        label[(label == PARTS.index("cone")) & (z_cone <= z_face + _SAME_MM)] = PARTS.index("tip face")
    return label


def _count(zmap, nozzle: Nozzle, tol: float) -> int:
    from .nlsurface import nl_surface

    return int(_unreachable(nl_surface(zmap, nozzle), tol).sum())


def _boundary(ok, good: float, bad: float, resolution: float) -> float:
    """The value nearest ``bad`` (within ``resolution``) where the monotone ``ok`` holds; ``ok(good)`` holds."""
    while abs(bad - good) > resolution:
        mid = 0.5 * (good + bad)
        good, bad = (mid, bad) if ok(mid) else (good, mid)
    return good


def part_fixes(nls: NLSurface, tol: float, shares: dict, max_slope: float) -> tuple:
    """For each part that keeps the tip from some of the part, the change of that part alone that frees its share
    (the unreachable area falls to what the other parts leave): ``({"part", "text", numbers...}, ...)``."""
    zm, noz = nls.zmap, nls.nozzle
    fixes = []
    round_only = noz.replace(block_size_mm=None, block_height_mm=None)
    if shares.get("block", 0) > 0:
        target = _count(zm, round_only, tol)
        bh, (w, d) = noz.block_height_mm, noz.block_size_mm
        relief = float(np.nanmax(zm.z) - np.nanmin(zm.z))
        height = _boundary(lambda v: _count(zm, noz.replace(block_height_mm=v), tol) <= target,
                           bh + relief + tol, bh, LENGTH_RESOLUTION_MM)
        fix = {"part": "block", "block_height_min_mm": round(height, 3), "block_size_max_mm": None}
        scaled = lambda k: noz.replace(block_size_mm=(w * k, d * k))  # noqa: E731
        # A block holds the nozzle: it is never narrower than the cone's top around the axis.
        (ox, oy), r = noz.block_offset_mm, noz.cone_radius_mm
        k_min = max(2 * (abs(ox) + r) / w, 2 * (abs(oy) + r) / d)
        text = f"A block at least {height:.2f} mm above the tip (now {bh:g} mm)"
        if k_min < 1 and _count(zm, scaled(k_min), tol) <= target:
            k = _boundary(lambda v: _count(zm, scaled(v), tol) <= target, k_min, 1.0, SCALE_RESOLUTION)
            fix["block_size_max_mm"] = [round(w * k, 3), round(d * k, 3)]
            text += f", or no larger than {w * k:.1f} x {d * k:.1f} mm (now {w:g} x {d:g} mm, same centre)"
        else:
            text += " (no smaller block helps: it would have to be narrower than the cone's top)"
        fix["text"] = text + ", would free the block's share."
        fixes.append(fix)
    if shares.get("shoulder", 0) > 0:
        target = _count(zm, noz.replace(body_diameter_mm=None), tol)
        top = 2 * noz.cone_radius_mm
        body = _boundary(lambda v: _count(zm, noz.replace(body_diameter_mm=v), tol) <= target,
                         top, noz.body_diameter_mm, LENGTH_RESOLUTION_MM)
        fixes.append({"part": "shoulder", "body_diameter_max_mm": round(body, 3),
                      "text": f"A shoulder no wider than {body:.2f} mm (body_diameter, now {noz.body_diameter_mm:g} "
                              f"mm; the cone's top is {top:.2f} mm) would free the shoulder's share."})
    if shares.get("tip face", 0) > 0:
        target = _count(zm, noz.replace(tip_diameter_mm=0.0), tol)
        tip = _boundary(lambda v: _count(zm, noz.replace(tip_diameter_mm=v), tol) <= target,
                        0.0, noz.tip_diameter_mm, LENGTH_RESOLUTION_MM / 5)
        fixes.append({"part": "tip face", "tip_diameter_max_mm": round(tip, 3),
                      "text": f"A tip face of at most {tip:.2f} mm (now {noz.tip_diameter_mm:g} mm) would free the "
                              f"tip face's share."})
    if shares.get("cone", 0) > 0 and (shares.get("block", 0) > 0 or shares.get("shoulder", 0) > 0):
        angle, reason = max_printable_half_angle(zm, round_only.replace(body_diameter_mm=None), tol, max_slope)
        text = (f"With the block and shoulder out of the way, a cone half-angle of at most {angle:.1f} deg (now "
                f"{noz.half_angle_deg:g}) reaches the rest." if angle is not None else
                f"With the block and shoulder out of the way, still no cone reaches the rest ({reason}).")
        fixes.append({"part": "cone", "half_angle_max_deg": angle, "text": text})
    return tuple(fixes)


def unreachable_share(nls: NLSurface, tol_mm: float) -> float:
    """Share (0..1) of the part's area where the head leaves the top more than ``tol_mm`` above the design:
    :func:`check_printability`'s ``unreachable_fraction``, without its search for the parts to blame and fixes."""
    tol = validate_tol(tol_mm)
    bad = np.nan_to_num(gap_field(nls), nan=-np.inf) > tol
    return float(bad.sum()) * nls.zmap.spacing_mm**2 / nls.zmap.part_area_mm2


def require_printable(nls: NLSurface, tol_mm: float, allow_unprintable: bool) -> float:
    """:func:`unreachable_share`; an UnprintableError with the whole report where it is not 0 and not allowed."""
    from ..errors import UnprintableError

    share = unreachable_share(nls, tol_mm)
    if share > 0 and not allow_unprintable:
        report = check_printability(nls, tol_mm, suggest_nozzle=False)
        raise UnprintableError(report.summary(), report)
    return share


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
        angle, reason = max_printable_half_angle(zm, nls.nozzle, tol, slope, nls)
    shares, fixes = None, ()
    if not printable:
        bi, bj = np.nonzero(bad)
        labels = part_field(nls)[face_position(nls, bi, bj)]
        shares = dict.fromkeys(part_names(nls.nozzle), 0.0)
        for k, name in enumerate(part_names(nls.nozzle)):
            shares[name] += float(np.count_nonzero(labels == k)) * zm.spacing_mm**2
        fixes = part_fixes(nls, tol, shares, slope)
    return PrintabilityReport(
        printable=printable,
        tol_mm=tol,
        part_area_mm2=part_area,
        unreachable_area_mm2=area,
        unreachable_fraction=area / part_area,
        max_gap_mm=max_gap,
        max_gap_xy_mm=(float(zm.x_mm[j]), float(zm.y_mm[i])),
        limiting_part=None if printable else max(shares, key=lambda name: shares[name]),
        max_slope_deg=slope,
        half_angle_deg=nls.nozzle.half_angle_deg,
        max_printable_half_angle_deg=angle,
        no_cone_reason=reason,
        unreachable_by_part_mm2=shares,
        max_gap_part=None if printable else limiting_part(nls, *(int(v[0]) for v in face_position(nls, [i], [j]))),
        fixes=fixes,
    )
