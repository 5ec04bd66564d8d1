"""The flat tip face as it prints: which beads are still fresh, and how far the face squeezes them.

A *run* is a maximal sequence of beads laid by consecutive moves of a file, each starting where the one before
ended (no travel, retraction, lift or any other move between them). Along a run the path position L is the XY
length of the run's moves so far (the face moves in XY; a run's Z does not add to how far the tip has gone from
a bead). Bead b ends at L_end(b). With a face of diameter d:

* **fresh**: bead b is fresh while the tip is within d of path past it. It is *released* (has cooled) before
  the first move m of its run with L_start(m) - L_end(b) >= d, or, if the run ends first, before the first
  move after the run. Its *window* is its own move up to (not including) that move. With d = 0 the release is
  the next move: the bead a move lays is not "before" that move, every earlier one is.
* **squeeze**: while fresh, bead b is ironed by the face of every move of its window. The face of move m is a
  flat disc of radius r = d/2 level at the tip's height, the tip q(t), z(t) linear in t in [0, 1] along the
  move; over a grid node p it stands at F_m(p) = min z(t) over the t with ``|p - q(t)| <= r`` (+inf where the
  face never covers p). ``|p - q(t)|^2 <= r^2`` is a quadratic in t, so the covered t form one interval
  [t_a, t_b] (:func:`face_floor_mm`) and z, linear, is lowest at one of its ends. On its own move the face
  irons p only once the tip has laid it: t from t_p, where the tip passes p (the projection of p onto the
  segment, as the bead's raster takes it), so a face going uphill leaves the bead's top at the tip's height,
  one going downhill lowers it by the fall over the covered length ahead. Bead b's top at p becomes
  min(raw top, max(min over its window of F_m(p), its bottom z_c - h)) (:func:`squeezed_top_mm`): the face
  cannot push a bead below its own bottom. With r = 0 nothing changes.

What the model leaves out: the squeezed plastic spreading sideways (the bead keeps its width; the over-fill
count keeps its whole plastic), temperature and time (fresh is a path length, not a cooling curve; a run that
loops back within the face's reach meets its own cooled bead), and the compliance of the bead and the printer
(a face pressing into cooled material is a collision, not a squeeze).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np


@dataclass(frozen=True)
class FreshWindows:
    """Each bead's fresh window under a face (module docstring).

    Attributes
    ----------
    radius_mm : float
        Radius r of the face (mm, >= 0; 0: a point tip, nothing is squeezed).
    window_mm : float
        Path length (XY, mm) the tip goes past a bead before it is released: the face's diameter.
    release : (m,) int64
        Index of the move before which each bead is released (into the file's moves; the number of moves
        where the bead's run ends the file).
    n_window : (m,) int64
        Moves in each bead's window, >= 1: bead b is ironed by the faces of beads b .. b + n_window[b] - 1.
    """

    radius_mm: float
    window_mm: float
    release: np.ndarray
    n_window: np.ndarray


def continues_run(move, start_mm, end_mm) -> np.ndarray:
    """(m - 1,) bool: whether bead k + 1 continues bead k's run (its move is the next one and starts where k ends).

    ``move`` (m,) int: each bead's move index, increasing; ``start_mm``, ``end_mm`` (m, 3) float, mm.
    """
    move = np.asarray(move)
    return (np.diff(move) == 1) & np.all(np.asarray(start_mm)[1:, :2] == np.asarray(end_mm)[:-1, :2], axis=1)


def fresh_windows(move, start_mm, end_mm, n_moves: int, diameter_mm: float) -> FreshWindows:
    """The release move and window of every bead under a face of ``diameter_mm`` (module docstring).

    Parameters
    ----------
    move : (m,) int
        Each bead's move index, increasing (a file's extruding moves).
    start_mm, end_mm : (m, 3) float, mm
        The beads' segments, each of XY length > 0.
    n_moves : int
        Moves in the file (the release of beads whose run ends the file).
    diameter_mm : float
        The face's diameter d (>= 0): the fresh window's length.

    >>> w = fresh_windows([0, 1, 2, 4], [[0, 0, 0], [1, 0, 0], [2, 0, 0], [5, 0, 0]],
    ...                   [[1, 0, 0], [2, 0, 0], [3, 0, 0], [6, 0, 0]], 6, 1.0)
    >>> w.release.tolist(), w.n_window.tolist()
    ([2, 3, 3, 5], [2, 2, 1, 1])
    """
    move = np.asarray(move, np.int64)
    start = np.asarray(start_mm, float)
    end = np.asarray(end_mm, float)
    m = move.size
    if m == 0:
        empty = np.zeros(0, np.int64)
        return FreshWindows(0.5 * diameter_mm, diameter_mm, empty, empty.copy())
    run_start = np.concatenate([[True], ~continues_run(move, start, end)])
    run_id = np.cumsum(run_start) - 1
    last = np.flatnonzero(np.concatenate([run_start[1:], [True]]))[run_id]  # each bead's run's last bead
    length = np.hypot(*(end[:, :2] - start[:, :2]).T)
    l_end = np.cumsum(length)  # one running sum: L_start(b + 1) is L_end(b) exactly
    l_start = np.concatenate([[0.0], l_end[:-1]])
    first = np.searchsorted(l_start, l_end + diameter_mm, side="left")  # first bead starting d past b's end
    inside = first <= last
    release = np.where(inside, move[np.minimum(first, m - 1)], move[last] + 1)
    return FreshWindows(0.5 * diameter_mm, diameter_mm, release.astype(np.int64), (release - move).astype(np.int64))


@numba.njit(cache=True)
def face_floor_mm(px, py, seg, r, t_lo):
    """F(p): the lowest height of a face of radius ``r`` over the point (px, py) while its tip runs along ``seg``
    (x0 y0 z0 x1 y1 z1, mm) from parameter ``t_lo`` to 1; +inf where it never covers the point.

    The tip covers p for the t in [0, 1] where ``|p - q(t)|^2 <= r^2``, a quadratic a t^2 - 2 b t + c <= 0;
    z is linear in t, so its minimum over that interval is at an end.
    """
    dx = seg[3] - seg[0]
    dy = seg[4] - seg[1]
    ex = px - seg[0]
    ey = py - seg[1]
    a = dx * dx + dy * dy
    b = ex * dx + ey * dy
    c = ex * ex + ey * ey - r * r
    if a == 0.0:
        lo, hi = (t_lo, 1.0) if c <= 0.0 else (1.0, 0.0)
    else:
        disc = b * b - a * c
        if disc < 0.0:
            return np.inf
        s = math.sqrt(disc)
        lo, hi = max((b - s) / a, t_lo), min((b + s) / a, 1.0)
    if lo > hi:
        return np.inf
    dz = seg[5] - seg[2]
    return seg[2] + (lo if dz >= 0.0 else hi) * dz


@numba.njit(cache=True)
def squeezed_top_mm(raw_mm, bottom_mm, px, py, face_seg, lo, hi, r, t_own):
    """A fresh bead's top at (px, py): ``raw_mm`` lowered to the faces of ``face_seg[lo:hi]`` (its window, its own
    move first, ironing from ``t_own`` where its tip laid the point), never below ``bottom_mm`` (mm)."""
    floor = np.inf
    for k in range(lo, hi):
        floor = min(floor, face_floor_mm(px, py, face_seg[k], r, t_own if k == lo else 0.0))
    if floor >= raw_mm:
        return raw_mm
    return max(floor, bottom_mm)
