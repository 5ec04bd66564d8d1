"""What a head with a flat tip face can leave on the design: the C-space eroded by the face.

A level tip face of radius r cannot touch a slope at its centre: standing on the C-space N(q) (the lowest
tip height at q that no part of the head, face included, enters the design) it rests on its uphill edge, its
bottom at N(q) over the whole disc ``|p - q| <= r``. The bead it lays is squeezed under that bottom, so the
lowest top any pass of the face can leave at a node p is the lowest face bottom over p,

    L(p) = min over ``|q - p| <= r`` of N(q)        (a grey erosion of N by the face's disc),

and L >= S everywhere (every face position over p stands at or above S(p)). The gap L - S is what ``check``
judges a top by (``check_printability``): within tol, the face leaves the design there. L is reached by a
pass that leaves p with the face's trailing edge: moving *downhill* along the fall line, the face's last
position over p is its lowest, so a descending run leaves L. An ascending run leaves L + tan(slope) r instead
(its last face over p stands higher); the fall-line planner descends where the head has a face.

For a point tip (r = 0) L = N: today's gap field, unchanged. Closed forms (tests): on a plane S = s x the face
C-space is N(q) = S(q) + s r and L = S exactly; on a dome (concave: every superlevel set convex) L = S wherever
the face alone limits N; in a valley narrower than the face L - S > 0.

What it leaves out: the bead's own shape under the face (the simulator's squeeze model), the rim's sampling
(:mod:`nozzlepath.cspace.face`: 64 points, and the bilinear N between nodes), and which way a real pass runs: L is
the best any pass can do.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .face import disc_extreme

if TYPE_CHECKING:
    from .nlsurface import NLSurface


def face_footprint(radius_mm: float, spacing_mm: float) -> np.ndarray:
    """(2k+1, 2k+1) bool: the grid offsets within ``radius_mm`` of a node (the face's disc), k = floor(r / h).

    >>> face_footprint(0.0, 0.1).astype(int).tolist()
    [[1]]
    >>> face_footprint(0.1, 0.1).astype(int).tolist()
    [[0, 1, 0], [1, 1, 1], [0, 1, 0]]
    """
    k = int(math.floor(radius_mm / spacing_mm + 1e-9))
    d = np.arange(-k, k + 1) * spacing_mm
    return d[:, None] ** 2 + d[None, :] ** 2 <= radius_mm * radius_mm * (1 + 1e-9)


def left_surface(nls: NLSurface) -> np.ndarray:
    """L (module docstring): (ny, nx) mm, the lowest face bottom over each node; NaN where N has no value near.

    The face stands at the grid's nodes within r and on its rim between them
    (:func:`nozzlepath.cspace.face.disc_extreme` of the bilinear N), and may stand beyond the grid's border (over
    the part's edge there): the ring of nodes
    within r outside the grid takes the exact C-space (``NLSurface.exact_at``). Positions without a C-space value
    (no sample in reach) are no face position (+inf in the erosion). L is never below S. For a point tip L is
    ``nls.z_nl`` itself.
    """
    zm = nls.zmap
    r = nls.nozzle.tip_radius_mm
    if r == 0:
        return nls.z_nl
    foot = face_footprint(r, zm.spacing_mm)
    k = foot.shape[0] // 2
    low = np.where(np.isnan(nls.z_nl), np.inf, nls.z_nl)
    if k:
        ny, nx = nls.z_nl.shape
        n = np.full((ny + 2 * k, nx + 2 * k), np.nan)
        n[k:-k, k:-k] = nls.z_nl
        ring = np.ones(n.shape, bool)
        ring[k:-k, k:-k] = False
        ri, rj = np.nonzero(ring)
        n[ri, rj] = nls.exact_at(zm.origin_mm[0] + (rj - k) * zm.spacing_mm,
                                 zm.origin_mm[1] + (ri - k) * zm.spacing_mm)
        from scipy import ndimage  # here: `nozzlepath check --help` loads no scipy

        low = ndimage.grey_erosion(np.where(np.isnan(n), np.inf, n), footprint=foot, mode="constant",
                                   cval=np.inf)[k:-k, k:-k]
    # and the positions on its rim between the grid's nodes, on the bilinear N there (cspace.face); the bilinear N
    # can dip under the design by its interpolation error, and no face stands under S(p) over p
    low = np.fmin(low, disc_extreme(nls.z_nl, zm.spacing_mm, r, "min"))
    low = np.where(zm.mask, np.fmax(low, zm.z), low)
    return np.where(np.isinf(low), np.nan, low)


def reach_gap(nls: NLSurface) -> np.ndarray:
    """L - S (mm) on the part's nodes, NaN off them: how far above the design the head leaves its top."""
    return np.where(nls.zmap.mask, left_surface(nls) - nls.zmap.z, np.nan)


def face_position(nls: NLSurface, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For nodes (rows, cols): the grid node q of the face's disc around each where N is lowest (the face
    position that leaves L there, among those on the grid; ties to the first offset in row-major order). Two
    (m,) int arrays, the nodes themselves for a point tip."""
    foot = face_footprint(nls.nozzle.tip_radius_mm, nls.zmap.spacing_mm)
    k = foot.shape[0] // 2
    di, dj = (a.ravel() - k for a in np.nonzero(foot))
    ny, nx = nls.z_nl.shape
    qi = np.asarray(rows)[:, None] + di[None, :]
    qj = np.asarray(cols)[:, None] + dj[None, :]
    inside = (qi >= 0) & (qi < ny) & (qj >= 0) & (qj < nx)
    n = np.where(inside, nls.z_nl[np.clip(qi, 0, ny - 1), np.clip(qj, 0, nx - 1)], np.inf)
    best = np.argmin(np.where(np.isnan(n), np.inf, n), axis=1)
    pick = np.arange(len(best))
    return qi[pick, best], qj[pick, best]
