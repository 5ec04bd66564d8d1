"""The fall-line top pattern: paths along the streamlines of the NL-surface's gradient, flat regions rastered.

A level bead laid across a slope leaves a sawtooth of tan(slope) times the spacing that no spacing
removes; a bead laid *along* the fall line sees no cross-slope, so its level top matches the surface
across its width. The pattern (issue 11):

* **Direction**: the gradient of the NL-surface (the grid ITO ``NLSurface.z_nl``), not of the design:
  the nozzle tip rides the NL-surface and the bead's top is level at the tip's height, so it is the
  NL-surface that must be level across the path. Where the nozzle reaches the design (every node of
  the shared surfaces with the default point tip) the two are the same; where it cannot (a concave
  corner, a flat tip face on a slope) the NL-surface is what gets printed, and it is the smoother of
  the two (a dilation), so its streamlines are better behaved.
* **Spacing** (:mod:`nozzlepath.paths.top.streamlines`): evenly spaced streamlines whose gaps stay within
  [gap_min, gap_max]; by default gap_max = w - h of the bead (:mod:`nozzlepath.deposit.bead`: the
  stadium's flat tops overlap, so neighbours leave no groove), h the height the extrusion model lays
  at width w, and gap_min = gap_max / 2 (a path ends there).
* **Flat regions** (gradient below ``flat_slope_deg``, where the fall line has no direction): a raster
  at the axial mean direction of the gradient in a ring around the region (the neighbouring paths'
  direction), at spacing gap_max, out to the region's last nodes, where the streamlines end (within a
  grid spacing), so the beads join without a gap. Not past them: a raster line's free end is level, and
  on the slope beyond the edge it would stand above the surface.
* **Along each path** the paper's adaptive step (circle fit through the NL-surface in the path's own
  direction, lambda = min(lambda_max, 2 sqrt(2 tol R))), every NL-point at ``NLSurface.height_at`` and
  every NL-line checked by ``field.line_dev`` and shortened or broken exactly as the raster's are.
* **Order and travel** (:mod:`nozzlepath.paths.ordering`): perimeters first, then greedy nearest-end
  chaining with reversal; each travel the lower of a horizontal move at the exact supremum along it and
  a sloped move along the chord raised by its exact gouge, plus the clearance (no lift to the safe height).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numba
import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree
from tqdm import tqdm

from ...checks import number
from ...cspace import field as nlfield
from ...cspace.nlsurface import NLSurface
from ...cspace.printability import require_printable
from ...deposit.bead import bead_height_mm, max_bead_area_mm2
from ...errors import ParameterError, SurfaceError
from ...tolerances import LENGTH_EPS_MM
from ..extrusion import extruder_positions, filament_per_mm
from ..ordering import chain_nearest, low_travel
from ..printed import printed_surface
from ..raster import perimeter_loops
from ..rounding import snap
from ..toolpath import QUALITY, ExtrusionParams, Pass, PlanParams, Toolpath
from ..travel import approach, lift_off
from .steps import Walker, checked_end, circle_radius, resolve_surface, shorter, split_runs
from .streamlines import MIN_TURN_COS, evenly_spaced_streamlines

#: Most path length (mm) the pattern may lay: a 200 x 200 mm top at 20 um gaps; more is a unit slip.
MAX_PATH_LENGTH_MM = 2.0e6
#: The first try of each step is this share of the paper's (made vertical, below): aimed just under tol, the line
#: check rarely has to shorten it (on the shared dome at tol 0.003 mm: 136 shortenings instead of 4380, and 3 %
#: fewer NL-points, since a shortening by sqrt(tol / deviation) overshoots).
FIRST_TRY = 0.97


@dataclass(frozen=True)
class FallLineParams:
    """Options of the fall-line pattern (mm, degrees); None: derived from the bead (module docstring).

    Parameters
    ----------
    gap_max_mm : float or None
        Largest gap between neighbouring paths (> 0); None: w - h of the bead the extrusion lays.
    gap_min_mm : float or None
        A path ends where it comes this close to another (0 < gap_min <= gap_max); None: gap_max / 2.
    flat_slope_deg : float
        Below this inclination of the NL-surface (in [0, 45)) the region is flat and rastered.
    descend : bool
        Print every fall-line path downhill (its higher end first, never reversed by the ordering): a flat tip
        face leaves the design behind a descending path and stands tan(slope) r above it behind an ascending
        one (:mod:`nozzlepath.cspace.reach`). Default False: nearest-end chaining may reverse any path.
    """

    gap_max_mm: float | None = None
    gap_min_mm: float | None = None
    flat_slope_deg: float = 1.0
    descend: bool = False

    def __post_init__(self):
        s = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        if self.gap_max_mm is not None:
            s("gap_max_mm", number("gap_max_mm", self.gap_max_mm, low=0.0, low_open=True))
        if self.gap_min_mm is not None:
            s("gap_min_mm", number("gap_min_mm", self.gap_min_mm, low=0.0, low_open=True))
        if self.gap_max_mm is not None and self.gap_min_mm is not None and self.gap_min_mm > self.gap_max_mm:
            raise ParameterError(f"gap_min_mm must be <= gap_max_mm = {self.gap_max_mm:g}, got {self.gap_min_mm:g}")
        s("flat_slope_deg", number("flat_slope_deg", self.flat_slope_deg, low=0.0, high=45.0, high_open=True))
        if not isinstance(self.descend, bool):
            raise ParameterError(f"descend must be True or False, got {self.descend!r}")


def laid_bead_height_mm(nls: NLSurface, width_mm: float, extrusion: ExtrusionParams) -> float:
    """Height (mm) of the stadium bead of width w that the extrusion model lays per mm of path (flow included)."""
    d_f = nls.nozzle.filament_diameter_mm
    area = filament_per_mm(nls.nozzle, width_mm, extrusion) * math.pi * d_f**2 / 4.0
    return float(bead_height_mm(min(area, float(max_bead_area_mm2(width_mm))), width_mm))


def gap_bounds_mm(nls: NLSurface, params: PlanParams, extrusion: ExtrusionParams,
                  fall: FallLineParams) -> tuple[float, float]:
    """(gap_min_mm, gap_max_mm) of the pattern; ParameterError when the bead leaves no flat top (w - h ~ 0)."""
    gap_max = fall.gap_max_mm
    if gap_max is None:
        h = laid_bead_height_mm(nls, params.width_mm, extrusion)
        gap_max = params.width_mm - h
        if gap_max < 0.05 * params.width_mm:
            raise ParameterError(f"the bead laid at width {params.width_mm:g} mm is {h:.3g} mm tall, leaving no flat "
                                 "top for neighbouring fall-line paths (gap w - h ~ 0): use a thinner bead "
                                 "(--extrusion bead --bead-height) or give gap_max_mm")
    gap_min = 0.5 * gap_max if fall.gap_min_mm is None else fall.gap_min_mm
    if gap_min > gap_max:
        raise ParameterError(f"gap_min_mm = {gap_min:g} exceeds gap_max_mm = {gap_max:g}")
    return gap_min, gap_max


def nl_gradient(nls: NLSurface) -> tuple[np.ndarray, np.ndarray]:
    """(gx, gy): gradient of the grid ITO, (ny, nx) each, dimensionless; NaN off the design's material."""
    zm = nls.zmap
    z = np.where(zm.mask, nls.z_nl, np.nan)
    gy, gx = np.gradient(z, zm.spacing_mm)
    return gx, gy


