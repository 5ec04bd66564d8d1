"""Collision check against the material deposited so far, and the over-extrusion it shows.

Every move of a G-code file is checked, in file order, against everything the moves before it laid down
(the beads of :mod:`nozzlepath.deposit.beads`, rasterised by the same kernel onto a grid of the design's
spacing that covers every bead). The move's penetration is

    pen = sup over t in [0, 1] and deposited nodes p of  D(p) - z(t) - T(p - q(t))

with q(t), z(t) the tip along the straight move, D the highest deposit before the move and T the nozzle's
lower envelope (cone, shoulder, block: :mod:`nozzlepath.cspace.nozzle`). It is computed with the C-space's
own exact segment search (:func:`nozzlepath.cspace.pyramid.search_segment`) over a max-pyramid of D that
grows bead by bead; a sloped move is split until the tip's height varies by at most :data:`Z_SPLIT_MM` over
a piece, so pen is exact to that (horizontal and vertical moves are exact). A move collides when

* it extrudes, or moves only vertically (a lift off or a descent onto a bead), and pen > ``tol_mm``;
* it travels (no filament, XY motion) and pen > 0: it enters the material;

either by more than :data:`~nozzlepath.sim.defaults.CONTACT_MM` (the G-code's resolution: a move written at a
surface's height touches it, as a planar slicer's travel over the layer it prints, or a start block's travel
along its prime line). A travel that comes closer than ``clearance_mm`` to the material without entering it is
counted apart (``travels_within_clearance``), not as a collision.

Only cooled material is "before" a move: a bead enters D when it is released
(:mod:`nozzlepath.deposit.face`): once the tip has gone the tip face's diameter d of path past it along its run,
or its run has ended; with its top squeezed by the faces that ironed it while fresh. The bead a move lays, and
with a flat face the fresh beads of its run within d behind it, are exempt from the whole head. That is safe:
while fresh, a bead is squeezed under the face of every move of its window, so the face stands on or above it
wherever it covers it; the fresh nodes lie within half a bead width of the path the tip swept (inside the face's
swept footprint where the bead is no wider than the face), at most at the tip's height where it laid them, so only
the cone's foot can meet them beyond the face, and only where the bead behind the tip rises faster than the cone
(a slope steeper than the cone, which the head cannot print anyway); the parts above the cone stand higher
still. What it leaves out:
a fresh bead under the cone or a higher part on such a slope, and the face pressing into a fresh bead deeper than
the bead is tall (the squeeze stops at the bead's bottom; what lies under it is older and is checked). With a
point tip (d = 0) each bead is released at the next move: the bead being laid by the move itself is not
"before" it. With a printable slope (the cone steeper than the surface) the beads laid just before, under and
behind the tip, stand below the cone: PrusaSlicer's planar output and ``nozzlepath plan``'s top pass come out
clean. Beads are laid into the pyramid in the kernel at their release move (the release moves are computed
beforehand, vectorised).

Each colliding move names the head part that presses deepest (:mod:`nozzlepath.sim.head_parts`): the move is
searched again with each part alone, bounded below by the whole head's penetration, so it costs about one pruned
search per part.

Over-extrusion (plastic per area against what the layers can hold): every bead adds its cross-section's
thickness at each node it covers (the rounded rectangle of :mod:`nozzlepath.deposit.bead`, h wide open over
the flat middle, thinner along the rounded sides), so a column holds the plastic P laid over it; the room the
column has is its height C = top - lowest bead bottom. Averaged over a window of about two bead widths (plastic
spreads across a bead), the excess P - C (mm of plastic per area) is plastic that cannot fit. A slicer's beads
at its extrusion spacing w - (1 - pi/4) h hold exactly their layer (P = C up to the rounding of the grid and
where infill overlaps perimeters); beads piled closer than that, or fed more plastic than their layer's
height holds, show. A node over-fills when its excess is over ``overfill_share`` of the median bead height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from scipy import ndimage

from ..cspace.nozzle import Nozzle
from ..cspace.pyramid import KernelParams, kernel_params, pyramid_layout, search_segment
from ..deposit.beads import Beads, rasterise_segments
from ..deposit.face import fresh_windows
from ..errors import ParameterError
from ..gcode.read import Moves
from ..tolerances import BEAD_EDGE_EPS_MM
from .defaults import CONTACT_MM, CollisionParams
from .head_parts import part_kernels

#: A sloped move is split until the tip's height varies by at most this (mm) over a piece: pen is exact to it.
Z_SPLIT_MM = 1e-4
#: Most nodes of the collision grid (the beads' bounding box at the design's spacing): about 0.4 GB with its
#: pyramid. A file whose beads span more is refused with the grid it would need.
MAX_GRID_NODES = 40_000_000
#: Rows of the collision grid a bead is laid in at a time: each block's window spans only the columns the bead
#: reaches in those rows, so a long diagonal bead costs its band's nodes, not its bounding box's.
_DEPOSIT_ROWS = 8
#: Moves checked per call of the numba kernel (granularity of the progress bar).
_CHUNK = 65536
#: Move kinds as the kernel reads them.
_TRAVEL, _EXTRUDE, _VERTICAL, _STILL = 0, 1, 2, 3


@dataclass(frozen=True)
class CollisionResult:
    """Per-move penetration and per-area over-fill of a file (see the module docstring).

    Attributes
    ----------
    penetration_mm : (n,) float64, mm
        pen of each move where it exceeds its threshold, else the threshold itself.
    threshold_mm : (n,) float64, mm
        tol (extruding, vertical) or -clearance (travel); +inf for moves that do not move.
    collided : (n,) bool
        Moves that go more than :data:`~nozzlepath.sim.defaults.CONTACT_MM` into the material beyond what they
        are allowed (tol; a travel nothing): the collisions.
    excess_per_area_mm : (ny, nx) float64, mm
        Plastic per area the columns cannot hold (:func:`excess_per_area_mm`) on the design's grid, NaN where
        no bead lies.
    overfilled : (ny, nx) bool
        Covered design nodes whose excess is over ``overfill_share`` of the median bead height.
    report : dict
        JSON-ready summary (keys in :func:`check_collisions`).
    """

    penetration_mm: np.ndarray
    threshold_mm: np.ndarray
    collided: np.ndarray
    excess_per_area_mm: np.ndarray
    overfilled: np.ndarray
    report: dict


@numba.njit(cache=True)
def _penetration(pyr, offs, shapes, seg, h, thr, kp, stack_t):
    """pen of one move (module docstring) where it exceeds ``thr``, else ``thr``. seg: x0 y0 z0 x1 y1 z1 (mm)."""
    x0, y0, z0, x1, y1, z1 = seg[0], seg[1], seg[2], seg[3], seg[4], seg[5]
    best = thr
    sp = 1
    stack_t[0, 0] = 0.0
    stack_t[1, 0] = 1.0
    while sp > 0:
        sp -= 1
        ta = stack_t[0, sp]
        tb = stack_t[1, sp]
        za = z0 + ta * (z1 - z0)
        zb = z0 + tb * (z1 - z0)
        zlo = min(za, zb)
        ai = (y0 + ta * (y1 - y0)) / h
        aj = (x0 + ta * (x1 - x0)) / h
        bi = (y0 + tb * (y1 - y0)) / h
        bj = (x0 + tb * (x1 - x0)) / h
        floor = best + zlo
        top = search_segment(pyr, offs, shapes, ai, aj, bi, bj, floor, kp)
        if top <= floor or top - zlo <= best:
            continue
        if abs(zb - za) <= Z_SPLIT_MM or sp + 2 > stack_t.shape[1]:
            best = top - zlo
            continue
        tm = 0.5 * (ta + tb)
        stack_t[0, sp] = ta
        stack_t[1, sp] = tm
        stack_t[0, sp + 1] = tm
        stack_t[1, sp + 1] = tb
        sp += 2
    return best


@numba.njit(cache=True)
def _blame(pyr, offs, shapes, seg, h, lim, total, pk_scal, pk_boxes, pk_discs, box_span, disc_span, stack_t):
    """Row of the head part (:func:`nozzlepath.sim.head_parts.part_kernels`) that presses deepest in one move whose
    whole head goes ``total`` > ``lim`` (its collision threshold) into the material: the first whose own kernel
    reaches ``total`` (to the split's precision, :data:`Z_SPLIT_MM`); each search is bounded below by that, so a
    part that does not reach it is pruned at once. 0 (the tip face) where none does (float rounding)."""
    floor = max(lim, total - 2.0 * Z_SPLIT_MM)
    for p in range(pk_scal.shape[0]):
        kp = KernelParams(pk_scal[p, 0], pk_scal[p, 1], pk_scal[p, 2], pk_scal[p, 3],
                          pk_boxes[box_span[p, 0]:box_span[p, 1]], pk_discs[disc_span[p, 0]:disc_span[p, 1]])
        if _penetration(pyr, offs, shapes, seg, h, floor, kp, stack_t) > floor:
            return p
    return 0


@numba.njit(cache=True)
def _deposit(pyr, offs, shapes, nx, seg, width, height, prev_dir, next_dir, h, column, face_seg, face_r):
    """Lay one bead into the pyramid's level 0 (and raise the levels above it); add its plastic to ``column``.

    seg (1, 6) mm in the collision grid's frame; width, height, prev_dir, next_dir: the bead's (1,) / (1, 2);
    face_seg (w, 6): its fresh window's moves (its own first), whose faces of radius ``face_r`` squeeze its top.
    column (3, ny * nx) at each node (mm): row 0 += the bead's cross-section thickness (the raw bead's: the plastic
    a face squeezes stays in the column), row 1 += the part of its slab [z_c - h, z_c] above the highest slab top
    so far, row 2 = that highest slab top.
    """
    ny = shapes[0, 0]
    x0, y0, x1, y1 = seg[0, 0], seg[0, 1], seg[0, 3], seg[0, 4]
    half = 0.5 * width[0] + BEAD_EDGE_EPS_MM
    j0 = max(int(math.ceil((min(x0, x1) - half) / h)), 0)
    j1 = min(int(math.floor((max(x0, x1) + half) / h)), nx - 1)
    i0 = max(int(math.ceil((min(y0, y1) - half) / h)), 0)
    i1 = min(int(math.floor((max(y0, y1) + half) / h)), ny - 1)
    dx = x1 - x0
    dy = y1 - y0
    for ia in range(i0, i1 + 1, _DEPOSIT_ROWS):  # blocks of rows: a long diagonal costs its band, not its box
        ib = min(ia + _DEPOSIT_ROWS - 1, i1)
        xa, xb = min(x0, x1), max(x0, x1)
        if dy != 0.0:  # the segment's x over the y the block's rows reach within half a width
            ta = min(max((ia * h - half - y0) / dy, 0.0), 1.0)
            tb = min(max((ib * h + half - y0) / dy, 0.0), 1.0)
            xa, xb = min(x0 + ta * dx, x0 + tb * dx), max(x0 + ta * dx, x0 + tb * dx)
        ja = max(int(math.ceil((xa - half) / h)) - 1, j0)  # a node of slack each side for the rounding
        jb = min(int(math.floor((xb + half) / h)) + 1, j1)
        if jb >= ja:
            _deposit_window(pyr, offs, shapes, nx, seg, width, height, prev_dir, next_dir, h, column, face_seg, face_r,
                            ia, ib, ja, jb)


@numba.njit(cache=True)
def _deposit_window(pyr, offs, shapes, nx, seg, width, height, prev_dir, next_dir, h, column, face_seg, face_r, i0, i1,
                    j0, j1):
    """:func:`_deposit` over the nodes of rows i0..i1 and columns j0..j1 (a window the bead may cover)."""
    x0, y0, z0, x1, y1, z1 = seg[0, 0], seg[0, 1], seg[0, 2], seg[0, 3], seg[0, 4], seg[0, 5]
    hb = height[0]
    local = np.full((i1 - i0 + 1, j1 - j0 + 1), -np.inf)
    owner = np.full(local.shape, -1, np.int64)
    touched = np.zeros(1, np.bool_)
    shifted = seg.copy()
    faces = face_seg.copy()
    for c in (0, 3):
        shifted[0, c] -= j0 * h
        shifted[0, c + 1] -= i0 * h
        faces[:, c] -= j0 * h
        faces[:, c + 1] -= i0 * h
    window = np.full(1, faces.shape[0], np.int64)
    # with a face the bead rests on the material laid before it (deposit.beads.rasterise): what the grid holds
    run = np.zeros(1, np.int64)
    run_of = np.zeros(local.shape, np.int64)
    under = np.empty(local.shape)
    for li in range(local.shape[0]):
        for lj in range(local.shape[1]):
            under[li, lj] = pyr[0, (i0 + li) * nx + j0 + lj]
    rasterise_segments(shifted, width, height, prev_dir, next_dir, h, local, owner, touched, 0, faces, window, face_r,
                       run, run_of, under)
    raw = local
    if face_r > 0.0:
        raw = np.full(local.shape, -np.inf)
        rasterise_segments(shifted, width, height, prev_dir, next_dir, h, raw, owner, touched, 0, faces, window, 0.0,
                           run, run_of, under)
    dx = x1 - x0
    dy = y1 - y0
    l2 = dx * dx + dy * dy
    for li in range(local.shape[0]):
        for lj in range(local.shape[1]):
            if owner[li, lj] < 0:
                continue
            top = local[li, lj]
            i = i0 + li
            j = j0 + lj
            t = min(max(((j * h - x0) * dx + (i * h - y0) * dy) / l2, 0.0), 1.0)
            zc = z0 + t * (z1 - z0)
            k = i * nx + j
            column[0, k] += max(hb - 2.0 * (zc - raw[li, lj]), 0.0)
            if face_r > 0.0 and zc - hb - face_r <= under[li, lj] < zc - hb:  # the slab where the bead rests
                zc = under[li, lj] + hb
            column[1, k] += min(max(zc - max(column[2, k], zc - hb), 0.0), hb)
            column[2, k] = max(column[2, k], zc)
            if top > pyr[0, k]:
                pyr[0, k] = top
                for lev in range(1, shapes.shape[0]):
                    kk = offs[lev] + (i >> lev) * shapes[lev, 1] + (j >> lev)
                    if pyr[0, kk] >= top:
                        break
                    pyr[0, kk] = top


@numba.njit(cache=True)
def _release(until, state, release, n_window, bseg, bwidth, bheight, bprev, bnext, face_r, h, nx, pyr, offs, shapes,
             column):
    """Lay, in order, every bead not laid yet (``state[0]``, the next one) whose release move is at most ``until``."""
    b = state[0]
    while b < release.shape[0] and release[b] <= until:
        _deposit(pyr, offs, shapes, nx, bseg[b:b + 1], bwidth[b:b + 1], bheight[b:b + 1], bprev[b:b + 1],
                 bnext[b:b + 1], h, column, bseg[b:b + n_window[b]], face_r)
        b += 1
    state[0] = b


@numba.njit(cache=True)
def _check(seg, kind, thr, lim, first, state, release, n_window, bseg, bwidth, bheight, bprev, bnext, face_r, h, nx,
           pyr, offs, shapes, kp, column, parts, pen, part_of):
    """Check each move (file index ``first`` + k) against the pyramid after laying every bead released before it
    (``state[0]``: the next bead to lay); name the deepest head part of each move over its limit ``lim``."""
    stack_t = np.empty((2, 256), np.float64)
    pk_scal, pk_boxes, pk_discs, box_span, disc_span = parts
    for k in range(seg.shape[0]):
        _release(first + k, state, release, n_window, bseg, bwidth, bheight, bprev, bnext, face_r, h, nx, pyr, offs,
                 shapes, column)
        if kind[k] == _STILL:
            pen[k] = thr[k]
            continue
        pen[k] = _penetration(pyr, offs, shapes, seg[k], h, thr[k], kp, stack_t)
        if pen[k] > lim[k]:
            part_of[k] = _blame(pyr, offs, shapes, seg[k], h, lim[k], pen[k], pk_scal, pk_boxes, pk_discs, box_span,
                                disc_span, stack_t)


def _collision_grid(beads: Beads, spacing_mm: float):
    """(i_off, j_off, ny, nx): the design-grid-aligned node window that covers every bead."""
    ends = np.concatenate([beads.start_mm[:, :2], beads.end_mm[:, :2]])
    reach = float(beads.width_mm.max()) / 2 + 2 * spacing_mm
    lo = np.floor((ends.min(axis=0) - reach) / spacing_mm).astype(np.int64)
    hi = np.ceil((ends.max(axis=0) + reach) / spacing_mm).astype(np.int64)
    nx, ny = (hi - lo + 1).tolist()
    if nx * ny > MAX_GRID_NODES:
        raise ParameterError(
            f"the beads span {nx * spacing_mm:.1f} x {ny * spacing_mm:.1f} mm: the collision check's grid at the "
            f"design's spacing {spacing_mm} mm would have {nx * ny} nodes, more than {MAX_GRID_NODES}; "
            f"give the surface a coarser spacing")
    return int(lo[1]), int(lo[0]), ny, nx


def check_collisions(moves: Moves, beads: Beads, design_shape, spacing_mm: float, shift_mm, nozzle: Nozzle,
                     params: CollisionParams | None = None, *, mask=None, owner=None,
                     progress: bool = False) -> CollisionResult:
    """Check every move against the material laid before it; the over-extrusion of every bead.

    Parameters
    ----------
    moves : Moves
        The file's moves (machine frame).
    beads : Beads
        Their beads in the design grid's frame (:func:`nozzlepath.sim.simulate.beads_from_moves`).
    design_shape : (int, int)
        (ny, nx) of the design's grid; the over-fill grids are returned on it.
    spacing_mm : float
        The design's grid spacing: the collision grid's spacing.
    shift_mm : (3,) float
        Machine XYZ of the design frame's origin (the simulation's offset and z offset).
    nozzle : Nozzle
    params : CollisionParams, optional
    mask : (ny, nx) bool, optional
        The part's nodes: the over-fill shares are taken over its covered nodes (default: every node).
    owner : (ny, nx) int, optional
        Move index forming the top at each design node (the simulation's), for the worst over-fill's line.
    progress : bool
        tqdm bar on stderr for large files.

    Report keys: ``collisions`` (moves into the material beyond their allowance, module docstring),
    ``extruding_collisions``, ``travel_collisions`` (travels and vertical moves), ``travels_within_clearance``
    (travels closer than the clearance that do not collide), ``contact_mm``, ``worst`` (``line``, ``move``,
    ``penetration_mm``, ``kind``, ``threshold_mm``, ``part``: the deepest collision and the head part that presses
    deepest in it, None when clean), ``by_part`` (colliding moves by the part that presses deepest, every part of
    the head), ``face`` (``diameter_mm``: the tip face's; ``fresh_window_mm``: the path past a bead within which it
    is fresh; ``fresh_length``: how that path is measured), ``tol_mm``, ``clearance_mm``, ``nozzle``, and
    ``overfill``
    (``threshold_mm``: the excess per area over which a node over-fills, ``area_share``: share of the covered
    part that does, ``excess_mm3``: excess per area summed over the covered part times the cell area,
    ``worst_excess_mm``, ``worst_at_mm`` (x, y from grid node (0, 0)) and ``worst_line``: the top move there).
    """
    params = params or CollisionParams()
    n = len(moves)
    shift = np.asarray(shift_mm, float)
    i_off, j_off, ny, nx = _collision_grid(beads, spacing_mm)
    origin = np.array([j_off * spacing_mm, i_off * spacing_mm, 0.0])
    seg = np.ascontiguousarray(np.concatenate([moves.start_mm - shift - origin, moves.end_mm - shift - origin], 1))
    kind = np.full(n, _TRAVEL, np.int8)
    kind[moves.length_xy_mm == 0] = _VERTICAL
    kind[moves.length_3d_mm == 0] = _STILL
    kind[moves.extruding] = _EXTRUDE
    thr = np.where(kind == _TRAVEL, -params.clearance_mm, params.tol_mm)
    thr[kind == _STILL] = np.inf
    lim = np.where(kind == _TRAVEL, 0.0, thr) + CONTACT_MM
    face = fresh_windows(beads.move, beads.start_mm, beads.end_mm, n, nozzle.tip_diameter_mm)
    bseg = np.ascontiguousarray(np.concatenate([beads.start_mm - origin, beads.end_mm - origin], axis=1))
    offs, shapes, size = pyramid_layout(ny, nx)
    pyr = np.full((1, size), -np.inf)
    column = np.zeros((3, ny * nx))
    column[2] = -np.inf
    pen = np.empty(n)
    part_of = np.full(n, -1, np.int64)
    bar = None
    if progress and n > _CHUNK:
        from tqdm import tqdm

        bar = tqdm(total=n, desc="checking collisions", unit="move", unit_scale=True, leave=False)
    state = np.zeros(1, np.int64)
    beads_args = (face.release, face.n_window, bseg, np.ascontiguousarray(beads.width_mm),
                  np.ascontiguousarray(beads.height_mm), np.ascontiguousarray(beads.prev_dir),
                  np.ascontiguousarray(beads.next_dir), face.radius_mm, spacing_mm, nx, pyr, offs, shapes)
    pk = part_kernels(nozzle, spacing_mm)
    parts = (pk.scalars, pk.boxes, pk.discs, pk.box_span, pk.disc_span)
    kp = kernel_params(nozzle, spacing_mm)
    for a in range(0, n, _CHUNK):
        b = min(a + _CHUNK, n)
        _check(seg[a:b], kind[a:b], thr[a:b], lim[a:b], a, state, *beads_args, kp, column, parts, pen[a:b],
               part_of[a:b])
        if bar is not None:
            bar.update(b - a)
    _release(n, state, *beads_args, column)
    if bar is not None:
        bar.close()
    window = (design_shape, i_off, j_off)
    plastic = _on_design(column[0].reshape(ny, nx), *window, 0.0)
    room = _on_design(column[1].reshape(ny, nx), *window, 0.0)
    width = float(np.median(beads.width_mm))
    excess, share = excess_per_area_mm(plastic, room, 2 * int(round(width / spacing_mm)) + 1)
    covered = room > 0 if mask is None else (room > 0) & mask
    over = covered & (share > params.overfill_share)
    travel = kind == _TRAVEL
    hit = pen > lim
    report = {
        "collisions": int(hit.sum()),
        "extruding_collisions": int((hit & (kind == _EXTRUDE)).sum()),
        "travel_collisions": int((hit & (kind != _EXTRUDE)).sum()),
        "travels_within_clearance": int((travel & (pen > thr) & ~hit).sum()),
        "contact_mm": CONTACT_MM,
        "worst": _worst(moves, pen, thr, kind, hit, part_of, pk.names),
        "by_part": {name: int(np.count_nonzero(hit & (part_of == k))) for k, name in enumerate(pk.names)},
        "face": {"diameter_mm": nozzle.tip_diameter_mm, "fresh_window_mm": face.window_mm,
                 "fresh_length": "xy path length along the run"},
        "tol_mm": params.tol_mm,
        "clearance_mm": params.clearance_mm,
        "nozzle": nozzle.to_dict(),
        "overfill": _overfill_report(excess, share, over, covered, spacing_mm, params.overfill_share, owner, moves),
    }
    return CollisionResult(pen, thr, hit, excess, over, report)


def excess_per_area_mm(plastic_mm, room_mm, window: int):
    """Plastic per area that the layers around each node cannot hold, absolute and as a share of their room.

    Over a ``window``-node square: (sum of plastic - sum of room) / nodes (mm) and / room (share), both
    clipped at 0; NaN where a node has no room (no bead). Arrays (ny, nx) mm.
    """
    n = ndimage.uniform_filter(np.ones_like(room_mm), window, mode="constant")
    sp = ndimage.uniform_filter(plastic_mm, window, mode="constant")
    sr = ndimage.uniform_filter(room_mm, window, mode="constant")
    has = room_mm > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        absolute = np.where(has, np.maximum(sp - sr, 0.0) / n, np.nan)
        share = np.where(has, np.maximum(sp - sr, 0.0) / sr, np.nan)
    return absolute, share


def _on_design(grid, design_shape, i_off, j_off, fill):
    """The design-grid window (``design_shape``) of a collision-grid array, ``fill`` where it has no node."""
    dny, dnx = design_shape
    out = np.full(design_shape, fill)
    gi0, gj0 = max(i_off, 0), max(j_off, 0)
    gi1, gj1 = min(i_off + grid.shape[0], dny), min(j_off + grid.shape[1], dnx)
    if gi1 > gi0 and gj1 > gj0:
        out[gi0:gi1, gj0:gj1] = grid[gi0 - i_off:gi1 - i_off, gj0 - j_off:gj1 - j_off]
    return out


_KIND_NAMES = {_TRAVEL: "travel", _EXTRUDE: "extruding", _VERTICAL: "vertical"}


def _worst(moves, pen, thr, kind, hit, part_of, names):
    if not hit.any():
        return None
    k = int(np.argmax(np.where(hit, pen, -np.inf)))
    return {"line": int(moves.line[k]), "move": k, "penetration_mm": float(pen[k]), "kind": _KIND_NAMES[int(kind[k])],
            "threshold_mm": float(thr[k]), "part": names[part_of[k]]}


def _overfill_report(excess, share, over, covered, spacing_mm, threshold, owner, moves):
    nodes = int(covered.sum())
    report = {"share_threshold": threshold, "area_share": float(over.sum() / nodes) if nodes else None,
              "excess_mm3": float(np.sum(np.where(covered, excess, 0.0)) * spacing_mm * spacing_mm),
              "worst_excess_mm": None, "worst_share": None, "worst_at_mm": None, "worst_line": None}
    if nodes:
        e = np.where(covered, share, -np.inf)
        i, j = np.unravel_index(int(np.argmax(e)), e.shape)
        report.update(worst_excess_mm=float(np.max(np.where(covered, excess, 0.0))), worst_share=float(e[i, j]),
                      worst_at_mm=[j * spacing_mm, i * spacing_mm])
        if owner is not None and owner[i, j] >= 0:
            report["worst_line"] = int(moves.line[owner[i, j]])
    return report
