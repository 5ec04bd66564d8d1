"""A shell's runs ridden over its own beads laid before them, where those beads stand above the shell's surface.

Shell j's runs ride the NL-surface of S_j, which clears everything at or below S_j. A bead's top is
level at its tip's height across its width and around its free ends (the bead model of
:mod:`nozzlepath.deposit.beads`; a flat tip face squeezes it while fresh, :mod:`nozzlepath.deposit.face`, as
the simulator does), so a bead can stand above S_j: most of all the round cap of a run's
free end where the run goes downhill (above the slope by up to m w / 2 ahead of the end). A fall-line
run that stops at the shell's fill boundary, cut at a slant, lays such a cap across its neighbour's line,
and the neighbour, printed later on S_j's C-space alone, sinks into it (the shared dome: 5 moves,
0.020 mm deep, at tol 0.01).

:func:`ride_laid` plans each run, in print order, against the C-space of S_j *raised by the beads
already laid*: it deposits every run's beads as the simulator will read them back from the G-code (the
width, and the height from the filament per 3-D length), keeps the nodes where they stand above S_j,
and lifts the later runs' tips to the exact C-space of those nodes
(:func:`nozzlepath.cspace.pyramid.search_points`) wherever they would pass more than a quarter of the
tolerance lower (the G-code's 1 um rounding of both heights stays inside the rest). Raising a tip only
moves the nozzle away from everything below it, so the shell's own guarantee stays; the raised stretch
is a chain of points :data:`RAISE_STEP_MM` apart, each at the highest need over its two neighbouring
pieces, so the straight lines between them clear every sample of the need. A segment is raised only where
that takes at most ``max_raise_mm`` (the slicer: half a shell height for a point tip, the face's radius for a flat
face, whose beads rest on their bed), so the shell's beads stay under the
next shell's surface; on slopes the cone cannot reach, where level bead tops stand far above S_j, raises
without that bound piled up from run to run (peaks: 1.8 mm), and capped ones only lifted beads into later
moves (peaks' raster: 6,434 -> 19,006 colliding moves), so those segments stay as planned.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...cspace.nozzle import Nozzle
from ...cspace.pyramid import build_pyramids, kernel_params, search_points, update_pyramids
from ...deposit.bead import bead_height_mm, max_bead_area_mm2
from ...deposit.beads import Beads, rasterise, run_beads
from ...deposit.face import fresh_windows
from ...surface.zmap import ZMap
from ..sampling import segment_samples
from .runs import Run

#: A tip more than this share of the tolerance under the C-space of the beads laid above S_j is raised onto it.
RAISE_SHARE = 0.25
#: Points of a raised stretch lie this far apart (mm): above the G-code's E resolution (paths.part.shells.MIN_PIECE_MM).
RAISE_STEP_MM = 0.05


def laid_beads(run: Run, origin_mm, filament_diameter_mm: float) -> Beads:
    """The beads the simulator reads back for ``run``: its width, the height its filament per 3-D mm makes.

    A segment without XY motion lays no bead (as the simulator reads a move back); the run's beads go on from
    the next point that moves.
    """
    seg = run.segment_mm
    area = run.filament_mm(filament_diameter_mm) * (math.pi / 4.0 * filament_diameter_mm**2) / np.maximum(seg, 1e-12)
    w = np.full(seg.shape, run.width_mm)
    height = bead_height_mm(np.minimum(area, max_bead_area_mm2(w)), w)
    p = np.asarray(run.points, float)
    moves = np.any(p[1:, :2] != p[:-1, :2], axis=1)
    p = p[np.concatenate(([True], moves))]
    beads = run_beads(p - np.array([*origin_mm, 0.0]), w[moves], height[moves])
    return dataclasses.replace(beads, height_source="volume")


def laid_top(runs, surface: ZMap, nozzle: Nozzle, under_mm: np.ndarray | None = None) -> np.ndarray:
    """(ny, nx) top (mm) of ``runs``' beads, laid in order on ``surface``'s grid, as the simulator reads them back
    (squeezed by a flat tip face while fresh, resting on ``under_mm``, the material printed before them where
    given: :func:`nozzlepath.deposit.beads.rasterise`); -inf where none lays anything."""
    parts = [laid_beads(r, surface.origin_mm, nozzle.filament_diameter_mm) for r in runs]
    parts = [b for b in parts if b.move.size]
    if not parts:
        return np.full(surface.shape, -np.inf)
    starts = np.cumsum([0] + [int(b.move[-1]) + 2 for b in parts[:-1]])  # a move between runs: no run continues
    beads = Beads(np.concatenate([b.move + k for b, k in zip(parts, starts, strict=True)]),
                  *(np.concatenate([getattr(b, f) for b in parts]) for f in
                    ("start_mm", "end_mm", "width_mm", "height_mm", "overfull", "prev_dir", "next_dir")),
                  "run", "volume")
    face = fresh_windows(beads.move, beads.start_mm, beads.end_mm, int(beads.move[-1]) + 1, nozzle.tip_diameter_mm)
    top, _, _ = rasterise(beads, surface, face=face, under_mm=under_mm)
    return np.where(np.isfinite(top), top, -np.inf)


def _need(points: np.ndarray, pyr, kp, zmap: ZMap) -> np.ndarray:
    """Exact C-space height (mm) of the obstacle grid in ``pyr`` at XY ``points`` (k, 2); -inf where none reaches."""
    h = zmap.spacing_mm
    qi = np.ascontiguousarray((points[:, 1] - zmap.origin_mm[1]) / h)
    qj = np.ascontiguousarray((points[:, 0] - zmap.origin_mm[0]) / h)
    out = search_points(*pyr, qi, qj, kp)
    return np.where(np.isfinite(out), out, -np.inf)


def _raise_run(run: Run, pyr, kp, zmap: ZMap, sample_mm: float, slack_mm: float, lipschitz: float,
               cap_mm: float) -> tuple[Run, int]:
    """``run`` with every segment that passes more than ``slack_mm`` under the obstacles' C-space raised onto it,
    where that takes at most ``cap_mm`` (a segment that would need more is left as it was).

    The need (that C-space minus the tip's height) changes by at most ``lipschitz`` per mm along a segment:
    spans are sampled at a quarter grid spacing, and those where the need could pass ``slack_mm`` between
    two samples are sampled five times finer, down to ``sample_mm``.
    """
    p = np.asarray(run.points, float)
    n_seg = len(p) - 1
    seg, t0, t1 = np.arange(n_seg), np.zeros(n_seg), np.ones(n_seg)
    step = 0.25 * zmap.spacing_mm
    while True:
        q, span, t, _ = segment_samples(p[seg], p[seg + 1], step, t0, t1)
        k = seg[span]
        need = _need(q[:, :2], pyr, kp, zmap)
        if step <= sample_mm:
            break
        d = need - q[:, 2]
        same = span[1:] == span[:-1]
        maybe = same & (np.maximum(d[1:], d[:-1]) > slack_mm - lipschitz * 0.5 * step)
        if not maybe.any():
            return run, 0
        seg, t0, t1 = k[:-1][maybe], t[:-1][maybe], t[1:][maybe]
        step = max(step / 5.0, sample_mm)
    over = np.zeros(n_seg, bool)
    over[k[need > q[:, 2] + slack_mm]] = True
    over[k[need > q[:, 2] + cap_mm]] = False  # out of reach of a bounded raise: left as planned
    if not over.any():
        return run, 0
    need, seg_of = np.clip(need, q[:, 2], q[:, 2] + cap_mm), k
    pts, heights = [p[:1]], []
    for k in range(len(p) - 1):
        a, b = p[k], p[k + 1]
        if not over[k]:
            pts.append(b[None])
            heights.append(run.height_mm[k])
            continue
        on = seg_of == k
        m = max(1, math.ceil(float(np.hypot(*(b[:2] - a[:2]))) / RAISE_STEP_MM))
        piece = np.minimum((t[on] * m).astype(np.int64), m - 1)
        top = np.full(m, -np.inf)
        np.maximum.at(top, piece, need[on])
        # each point of the chain at the highest need over the pieces either side: the lines clear every sample
        chain = a + (np.arange(m + 1) / m)[:, None] * (b - a)
        lift = np.concatenate(([top[0]], np.maximum(top[:-1], top[1:]), [top[-1]])) - chain[:, 2]
        chain[:, 2] += np.clip(lift, 0.0, cap_mm)
        chain[0, 2] = max(chain[0, 2], pts[-1][-1, 2])
        pts[-1] = np.vstack((pts[-1][:-1], chain[:1]))
        pts.append(chain[1:])
        heights.extend([run.height_mm[k]] * m)
    return (Run(np.vstack(pts), np.asarray(heights), run.width_mm, run.spacing_mm, run.feature, run.layer,
                run.shell), int(over.sum()))


def ride_laid(runs, surface: ZMap, nozzle: Nozzle, tol_mm: float, max_raise_mm: float, *,
              under_mm: np.ndarray | None = None) -> tuple[list[Run], int, np.ndarray]:
    """One shell's ``runs`` (print order), each raised over the beads of those before it (module docstring).

    Parameters
    ----------
    runs : sequence of Run
        The shell's runs on the NL-surface of ``surface``.
    surface : ZMap
        The shell's surface S_j (the C-space its runs ride clears everything at or below it).
    nozzle : Nozzle
    tol_mm : float
        The shell's tolerance: a tip more than ``RAISE_SHARE * tol_mm`` below the C-space of the beads that
        stand above S_j is raised onto it.
    max_raise_mm : float
        Most a tip is raised (mm): the shell's beads stay this close to S_j, under the next shell's surface
        (the slicer passes half a shell height). A segment that would need more (slopes steeper than the cone
        reaches, where level bead tops stand far above S_j) is left as planned, and the self-check reports it.
    under_mm : (ny, nx) float, optional
        The top of what was printed before the shell (-inf or NaN: nothing): with a flat face the beads rest on
        it and on the shell's earlier beads (:func:`laid_top`).

    Returns
    -------
    (runs, raised_segments, laid_mm)
        The runs (unchanged where nothing was laid above S_j near them), how many segments were raised, and the
        (ny, nx) top of the shell's beads as the simulator reads them back (-inf where none).
    """
    h = surface.spacing_mm
    slack = RAISE_SHARE * tol_mm
    sample = min(0.25 * h, slack / nozzle.cone_slope)
    reach = nozzle.reach_radius_mm
    ground = np.where(surface.mask, surface.z, np.inf)
    laid = np.full(surface.shape, -np.inf)
    obstacles = np.zeros(surface.shape, bool)
    kp = kernel_params(nozzle, h)
    pyr, built_for, in_pyr = None, -1, None
    out, raised, changes = [], 0, 0
    for run in runs:
        lo = np.floor((run.points[:, :2].min(axis=0) - reach - np.array(surface.origin_mm)) / h).astype(int)
        hi = np.ceil((run.points[:, :2].max(axis=0) + reach - np.array(surface.origin_mm)) / h).astype(int)
        window = (slice(max(lo[1], 0), max(hi[1] + 1, 0)), slice(max(lo[0], 0), max(hi[0] + 1, 0)))
        if obstacles[window].any():
            if built_for != changes:  # the obstacles as they are now; only the nodes changed since are refilled
                want = np.where(obstacles, laid, -np.inf)
                if pyr is None:
                    pyr = build_pyramids(want, nozzle, h)
                else:
                    ii, jj = np.nonzero(want != in_pyr)
                    update_pyramids(pyr, nozzle, h, ii, jj, want[ii, jj])
                in_pyr, built_for = want, changes
            run, n = _raise_run(run, pyr, kp, surface, sample, slack, 2.0 * nozzle.cone_slope, max_raise_mm)
            raised += n
        out.append(run)
        below = laid if under_mm is None else np.fmax(laid, under_mm)
        with np.errstate(invalid="ignore"):
            laid = np.fmax(laid, laid_top([run], surface, nozzle, below))
            new = (laid > ground) & ~obstacles
        if new.any():
            obstacles |= new
            changes += 1
    return out, raised, laid