@numba.njit(cache=True)
def polyline_at(xs, ys, cum, a):
    """XY at arc length ``a`` along the polyline; beyond its ends, along the end segments extended."""
    n = xs.shape[0]
    k = np.searchsorted(cum, a) - 1
    k = min(max(k, 0), n - 2)
    seg = cum[k + 1] - cum[k]
    t = (a - cum[k]) / seg if seg > 0.0 else 0.0
    return xs[k] + t * (xs[k + 1] - xs[k]), ys[k] + t * (ys[k + 1] - ys[k])


@numba.njit(cache=True)
def rule_step(fld, xs, ys, cum, s, z, lam_max, tol):
    """The paper's rule at feed distance ``s`` (NL height ``z``) along an XY polyline: (first try ds, R_f, alpha_f).

    The circle through the NL-surface at s, s + d, s + 2d (d = lambda_max / 2, at most half of what is left, at
    least h / 2) gives lambda = min(lambda_max, 2 sqrt(2 tol R_f)); alpha_f is the chord's inclination to
    s + lambda (radians), and the first try ds = lambda cos(alpha_f)^1.5 * FIRST_TRY (mm, before the shortest
    step and the line's end apply: :func:`checked_step`).
    """
    h = fld.geo.h
    rem = cum[-1] - s
    d = max(min(0.5 * lam_max, 0.5 * rem), 0.5 * h)
    xa, ya = polyline_at(xs, ys, cum, s + d)
    xb, yb = polyline_at(xs, ys, cum, s + 2.0 * d)
    r = circle_radius(d, z, nlfield.height(fld, xa, ya), nlfield.height(fld, xb, yb))
    lam = lam_max if r == np.inf else min(lam_max, 2.0 * math.sqrt(2.0 * tol * r))
    xf, yf = polyline_at(xs, ys, cum, s + lam)
    zf = nlfield.height(fld, xf, yf)
    af = math.atan2(zf - z, lam) if zf == zf and z == z else 0.0
    # the vertical sagitta of a chord inclined at af is its normal one / cos(af): aim at tol vertically
    return lam * math.cos(af) * math.sqrt(math.cos(af)) * FIRST_TRY, r, af


