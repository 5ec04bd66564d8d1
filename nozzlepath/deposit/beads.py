"""Beads as segments and the laid-material height map they make: the one deposit model of the simulator, the
collision check and the planners that ride over beads already laid.

In plan view a bead is the set of points within w/2 of its segment: a rectangle with a half-disc cap at each
end. Its top follows the nozzle tip's height along the segment (z interpolated between the segment's ends, so
non-planar lines leave non-planar beads), level across its width and around its caps, falling along its rounded
sides within the last h/2 of each edge (:func:`nozzlepath.deposit.bead.edge_drop_mm`). Where a bead continues
the previous one (``prev_dir``, ``next_dir``), the two are one: the end cap keeps only the points behind the next
bead's start (along the next bead's direction), the start cap only the points ahead of the previous bead's end,
i.e. the outer wedge of a corner (a straight joint keeps nothing), so a polyline's bead has no cap standing above
the line where it goes downhill; caps at free ends stay whole. The height map at a grid node is the highest bead
top over it; nodes no bead reaches are uncovered.

Rasterisation is a numba loop over segments and the nodes of their bounding boxes (no per-node Python work), so
100k beads take well under a second; ties keep the earlier bead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from ..surface.zmap import ZMap
from ..tolerances import BEAD_EDGE_EPS_MM
from .bead import edge_drop_mm
from .face import FreshWindows, continues_run, squeezed_top_mm

#: Segments rasterised per call of the numba kernel (granularity of the progress bar).
_CHUNK = 131072


@dataclass(frozen=True)
class Beads:
    """Beads as segments in a grid's frame (mm): a G-code file's extruding moves, or a plan's runs.

    Attributes
    ----------
    move : (m,) int64
        Index of each bead's move (in the :class:`~nozzlepath.gcode.read.Moves`, or in the run).
    start_mm, end_mm : (m, 3) float64, mm
        Segment ends: x, y from grid node (0, 0) (x along columns, y along rows) and the nozzle tip's
        design height (the bead's top).
    width_mm, height_mm : (m,) float64, mm
    overfull : (m,) bool
        Beads whose filament would not fit a bead of their width (height capped at the width).
    prev_dir, next_dir : (m, 2) float64
        Unit XY direction of the bead continued at the start / continuing at the end, (0, 0) at free ends:
        the start cap keeps only points ahead of the start along ``prev_dir``, the end cap only points behind
        the end along ``next_dir``.
    width_source, height_source : str
        Where widths and heights came from (``"option"``, ``"gcode ;WIDTH:"``, ``"default"``, ``"volume"``).
    """

    move: np.ndarray
    start_mm: np.ndarray
    end_mm: np.ndarray
    width_mm: np.ndarray
    height_mm: np.ndarray
    overfull: np.ndarray
    prev_dir: np.ndarray
    next_dir: np.ndarray
    width_source: str
    height_source: str


def segment_beads(start_mm: np.ndarray, end_mm: np.ndarray, width_mm, height_mm) -> Beads:
    """Beads of free segments (whole caps at both ends), in the grid's frame.

    Parameters
    ----------
    start_mm, end_mm : (m, 3) float, mm
        Segment ends (node (0, 0) at x = y = 0; z the tip's height, the bead's top), each segment of XY length > 0
        (a move without XY motion lays no bead).
    width_mm, height_mm : float or (m,) float, mm
        Each bead's width and height (height 0: the bead's top is level out to its edges).

    Returns
    -------
    Beads
        ``move`` numbers the segments from 0; sources ``"run"``.
    """
    a, b = np.asarray(start_mm, float), np.asarray(end_mm, float)
    m = len(a)
    w = np.broadcast_to(np.asarray(width_mm, float), (m,)).copy()
    h = np.broadcast_to(np.asarray(height_mm, float), (m,)).copy()
    none = np.zeros((m, 2))
    return Beads(np.arange(m), a, b, w, h, np.zeros(m, bool), none, none.copy(), "run", "run")


def run_beads(points_mm: np.ndarray, width_mm, height_mm) -> Beads:
    """The beads of one continuous run through ``points_mm`` ((n, 3) float, mm), each joined to its neighbours as
    the simulator joins a run's moves (:func:`segment_beads` for the other arguments)."""
    p = np.asarray(points_mm, float)
    beads = segment_beads(p[:-1], p[1:], width_mm, height_mm)
    d = p[1:, :2] - p[:-1, :2]
    unit = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    beads.prev_dir[1:], beads.next_dir[:-1] = unit[:-1], unit[1:]
    return beads


