"""The conformal skin of a whole part: N shells on S - (N - j) h_skin, each planned on its own C-space.

Shell j's surface S_j = S - (N - j) * h_skin lies above everything printed before it (the planar
body, the shells below, its own earlier beads), so the NL-surface of S_j with the full nozzle
(cone, shoulder, block) is an exact obstacle field for it: every NL-point and NL-line on it is
collision-free. The raster passes come from the planner (:func:`nozzlepath.paths.top.planner.plan`),
the perimeters are the part's outline inset by w/2 + i w, draped on the NL-surface with the
planner's line check (:func:`nozzlepath.paths.top.steps.line_deviation`).

Each straight NL-line is then cut where the bead under it changes: where the floor steps (the
planar layers' edges under the lowest shell) and where the shell stops being printed (thinner
than the smallest bead: left to the shell above). Pieces of a straight line are pieces of a
checked line, so cutting keeps every guarantee. Each piece's bead height is the shell's local
thickness at its middle (:meth:`nozzlepath.paths.part.body.Staircase.shell_height_mm`), clamped to
the bead range; its filament follows from the bead model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString

from ...cspace.nlsurface import NLSurface, bilinear
from ...surface.zmap import ZMap
from ..raster import raster_frame
from ..top.steps import line_deviation
from .body import Staircase
from .runs import Run

#: Transitions along a line are located to the sampling step / 2**BISECT_STEPS.
BISECT_STEPS = 12
#: Pieces shorter than this (mm) are not cut off a line: their extrusion would be below the G-code's E resolution.
MIN_PIECE_MM = 0.02
#: Along a piece of a shell's line its bead height varies by at most this (mm): the piece is cut where it would not.
MAX_HEIGHT_STEP_MM = 0.05
#: Most parts one piece is cut into for that.
MAX_PARTS = 64


def shell_zmap(zmap: ZMap, stair: Staircase, shell: int) -> ZMap:
    """The Z-map of shell ``shell``'s surface, S - (N - j) h_skin (NaN kept)."""
    return ZMap(zmap.z - stair.shell_offset_mm(shell), zmap.spacing_mm, zmap.origin_mm)


@dataclass(frozen=True)
class BeadRule:
    """The bead under shell ``shell``: the staircase, the layer tops and the design Z-map."""

    zmap: ZMap
    stair: Staircase
    tops_mm: np.ndarray
    shell: int

    def at(self, x_mm, y_mm):
        """(height_mm, kind) of the shell at XY points (:meth:`Staircase.shell_height_mm`); height NaN off the part."""
        s = bilinear(self.zmap.z, self.zmap, x_mm, y_mm)
        return self.stair.shell_height_mm(s, self.tops_mm, self.shell)

    def key(self, x_mm, y_mm):
        """An int64 that changes exactly where the bead changes kind: the floor's kind, or -1 where not printed."""
        t, kind = self.at(x_mm, y_mm)
        with np.errstate(invalid="ignore"):
            printed = np.isfinite(t) & (t >= self.stair.min_bead_mm)
        return np.where(printed, kind, -1)


def pick_schedule(zmap: ZMap, angle_deg: float, width_mm: float, perimeters: int, spacing_mm: float) -> tuple:
    """The planner's pick schedule for a shell: passes that start and end against the innermost perimeter.

    The planner's first pass runs along the part's edge (v = 0) and every later one at most the
    schedule's spacing further. Here the passes step evenly (at most ``spacing_mm``) from the edge to
    ``first``, one bead spacing inside the innermost perimeter's centre line (the passes before it
    are clipped away with the perimeters' band), then evenly from there to the mirror of ``first`` at
    the far edge, so edges along the raster get no gap on either side (wherever the cross slope
    does not tighten the spacing further). Returns ``((0, s0), (first, s1))``, mm.
    """
    _, _, v_max = raster_frame(zmap, angle_deg)
    first = max(perimeters - 0.5, 0.0) * width_mm + (spacing_mm if perimeters else 0.5 * spacing_mm)
    span = v_max - 2.0 * first
    if span <= 0:
        return ((0.0, spacing_mm),)
    s0 = first / math.ceil(first / spacing_mm - 1e-9)
    return ((0.0, s0), (first - 1e-6, span / math.ceil(span / spacing_mm - 1e-9)))