@numba.njit(cache=True)
def checked_step(fld, xs, ys, cum, s, x, y, z, ds, tol, step_min):
    """The step of (at most) ``ds`` mm from NL-point (x, y, z) at feed distance ``s`` along an XY polyline, as the
    planner takes it: at least ``step_min``, to the line's end when less than ``step_min`` would be left, and
    shortened (:func:`shorter`) until its NL-line is within tol, as written (:func:`checked_end`).

    Returns (s1, x1, y1, z1, gouge, float, broken, splits): ``broken`` where the line is still off by more than
    tol at the shortest step (a jump of the C-space: the run breaks there), ``splits`` the shortenings.
    """
    length = cum[-1]
    ds = max(ds, step_min)
    if length - (s + ds) < step_min:
        ds = length - s
    splits = 0
    while True:
        s1 = s + ds
        x1, y1 = polyline_at(xs, ys, cum, s1)
        x1, y1, z1, g, f = checked_end(fld, x, y, z, x1, y1, tol)  # checked as it will be written
        dev = max(g, f)
        if dev <= tol:
            return s1, x1, y1, z1, g, f, False, splits
        if ds <= step_min * (1.0 + LENGTH_EPS_MM):
            return s1, x1, y1, z1, g, f, True, splits
        splits += 1
        ds = shorter(ds, step_min, tol, dev)


@numba.njit(cache=True)
def _march_polyline(fld, xs, ys, cum, lam_max, tol, step_min, out_x, out_y, out_z, out_brk):
    """The paper's rule and the line check along an XY polyline (the raster's ``_march`` in the path's direction).

    Returns (n_points, n_splits, n_breaks, max gouge, max float) of the printed lines.
    """
    length = cum[-1]
    s = 0.0
    x, y = snap(xs[0]), snap(ys[0])
    z = nlfield.height(fld, x, y)
    out_x[0], out_y[0], out_z[0], out_brk[0] = x, y, z, False
    n = 1
    splits = 0
    breaks = 0
    gmax = 0.0
    fmax = 0.0
    while length - s > LENGTH_EPS_MM:
        ds, _, _ = rule_step(fld, xs, ys, cum, s, z, lam_max, tol)
        s1, x1, y1, z1, g, f, broken, ns = checked_step(fld, xs, ys, cum, s, x, y, z, ds, tol, step_min)
        splits += ns
        out_brk[n - 1] = broken
        if broken:
            breaks += 1
        else:
            gmax = max(gmax, g)
            fmax = max(fmax, f)
        out_x[n], out_y[n], out_z[n], out_brk[n] = x1, y1, z1, False
        n += 1
        s, x, y, z = s1, x1, y1, z1
    return n, splits, breaks, gmax, fmax