@numba.njit(cache=True)
def _row_span(py, dx, dy, l2, half):
    """(lo, hi): the x offsets (from the segment's start) of the points at y offset ``py`` within ``half`` of the
    segment from (0, 0) to (dx, dy) (``l2`` its squared length); lo > hi where there are none."""
    lo, hi = np.inf, -np.inf
    for cy, cx in ((py, 0.0), (py - dy, dx)):  # the round caps
        r2 = half * half - cy * cy
        if r2 >= 0.0:
            s = math.sqrt(r2)
            lo, hi = min(lo, cx - s), max(hi, cx + s)
    if l2 > 0.0:  # the band: 0 <= t <= 1 and |distance from the line| <= half, each linear in x
        a, b = -np.inf, np.inf
        ln = math.sqrt(l2)
        for coef, c0, c1 in ((dx, -py * dy, l2 - py * dy), (dy, py * dx - half * ln, py * dx + half * ln)):
            if coef != 0.0:
                u, v = c0 / coef, c1 / coef
                a, b = max(a, min(u, v)), min(b, max(u, v))
            elif not (c0 <= 0.0 <= c1):
                a, b = np.inf, -np.inf
        if a <= b:
            lo, hi = min(lo, a), max(hi, b)
    return lo, hi


@numba.njit(cache=True)
def rasterise_segments(seg, width, height, prev_dir, next_dir, spacing, top, owner, touched, first, face_seg,
                       n_window, face_r, run, run_of, under):
    """Raise ``top`` (ny, nx) to each bead's top over the nodes it covers; ``owner`` gets the bead index,
    ``touched[k]`` whether bead k covers any node.

    seg : (m, 6) x0 y0 z0 x1 y1 z1 (mm, design frame with node (0, 0) at x = y = 0).
    face_seg, n_window, face_r : the tip faces that squeeze each bead while fresh (:mod:`nozzlepath.deposit.face`):
    bead k's top is ironed by the faces of radius ``face_r`` (mm) along ``face_seg[first + k : first + k +
    n_window[k]]`` (same frame); ``face_r`` 0 leaves every top raw.
    run, run_of, under : with a face, where each bead rests (:func:`rasterise`): ``run`` (m,) each bead's run;
    ``run_of`` (ny, nx) the run that last covered each node and ``under`` (ny, nx) the top it found there (mm,
    -inf: nothing), both updated here. A node a run covers first takes ``top`` as what lies under the run.
    """
    ny, nx = top.shape
    for k in range(seg.shape[0]):
        x0, y0, z0, x1, y1, z1 = seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3], seg[k, 4], seg[k, 5]
        w = width[k]
        hb = height[k]
        half = 0.5 * w + BEAD_EDGE_EPS_MM
        dx = x1 - x0
        dy = y1 - y0
        l2 = dx * dx + dy * dy
        pdx, pdy, ndx, ndy = prev_dir[k, 0], prev_dir[k, 1], next_dir[k, 0], next_dir[k, 1]
        joined_prev = pdx * pdx + pdy * pdy > 0.0
        joined_next = ndx * ndx + ndy * ndy > 0.0
        j0 = max(int(math.ceil((min(x0, x1) - half) / spacing)), 0)
        j1 = min(int(math.floor((max(x0, x1) + half) / spacing)), nx - 1)
        i0 = max(int(math.ceil((min(y0, y1) - half) / spacing)), 0)
        i1 = min(int(math.floor((max(y0, y1) + half) / spacing)), ny - 1)
        for i in range(i0, i1 + 1):
            py = i * spacing - y0
            lo, hi = _row_span(py, dx, dy, l2, half)
            if lo > hi:
                continue
            # The nodes of this row within half a width of the segment, one node of slack each side: a long
            # diagonal costs its band, not its bounding box.
            ja = max(j0, int(math.ceil((x0 + lo) / spacing)) - 1)
            jb = min(j1, int(math.floor((x0 + hi) / spacing)) + 1)
            for j in range(ja, jb + 1):
                px = j * spacing - x0
                t = (px * dx + py * dy) / l2
                if t < 0.0:
                    if joined_prev and px * pdx + py * pdy <= 0.0:
                        continue  # inside the previous bead's body
                    t = 0.0
                elif t > 1.0:
                    if joined_next and (px - dx) * ndx + (py - dy) * ndy >= 0.0:
                        continue  # inside the next bead's body
                    t = 1.0
                ex = px - t * dx
                ey = py - t * dy
                drop = edge_drop_mm(math.sqrt(ex * ex + ey * ey), w, hb)
                if drop == np.inf:
                    continue
                touched[k] = True
                zc = z0 + t * (z1 - z0)
                if face_r > 0.0:
                    if run_of[i, j] != run[k]:
                        run_of[i, j] = run[k]
                        under[i, j] = top[i, j]
                    if zc - hb - face_r <= under[i, j] < zc - hb:  # resting on its bed, under the tip
                        zc = under[i, j] + hb
                z = zc - drop
                if face_r > 0.0:
                    z = squeezed_top_mm(z, zc - hb, j * spacing, i * spacing, face_seg, first + k,
                                        first + k + n_window[k], face_r, t)
                if z > top[i, j]:
                    top[i, j] = z
                    owner[i, j] = first + k


