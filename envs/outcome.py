"""The printed outcome of a top, accounted bead by bead: the simulator's surface error and the motion model's time.

:class:`PrintedTop` lays beads one at a time with the simulator's own deposit kernel
(:func:`nozzlepath.deposit.beads.rasterise_segments`: the bead's top follows the tip, level across its width,
round at its sides, a run's joints trimmed as the simulator trims them) and keeps the sum of (H - S)^2 over the
covered interior nodes (:func:`nozzlepath.sim.simulate.interior_mask`), so the interior RMS the simulator would
report for the beads laid so far is known after every bead. With a point tip (no face squeezes a fresh bead) the
height H at a node is the highest bead top over it, whatever the order the beads are laid in, so this RMS is the
simulator's for the same beads written as G-code in any order: :meth:`PrintedTop.lay` takes the tips' heights as
the writer writes them (:func:`written_z_mm`, rounded up to the G-code's 0.001 mm), and the planner's XY lie on
the G-code's lattice already; the file's E, written to 5 decimals, varies its beads' heights by about
0.2 %, which moves the RMS by about 0.03 %. A bead can be taken
back (:meth:`PrintedTop.undo`): a run that ends shorter than a bead width is not printed.

:func:`run_time_s` is the motion model's time (:func:`nozzlepath.gcode.motion.estimate_moves`, Klipper's
planner) of one run of NL-points printed from standstill to standstill.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from nozzlepath.deposit.beads import rasterise_segments
from nozzlepath.gcode.motion import estimate_moves
from nozzlepath.gcode.printer import MotionLimits
from nozzlepath.gcode.read import Moves
from nozzlepath.gcode.write import XYZ_DECIMALS
from nozzlepath.sim.defaults import INTERIOR_MARGIN_MM
from nozzlepath.sim.simulate import interior_mask
from nozzlepath.surface.zmap import ZMap
from nozzlepath.tolerances import ZROUND_SLACK

_NO_DIR = np.zeros((1, 2))
_EMPTY = np.zeros((0, 6))
# no face (radius 0): no bead rests on a bed, so the kernel reads none of these
_NO_RUN, _NO_RUN_OF, _NO_UNDER = np.zeros(1, np.int64), np.full((1, 1), -1, np.int64), np.full((1, 1), -np.inf)


def written_z_mm(z_mm):
    """Tip heights as ``nozzlepath.gcode.write`` writes them: rounded up to the G-code's 0.001 mm (a slack of
    ``ZROUND_SLACK`` thousandths keeps values already on it), mm."""
    scale = 10**XYZ_DECIMALS
    return np.ceil(np.asarray(z_mm, float) * scale - ZROUND_SLACK) / scale


@numba.njit(cache=True)
def _window_sse(top, interior, z, i0, i1, j0, j1):
    """(sum of (top - z)^2, count) over the covered interior nodes of rows i0..i1-1, columns j0..j1-1."""
    sse = 0.0
    n = 0
    for i in range(i0, i1):
        for j in range(j0, j1):
            if interior[i, j] and top[i, j] > -np.inf:
                e = top[i, j] - z[i, j]
                sse += e * e
                n += 1
    return sse, n


class PrintedTop:
    """The surface H that the beads laid so far leave on a design's grid, and its interior error.

    Parameters
    ----------
    zmap : ZMap
        The design surface S (its grid is H's).
    width_mm, height_mm : float, mm
        Every bead's width and height.
    margin_mm : float, mm
        The interior's margin (the simulator's ``interior_margin_mm``).
    """

    def __init__(self, zmap: ZMap, width_mm: float, height_mm: float, margin_mm: float = INTERIOR_MARGIN_MM):
        self.zmap = zmap
        self.width = np.array([float(width_mm)])
        self.height = np.array([float(height_mm)])
        self.top = np.full(zmap.shape, -np.inf)
        self.owner = np.full(zmap.shape, -1, dtype=np.int64)
        self.interior = interior_mask(zmap.mask, zmap.spacing_mm, margin_mm)
        self.z = np.where(zmap.mask, zmap.z, 0.0)
        self.sse_mm2 = 0.0
        self.covered = 0
        self.laid = 0
        self._half = 0.5 * float(width_mm) + zmap.spacing_mm
        self._touched = np.zeros(1, np.bool_)
        self._n_window = np.zeros(1, np.int64)

    @property
    def rms_mm(self) -> float:
        """Interior RMS of H - S over the covered nodes, mm (0 before any bead covers one)."""
        return math.sqrt(self.sse_mm2 / self.covered) if self.covered else 0.0

    def _window(self, p0, p1) -> tuple[slice, slice]:
        h = self.zmap.spacing_mm
        ny, nx = self.top.shape
        lo = (np.minimum(p0[:2], p1[:2]) - self._half) / h
        hi = (np.maximum(p0[:2], p1[:2]) + self._half) / h
        return (slice(max(int(lo[1]), 0), min(int(hi[1]) + 2, ny)), slice(max(int(lo[0]), 0), min(int(hi[0]) + 2, nx)))

    def _account(self, win, sign: int) -> None:
        """Add (sign 1) or remove (sign -1) the window's covered interior nodes from the error sums."""
        sse, n = _window_sse(self.top, self.interior, self.z, win[0].start, win[0].stop, win[1].start, win[1].stop)
        self.sse_mm2 += sign * sse
        self.covered += sign * n

    def lay(self, p0_mm, p1_mm, prev_dir=None, next_dir=None) -> tuple:
        """Lay the bead p0 -> p1 ((3,) mm, grid frame: node (0, 0) at x = y = 0; z the tip's height).

        The heights are rounded up as written (:func:`written_z_mm`). ``prev_dir``, ``next_dir``: unit XY
        directions of the bead it continues / that continues it in the same run (None: a free end). Returns an
        undo record for :meth:`undo`.
        """
        p0, p1 = np.asarray(p0_mm, float), np.asarray(p1_mm, float)
        win = self._window(p0, p1)
        saved = (win, self.top[win].copy(), self.owner[win].copy())
        self._account(win, -1)
        seg = np.concatenate((p0, p1))[None, :]
        seg[0, 2::3] = written_z_mm(seg[0, 2::3])
        prev = _NO_DIR if prev_dir is None else np.asarray(prev_dir, float).reshape(1, 2)
        nxt = _NO_DIR if next_dir is None else np.asarray(next_dir, float).reshape(1, 2)
        rasterise_segments(seg, self.width, self.height, prev, nxt, self.zmap.spacing_mm, self.top, self.owner,
                           self._touched, self.laid, _EMPTY, self._n_window, 0.0, _NO_RUN, _NO_RUN_OF, _NO_UNDER)
        self._account(win, 1)
        self.laid += 1
        return saved

    def undo(self, record) -> None:
        """Take back the bead whose :meth:`lay` returned ``record`` (the last ones first)."""
        win, top, owner = record
        self._account(win, -1)
        self.top[win], self.owner[win] = top, owner
        self._account(win, 1)
        self.laid -= 1

    def height_mm(self) -> np.ndarray:
        """(ny, nx) H, NaN where no bead reaches (as the simulator reports it)."""
        return np.where(self.owner >= 0, self.top, np.nan)


def run_time_s(points_mm: np.ndarray, feed_mm_min: float, filament_per_mm: float, limits: MotionLimits) -> float:
    """Time (s) the motion model gives one run through ``points_mm`` ((n, 3) mm, n >= 2) at ``feed_mm_min``,
    extruding ``filament_per_mm`` mm of filament per mm of path, from standstill to standstill."""
    p = np.asarray(points_mm, float)
    n = p.shape[0] - 1
    e = filament_per_mm * np.linalg.norm(np.diff(p, axis=0), axis=1)
    moves = Moves(start_mm=p[:-1], end_mm=p[1:], e_mm=e, deposit_mm=e, feed_mm_min=np.full(n, float(feed_mm_min)),
                  line=np.arange(1, n + 1), width_mm=np.full(n, np.nan), feature=np.full(n, -1, np.int16))
    return float(estimate_moves(moves, limits).sum())