def _flat_rasters(nls: NLSurface, gx, gy, flat: float, gap_max: float) -> list[np.ndarray]:
    """Straight (2, 2) XY raster lines over each flat region (module docstring), mm."""
    zm = nls.zmap
    h = zm.spacing_mm
    mag = np.hypot(gx, gy)
    material = zm.mask & np.isfinite(mag)
    labels, n = ndimage.label(material & (mag < flat), structure=np.ones((3, 3)))
    ring_w = max(2, int(math.ceil(2.0 * gap_max / h)))
    lines = []
    for k, sl in enumerate(ndimage.find_objects(labels), start=1):
        pad = ring_w + 1
        box = tuple(slice(max(s.start - pad, 0), s.stop + pad) for s in sl)
        fill = labels[box] == k
        ring = ndimage.binary_dilation(fill, iterations=ring_w) & ~fill & material[box]
        ang2 = np.arctan2(gy[box][ring], gx[box][ring]) * 2.0
        wgt = mag[box][ring]
        c, s = float(np.sum(wgt * np.cos(ang2))), float(np.sum(wgt * np.sin(ang2)))
        angle = 0.5 * math.atan2(s, c) if math.hypot(c, s) > 1e-12 else 0.0
        lines += _raster_over(fill, box, zm, angle, gap_max)
    return lines


def _raster_over(fill, box, zm, angle: float, spacing: float) -> list[np.ndarray]:
    """Lines at ``angle`` (radians from +x), ``spacing`` apart, cut to the nodes of ``fill`` (a window ``box``)."""
    h = zm.spacing_mm
    ii, jj = np.nonzero(fill)
    x = zm.origin_mm[0] + (jj + box[1].start) * h
    y = zm.origin_mm[1] + (ii + box[0].start) * h
    c, s = math.cos(angle), math.sin(angle)
    u, v = x * c + y * s, -x * s + y * c
    (x_lo, y_lo), (ny, nx) = zm.origin_mm, zm.shape
    x_hi, y_hi = x_lo + (nx - 1) * h, y_lo + (ny - 1) * h
    out = []
    for vk in np.arange(v.min(), v.max() + 1e-9, spacing) if v.size else ():
        uu = np.arange(u.min() - h, u.max() + h + 1e-9, 0.5 * h)
        px, py = uu * c - vk * s, uu * s + vk * c
        gi = np.rint((py - zm.origin_mm[1]) / h).astype(np.intp) - box[0].start
        gj = np.rint((px - zm.origin_mm[0]) / h).astype(np.intp) - box[1].start
        ok = (gi >= 0) & (gj >= 0) & (gi < fill.shape[0]) & (gj < fill.shape[1])
        ok &= (px >= x_lo) & (px <= x_hi) & (py >= y_lo) & (py <= y_hi)  # on the grid: the design's bilinear exists
        inside = np.zeros(uu.shape, dtype=np.int8)
        inside[ok] = fill[gi[ok], gj[ok]]
        flips = np.diff(np.concatenate(([0], inside, [0])))
        for a, b in zip(np.nonzero(flips == 1)[0], np.nonzero(flips == -1)[0] - 1, strict=True):
            if b > a:
                out.append(np.array([[px[a], py[a]], [px[b], py[b]]]))
    return out


def _clip_to_material(nls: NLSurface, line: np.ndarray) -> list[np.ndarray]:
    """Pieces of an XY polyline whose samples lie where the design's bilinear exists, (m, 2) each, m >= 2."""
    ok = np.isfinite(nls.design_at(line[:, 0], line[:, 1])).astype(np.int8)
    flips = np.diff(np.concatenate(([0], ok, [0])))
    return [line[a:b] for a, b in zip(np.nonzero(flips == 1)[0], np.nonzero(flips == -1)[0], strict=True)
            if b - a >= 2]