def rasterise(beads: Beads, zmap: ZMap, *, face: FreshWindows | None = None, under_mm: np.ndarray | None = None,
              progress: bool = False):
    """Top surface of the beads on the Z-map's grid, each squeezed by the tip face while fresh where ``face`` is
    given (:func:`nozzlepath.deposit.face.fresh_windows`; None: the raw beads).

    With a face of radius r a bead also *rests on its bed*: where the top of the material under a node before
    the bead's run (the earlier beads, and ``under_mm`` (ny, nx), what was printed before these beads; -inf or
    NaN: nothing) lies between the hanging bead's bottom (tip height - bead height) and r below it, the bead's
    top there is that bed plus its height. A level face on a slope rests on its uphill edge, its tip up to
    tan(slope) r above the surface (r on the 45 degree slopes a cone as steep lets it print): the bead lies on
    its bed, as extruded plastic does, instead of hanging from the tip. Over a deeper gap (a bridge over sparse
    infill, an overhang) it hangs from the tip as before, and a point tip lays every bead from its tip.

    Returns
    -------
    height_mm : (ny, nx) float64, mm
        Highest bead top over each node, NaN where no bead reaches.
    owner : (ny, nx) int64
        Index into ``beads`` of the bead that forms H there, -1 where uncovered.
    touched : (m,) bool
        Whether each bead covers at least one node.
    """
    top = np.full(zmap.shape, -np.inf)
    if under_mm is not None:
        top = np.where(np.isnan(under_mm), -np.inf, np.asarray(under_mm, dtype=np.float64))
    owner = np.full(zmap.shape, -1, dtype=np.int64)
    touched = np.zeros(beads.move.shape, dtype=np.bool_)
    seg = np.ascontiguousarray(np.concatenate([beads.start_mm, beads.end_mm], axis=1))
    n = seg.shape[0]
    n_window = np.zeros(n, np.int64) if face is None else np.ascontiguousarray(face.n_window)
    face_r = 0.0 if face is None else float(face.radius_mm)
    run = np.zeros(n, np.int64)
    if n:
        run[1:] = np.cumsum(~continues_run(beads.move, beads.start_mm, beads.end_mm))
    run_of = np.full(zmap.shape, -1, np.int64)
    under = np.full(zmap.shape, -np.inf)
    bar = None
    if progress and n > _CHUNK:
        from tqdm import tqdm

        bar = tqdm(total=n, desc="depositing beads", unit="bead", unit_scale=True, leave=False)
    for a in range(0, n, _CHUNK):
        b = min(a + _CHUNK, n)
        rasterise_segments(seg[a:b], np.ascontiguousarray(beads.width_mm[a:b]),
                           np.ascontiguousarray(beads.height_mm[a:b]), np.ascontiguousarray(beads.prev_dir[a:b]),
                           np.ascontiguousarray(beads.next_dir[a:b]), zmap.spacing_mm, top, owner, touched[a:b], a, seg,
                           n_window[a:b], face_r, run[a:b], run_of, under)
        if bar is not None:
            bar.update(b - a)
    if bar is not None:
        bar.close()
    top[owner < 0] = np.nan
    return top, owner, touched