def split_line(points_mm: np.ndarray, rule: BeadRule, sample_mm: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Cut an NL-polyline where its bead changes; the printed pieces as ``(points (m, 3), heights (m - 1,))``.

    Each segment is sampled at most ``sample_mm`` apart; where the key of :meth:`BeadRule.key`
    changes between samples, the change is located by bisection and a point inserted there on
    the straight segment. Pieces whose key is -1 are not printed (the run breaks).
    """
    return split_lines([points_mm], rule, sample_mm)[0]


def split_lines(lines, rule: BeadRule, sample_mm: float) -> list[list[tuple[np.ndarray, np.ndarray]]]:
    """:func:`split_line` of every polyline of ``lines`` ((n_k, 3) arrays, n_k >= 2), in one pass over all their
    segments: the same pieces, line by line, as one call per line."""
    ps = [np.asarray(q, dtype=np.float64) for q in lines]
    if not ps:
        return []
    n_of = np.array([len(q) - 1 for q in ps])
    a, b = np.concatenate([q[:-1] for q in ps]), np.concatenate([q[1:] for q in ps])
    line_of = np.repeat(np.arange(len(ps)), n_of)
    last_seg = np.cumsum(n_of) - 1
    n_seg = np.maximum(1, np.ceil(np.hypot(*(b - a)[:, :2].T) / sample_mm).astype(np.int64))
    seg = np.repeat(np.arange(len(a)), n_seg + 1)
    t = (np.arange(seg.size) - np.repeat(np.cumsum(n_seg + 1) - (n_seg + 1), n_seg + 1)) / n_seg[seg]
    xy = a[seg, :2] + t[:, None] * (b - a)[seg, :2]
    key = rule.key(xy[:, 0], xy[:, 1])
    same_seg = seg[1:] == seg[:-1]
    change = np.flatnonzero(same_seg & (key[1:] != key[:-1]))
    lo, hi = t[change], t[change + 1]
    k_lo = key[change]
    s_idx = seg[change]
    for _ in range(BISECT_STEPS):
        mid = 0.5 * (lo + hi)
        q = a[s_idx, :2] + mid[:, None] * (b - a)[s_idx, :2]
        left = rule.key(q[:, 0], q[:, 1]) == k_lo
        lo, hi = np.where(left, mid, lo), np.where(left, hi, mid)
    # Boundaries: every segment's start, its cuts, and each polyline's end, in order along them.
    bs = np.concatenate((np.arange(len(a)), s_idx, last_seg))
    bt = np.concatenate((np.zeros(len(a)), 0.5 * (lo + hi), np.ones(len(ps))))
    cut = np.concatenate((np.zeros(len(a), bool), np.ones(len(s_idx), bool), np.zeros(len(ps), bool)))
    order = np.lexsort((bt, bs))
    bs, bt, cut = bs[order], bt[order], cut[order]
    # A cut closer than MIN_PIECE_MM to the boundary before or after it on its line goes (a sliver of a segment).
    gap = np.hypot(*np.diff(a[bs, :2] + bt[:, None] * (b - a)[bs, :2], axis=0).T)
    gap[line_of[bs][1:] != line_of[bs][:-1]] = np.inf
    short = np.zeros(len(bs), bool)
    short[1:] |= gap < MIN_PIECE_MM
    short[:-1] |= gap < MIN_PIECE_MM
    keep = ~(cut & short)
    bs, bt = bs[keep], bt[keep]
    pts = a[bs] + bt[:, None] * (b - a)[bs]
    line = line_of[bs]
    within = line[1:] == line[:-1]  # consecutive points on one line: a piece between them
    # Where the bead height varies along a piece (the staircase under the lowest shell on a slope), the piece
    # is cut into equal parts over which it varies by at most MAX_HEIGHT_STEP_MM.
    q1, q3 = 0.75 * pts[:-1] + 0.25 * pts[1:], 0.25 * pts[:-1] + 0.75 * pts[1:]
    h1, _ = rule.at(q1[:, 0], q1[:, 1])
    h3, _ = rule.at(q3[:, 0], q3[:, 1])
    with np.errstate(invalid="ignore"):
        parts = np.nan_to_num(np.ceil(2.0 * np.abs(h3 - h1) / MAX_HEIGHT_STEP_MM), nan=1.0)
    parts = np.where(within, np.clip(parts, 1, MAX_PARTS), 1).astype(np.int64)
    cut_up = np.zeros(len(ps), bool)
    np.logical_or.at(cut_up, line[:-1], parts > 1)
    out = []
    for k in range(len(ps)):
        on = np.flatnonzero(line == k)
        lp = pts[on]
        if cut_up[k]:
            pk = parts[on[:-1]]
            r = np.repeat(np.arange(len(pk)), pk)
            f = (np.arange(r.size) - np.repeat(np.cumsum(pk) - pk, pk)) / pk[r]
            lp = np.vstack((lp[r] + f[:, None] * (lp[r + 1] - lp[r]), lp[-1:]))
        out.append(lp)
    mids = np.concatenate([0.5 * (lp[:-1] + lp[1:]) for lp in out])
    h, _ = rule.at(mids[:, 0], mids[:, 1])
    with np.errstate(invalid="ignore"):
        printed = np.isfinite(h) & (h >= rule.stair.min_bead_mm)
    h = np.clip(h, rule.stair.min_bead_mm, rule.stair.max_bead_mm)
    result, at = [], 0
    for lp in out:
        m = len(lp) - 1
        edges = np.diff(np.concatenate(([0], printed[at:at + m].astype(np.int8), [0])))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        hk = h[at:at + m]
        result.append([(lp[i0:i1 + 1], hk[i0:i1]) for i0, i1 in zip(starts.tolist(), ends.tolist(), strict=True)])
        at += m
    return result


def clip_polyline(points_mm: np.ndarray, area) -> list[np.ndarray]:
    """The pieces of a 3-D polyline whose XY lies inside ``area`` (shapely), z interpolated along it (mm)."""
    p = np.asarray(points_mm, dtype=np.float64)
    line = LineString(p[:, :2])
    cut = line.intersection(area)
    dist = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(p[:, :2], axis=0).T))))
    spans = []
    for g in getattr(cut, "geoms", [cut]):
        if isinstance(g, LineString) and g.length > 1e-9:
            c = np.asarray(g.coords)
            d0, d1 = line.project(shapely.Point(c[0])), line.project(shapely.Point(c[-1]))
            spans.append((min(d0, d1), max(d0, d1)))
    out = []
    for d0, d1 in sorted(spans):
        inner = np.flatnonzero((dist > d0 + 1e-9) & (dist < d1 - 1e-9))
        ds = np.concatenate(([d0], dist[inner], [d1]))
        out.append(np.column_stack([np.interp(ds, dist, p[:, c]) for c in range(3)]))
    return out


def drape(nls: NLSurface, xy_mm: np.ndarray, tol_mm: float, step_mm: float) -> list[np.ndarray]:
    """An XY polyline laid on the NL-surface: NL-points at most ``step_mm`` apart, every NL-line within tol.

    Heights are ``NLSurface.height_at``; a line off by more than ``tol_mm``
    (:func:`~nozzlepath.paths.top.steps.line_deviation`) is halved, down to a quarter of the grid
    spacing; one still off there crosses a jump of the C-space and is not printed (the polyline
    breaks, a travel lifts over it). Returns the printable (m, 3) pieces, mm.
    """
    xy = np.asarray(xy_mm, dtype=np.float64)
    pts = [xy[0]]
    for p, q in zip(xy[:-1], xy[1:], strict=True):
        n = max(1, math.ceil(float(np.hypot(*(q - p))) / step_mm))
        pts.extend(p + (q - p) * (k / n) for k in range(1, n + 1))
    xy = np.array(pts)
    z = nls.height_at(xy[:, 0], xy[:, 1])
    min_len = 0.25 * nls.zmap.spacing_mm
    pieces, cur = [], [np.array((*xy[0], z[0]))]
    for k in range(len(xy) - 1):
        stack = [(np.array((*xy[k], z[k])), np.array((*xy[k + 1], z[k + 1])))]
        while stack:
            p0, p1 = stack.pop()
            ok = np.isfinite(p0[2]) and np.isfinite(p1[2])
            if ok and max(line_deviation(nls, p0, p1, stop_mm=tol_mm)) <= tol_mm:
                if len(cur) == 0:
                    cur = [p0]
                cur.append(p1)
                continue
            if ok and np.hypot(*(p1[:2] - p0[:2])) > 2 * min_len:
                m = 0.5 * (p0[:2] + p1[:2])
                pm = np.array((*m, float(nls.height_at(m[0], m[1]))))
                stack += [(pm, p1), (p0, pm)]
                continue
            if len(cur) > 1:
                pieces.append(np.array(cur))
            cur = []
    if len(cur) > 1:
        pieces.append(np.array(cur))
    return pieces


def shell_runs(rasters, rings, nls: NLSurface, rule: BeadRule, fill_area, *, width_mm: float, spacing_mm: float,
               tol_mm: float, feature: str, start_xy, rings_by_height: bool = False) -> list[Run]:
    """Runs of one shell: its perimeters (``rings``: XY loops, draped on ``nls``), then the planner's ``rasters``.

    ``rasters`` are the planner's NL-polylines (its passes' points), clipped to ``fill_area``;
    everything is cut by :func:`split_lines` where the bead under it changes. ``spacing_mm`` is the
    passes' pick spacing, the strip each run fills (:class:`~nozzlepath.paths.part.runs.Run`).

    ``rings_by_height`` (a flat tip face): a level face across a slope leaves its bead level at its height over the
    face's width, so a loop printed after the one just uphill of it would press into that one's downhill half.
    The loops are printed lowest first (by mean tip height), those below the fill's median height before the
    fill and the others after it, so that everything runs up the slope from what it was laid beside.
    """
    sample = 0.25 * rule.zmap.spacing_mm
    loops = []
    pos = np.asarray(start_xy, dtype=float)
    for xy in rings:
        ring = xy[:-1]
        k = int(np.argmin(np.hypot(ring[:, 0] - pos[0], ring[:, 1] - pos[1])))
        ring = np.roll(ring, -k, axis=0)
        ring = np.vstack((ring, ring[:1]))
        loop = [Run(q, h, width_mm, spacing_mm, "skin_perimeter", layer=-1, shell=rule.shell)
                for split in split_lines(drape(nls, ring, tol_mm, step_mm=1.0), rule, sample) for q, h in split]
        if loop:
            loops.append(loop)
            pos = loop[-1].points[-1, :2]
    pieces = [piece for pts in rasters for piece in clip_polyline(pts, fill_area)]
    fill = [Run(q, h, width_mm, spacing_mm, feature, layer=-1, shell=rule.shell)
            for split in split_lines(pieces, rule, sample) for q, h in split]
    if not rings_by_height:
        return [r for loop in loops for r in loop] + fill
    mean_z = [float(np.mean(np.concatenate([r.points[:, 2] for r in loop]))) for loop in loops]
    median = float(np.median(np.concatenate([r.points[:, 2] for r in fill]))) if fill else np.inf
    order = sorted(range(len(loops)), key=lambda i: mean_z[i])
    below = [r for i in order if mean_z[i] <= median for r in loops[i]]
    above = [r for i in order if mean_z[i] > median for r in loops[i]]
    return below + fill + above


def link_runs(runs, nls: NLSurface, rule: BeadRule, fill_area, *, tol_mm: float, max_link_mm: float) -> list[Run]:
    """Consecutive runs of one feature joined by an extruding link where the straight link is short and safe.

    The fall-line top's runs end at the fill boundary next to the next one's start (nearest-end chaining):
    each free end costs a retraction, a lift and a descent, and a downhill end's level cap stands above
    the slope. A link from run k's end to run k+1's start is printed when it is at most ``max_link_mm``
    long in XY, inside ``fill_area`` grown by a quarter of the width (where the fill reaches into the
    perimeters), one printed piece of :func:`split_line` (no change of bead under it) and its NL-line
    within ``tol_mm`` of the NL-surface (``line_deviation``): the same checks as every other line.
    """
    reach = fill_area.buffer(0.25 * runs[0].width_mm) if runs else fill_area
    sample = 0.25 * rule.zmap.spacing_mm
    out = []
    for r in runs:
        prev = out[-1] if out else None
        if prev is not None and prev.feature == r.feature and prev.spacing_mm == r.spacing_mm:
            a, b = prev.points[-1], r.points[0]
            link = np.array([a, b])
            # No link that dips under the level end of the run before it, none that the run after it would
            # leave downhill beside the link's own level top.
            climbs = b[2] >= a[2] and r.points[1, 2] >= b[2]
            if (climbs and 0.0 < float(np.hypot(*(b[:2] - a[:2]))) <= max_link_mm
                    and reach.covers(LineString(link[:, :2]))
                    and max(line_deviation(nls, a, b, stop_mm=tol_mm)) <= tol_mm):
                pieces = split_line(link, rule, sample)
                if len(pieces) == 1 and np.array_equal(pieces[0][0][[0, -1]], link):
                    out[-1] = Run(np.vstack((prev.points, pieces[0][0][1:-1], r.points)),
                                  np.concatenate((prev.height_mm, pieces[0][1], r.height_mm)), r.width_mm,
                                  r.spacing_mm, r.feature, r.layer, r.shell)
                    continue
        out.append(r)
    return out