def _join_broken(lines: list[np.ndarray], near: np.ndarray, reach_mm: float) -> list[np.ndarray]:
    """Join a streamline's downhill end to another's uphill end within ``reach_mm`` that points at it.

    The seeding breaks a fall line where it converges with its neighbours (it ends uphill) and a line seeded
    further up stops, traced downhill, at that end: one fall line in two pieces whose free ends meet. A
    bead's free end is level at the end's height, so a downhill end stands above the slope by up to
    m * w / 2: joined, the two pieces print as one path without those ends. Only ends that stopped next to
    another line (``near``, not at the domain's edge) join, each at most once, nearest pairs first, and the
    gap must continue both pieces within 45 degrees.
    """
    if len(lines) < 2:
        return lines
    heads = np.array([q[0] for q in lines])
    tails = np.array([q[-1] for q in lines])
    pairs = cKDTree(tails).sparse_distance_matrix(cKDTree(heads), reach_mm, output_type="ndarray")
    nxt, prv = {}, {}
    for k in np.argsort(pairs["v"], kind="stable"):
        j, i, d = int(pairs["i"][k]), int(pairs["j"][k]), float(pairs["v"][k])  # tail of j -> head of i
        if i == j or j in nxt or i in prv or d == 0.0 or not (near[j, 1] and near[i, 0]):
            continue
        gap = (heads[i] - tails[j]) / d
        up_j = lines[j][-1] - lines[j][-2]
        up_i = lines[i][1] - lines[i][0]
        if gap @ up_j < MIN_TURN_COS * np.hypot(*up_j) or gap @ up_i < MIN_TURN_COS * np.hypot(*up_i):
            continue
        root = i
        while root in nxt:  # no cycle: i's chain must not lead back to j
            root = nxt[root]
        if root == j:
            continue
        nxt[j], prv[i] = i, j
    out = []
    for k in range(len(lines)):
        if k in prv:
            continue
        chain = [lines[k]]
        while k in nxt:
            k = nxt[k]
            chain.append(lines[k])
        out.append(np.concatenate(chain))
    return out


def fall_line_paths(nls: NLSurface, params: PlanParams, extrusion: ExtrusionParams,
                    fall: FallLineParams | None = None) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """XY polylines of the pattern before stepping: ``(streamlines, flat_rasters)``, each a list of (n, 2), mm."""
    fall = fall or FallLineParams()
    gap_min, gap_max = gap_bounds_mm(nls, params, extrusion, fall)
    zm = nls.zmap
    h = zm.spacing_mm
    gx, gy = nl_gradient(nls)
    area = float(zm.mask.sum()) * h * h
    if area / gap_min > MAX_PATH_LENGTH_MM:
        raise ParameterError(f"gap_min {gap_min:g} mm over the part's {area:g} mm^2 needs about "
                             f"{area / gap_min:.3g} mm of path; at most {MAX_PATH_LENGTH_MM:g} are planned (in mm)")
    flat = math.tan(math.radians(fall.flat_slope_deg))
    mag = np.where(np.isfinite(gx), np.hypot(gx, gy), -1.0)
    i0, j0 = np.unravel_index(int(np.argmax(mag)), mag.shape)
    step = max(1, int(gap_max / h))
    gi, gj = np.mgrid[0:zm.shape[0]:step, 0:zm.shape[1]:step]
    seeds = np.column_stack((zm.origin_mm[0] + np.concatenate(([j0], gj.ravel())) * h,
                             zm.origin_mm[1] + np.concatenate(([i0], gi.ravel())) * h))
    lines, near = evenly_spaced_streamlines(gx, gy, zm.origin_mm, h, gap_max_mm=gap_max, gap_min_mm=gap_min,
                                      flat_slope=flat, ds_mm=min(h, 0.25 * gap_max), seeds_mm=seeds)
    streams = [p for line in _join_broken(lines, near, gap_max) for p in _clip_to_material(nls, line)]
    rasters = [p for line in _flat_rasters(nls, gx, gy, flat, gap_max) for p in _clip_to_material(nls, line)]
    return streams, rasters


def _polyline_runs(fld, line: np.ndarray, params: PlanParams, walker: Walker) -> list[np.ndarray]:
    """NL-point runs (n, 3) along one XY polyline, split where a line crosses a jump of the C-space."""
    seg = np.hypot(*np.diff(line, axis=0).T)
    keep = np.concatenate(([True], seg > 0.0))
    xs, ys = np.ascontiguousarray(line[keep, 0]), np.ascontiguousarray(line[keep, 1])
    if xs.size < 2:
        return []
    cum = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(xs), np.diff(ys)))))
    cap = int(math.ceil(cum[-1] / walker.step_min)) + 3
    ox, oy, oz, brk = np.empty(cap), np.empty(cap), np.empty(cap), np.zeros(cap, np.bool_)
    n, ns, nb, g, f = _march_polyline(fld, xs, ys, cum, params.lambda_max_mm, params.tol_mm, walker.step_min,
                                      ox, oy, oz, brk)
    walker.splits, walker.breaks = walker.splits + ns, walker.breaks + nb
    walker.gouge, walker.float = max(walker.gouge, g), max(walker.float, f)
    return split_runs(np.column_stack((ox[:n], oy[:n], oz[:n])), brk[:n])


def plan_top(surface, params: PlanParams | None = None, *, extrusion: ExtrusionParams | None = None,
             fall: FallLineParams | None = None, nozzle=None, progress: bool = False) -> Toolpath:
    """Plan the fall-line top surface of ``surface``: the smoothest top nozzlepath prints (module docstring).

    The API the whole-part slicer's top shell calls (issue 10); ``plan(..., PlanParams(pattern="fall-line"))``
    ends here too. Perimeters first (``params.perimeters``), then fall-line paths and flat-region rasters
    in greedy nearest-end order, joined by low collision-free travels.

    Parameters
    ----------
    surface : ZMap or NLSurface
        The design surface (its NL-surface is computed for ``nozzle``), or an NL-surface already made.
    params : PlanParams, optional
        Default: the quality preset (``QUALITY``). ``width_mm`` (bead width), ``lambda_max_mm``, ``tol_mm``,
        ``clearance_mm``, ``perimeters``, ``reach_tol_mm`` and ``allow_unprintable`` apply; ``angle_deg`` and
        ``pick_schedule_mm`` do not (the surface sets the directions and gaps). ``pattern`` is ignored.
    extrusion : ExtrusionParams, optional
        E per mm of NL-line; default the bead model at ``QUALITY["bead_height_mm"]`` (a thin top bead). Its
        bead height sets the largest gap (w - h) unless ``fall.gap_max_mm`` does.
    fall : FallLineParams, optional
    nozzle : Nozzle, optional
        With a ZMap; default ``Nozzle()``.
    progress : bool
        tqdm bar on stderr (only when stderr is a terminal).

    Returns
    -------
    Toolpath
        Passes of kind ``"perimeter"``, ``"fall-line"`` (``v_mm`` NaN, ``line_index`` the streamline)
        and ``"flat-raster"``; ``n_lines`` counts streamlines and raster lines, ``min_pick_spacing_mm``
        is gap_min.

    Raises
    ------
    UnprintableError
        The nozzle cannot reach the surface within the reach tolerance and ``allow_unprintable`` is False.
    ParameterError
        A bead too tall for a flat top, or gaps that need more than ``MAX_PATH_LENGTH_MM`` of path.
    """
    params = params or PlanParams(pattern="fall-line", tol_mm=QUALITY["tol_mm"])
    extrusion = extrusion or ExtrusionParams(model="bead", bead_height_mm=QUALITY["bead_height_mm"])
    fall = fall or FallLineParams()
    nls = resolve_surface(surface, nozzle)
    zm = nls.zmap
    gap_bounds_mm(nls, params, extrusion, fall)  # a bead too tall for a flat top is refused before any work
    unreachable = require_printable(nls, params.reach_tolerance_mm, params.allow_unprintable)
    loops = perimeter_loops(zm) if params.perimeters else []
    walker = Walker(nls, params)
    fixed = [(r, -1 - k, "perimeter") for k, loop in enumerate(loops) for r in walker.perimeter(loop)]
    streams, rasters = fall_line_paths(nls, params, extrusion, fall)
    fld = nlfield.field(nls)
    free = []
    todo = [(line, k, "fall-line") for k, line in enumerate(streams)]
    todo += [(line, len(streams) + k, "flat-raster") for k, line in enumerate(rasters)]
    for line, k, kind in tqdm(todo, desc="plan", unit="path", file=sys.stderr,
                              disable=not (progress and sys.stderr.isatty())):
        free += [(r, k, kind) for r in _polyline_runs(fld, line, params, walker)]
    return top_from_runs(nls, params, extrusion, fall, fixed, free, walker, n_lines=len(streams) + len(rasters),
                         n_perimeters=len(loops), unreachable=unreachable)


def top_from_runs(nls: NLSurface, params: PlanParams, extrusion: ExtrusionParams, fall: FallLineParams, fixed: list,
                  free: list, walker: Walker, *, n_lines: int, n_perimeters: int, unreachable: float) -> Toolpath:
    """The top's Toolpath from its NL-point runs: short runs dropped, ordered, extruded and joined by travels.

    ``fixed`` and ``free`` are lists of (points (n, 3) mm, line index, kind): perimeter runs first in their order,
    then the fall-line and raster runs, ordered here (greedy nearest-end chaining; ``fall.descend`` prints the
    fall-line runs downhill). ``walker`` carries the line checks' counts and extremes (:class:`Walker`). A run
    shorter than the bead width is not printed (counted in ``n_short_runs``). :func:`plan_top` ends here, and so
    may any other choice of the NL-points along the same lines (``envs.fall_line_top``).
    """
    zm = nls.zmap
    gap_min, _ = gap_bounds_mm(nls, params, extrusion, fall)
    runs, short = [], []
    for r in fixed + free:  # no run shorter than a bead is printed on its own, as the raster's
        (runs if np.hypot(*np.diff(r[0][:, :2], axis=0).T).sum() >= params.width_mm else short).append(r)
    if not runs:
        raise SurfaceError("no fall-line path or raster crosses the part: nothing to print")
    n_fixed = sum(1 for r in runs if r[2] == "perimeter")
    here = runs[n_fixed - 1][0][-1, :2] if n_fixed else np.array(zm.origin_mm)
    free = runs[n_fixed:]
    if free:
        fixed_way = np.array([fall.descend and kind == "fall-line" for _, _, kind in free])
        free = [(r[::-1] if down and r[0, 2] < r[-1, 2] else r, k, kind)
                for (r, k, kind), down in zip(free, fixed_way, strict=True)]
        order, rev = chain_nearest([r[0][0, :2] for r in free], [r[0][-1, :2] for r in free], here, ~fixed_way)
        free = [(free[i][0][::-1] if flip else free[i][0], free[i][1], free[i][2])
                for i, flip in zip(order.tolist(), rev.tolist(), strict=True)]
    rate = filament_per_mm(nls.nozzle, params.width_mm, extrusion)
    height = laid_bead_height_mm(nls, params.width_mm, extrusion)
    passes, e = [], 0.0
    for r, k, kind in runs[:n_fixed] + free:
        ev = extruder_positions(r, rate, e)
        passes.append(Pass(r, ev, math.nan, int(k), kind, width_mm=params.width_mm, height_mm=height))
        e = float(ev[-1])
    safe_z = float(np.nanmax(nls.z_nl)) + params.clearance_mm
    beads = printed_surface(nls, [(p.points, p.width_mm) for p in passes], params.reach_tolerance_mm)
    travels = [approach(passes[0].points[0], safe_z)]
    travels += [low_travel(nls, p.points[-1], q.points[0], params.clearance_mm, z_weight=params.travel_z_weight,
                           printed=beads) for p, q in zip(passes[:-1], passes[1:], strict=True)]
    travels.append(lift_off(passes[-1].points[-1], safe_z))
    return Toolpath(
        passes=tuple(passes), travels=tuple(travels), params=params, extrusion=extrusion,
        origin_mm=zm.origin_mm, safe_z_mm=safe_z, max_gouge_mm=float(walker.gouge),
        max_float_mm=float(walker.float), printable=unreachable == 0,
        unreachable_fraction=unreachable, n_lines=n_lines,
        n_perimeters=n_perimeters, n_splits=int(walker.splits), n_breaks=int(walker.breaks),
        min_pick_spacing_mm=float(gap_min), n_short_runs=len(short),
        short_run_length_mm=float(sum(np.linalg.norm(np.diff(r[0], axis=0), axis=1).sum() for r in short)),
    )
