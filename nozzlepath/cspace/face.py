"""A flat tip face on the design between its samples: the extremes of a bilinear grid over a disc.

A level face of radius r resting on the design S stands at the highest point of S under its disc. The
exact C-space of the samples (:mod:`nozzlepath.cspace.pyramid`) takes the highest *sample* under the disc:
as the face moves, samples enter and leave its rim one at a time, so on a slope s that C-space ripples by
up to about s h along any path (h the grid spacing: 0.14 mm on a 34 degree slope at h = 0.2 mm), far over a
top's tolerance, and a path riding it is broken into pieces of a bead's length. The design between samples is
their bilinear interpolant (:func:`nozzlepath.cspace.nlsurface.bilinear`), and on it the face rests smoothly:
on a plane at S(q) + s r exactly.

A bilinear patch a + b x + c y + d x y is harmonic, so its extremes over the disc's part in a cell lie on that
part's boundary: on the cell's edges, where it is linear (the extremes are at the samples inside the disc or
where the rim crosses an edge), or on the rim. So over the disc

    max S = max(samples within r, max over the rim of the bilinear S)

and likewise the minimum. :func:`disc_extreme` takes the rim at :data:`RIM_SAMPLES` even angles and at every
angle where it crosses a grid line (the same for every node: the grid is the same seen from each), so between
two samples the rim stays in one cell, where the bilinear along it is smooth; a sample then misses an extreme
between two of them by at most (s r + 2 t r^2) (pi / RIM_SAMPLES)^2 / 2, s the steepest slope and t the largest
twist (the x y coefficient) of a cell (4e-4 mm for s = 1, t = 0, r = 0.5 mm). Cells with a corner off the part
have no bilinear value: the rim over them counts no point (the samples still do).
"""

from __future__ import annotations

import math

import numpy as np

#: Angles at which a face's rim is sampled (module docstring).
RIM_SAMPLES = 64


def rim_angles(radius_mm: float, spacing_mm: float) -> np.ndarray:
    """The angles (radians, sorted, in [0, 2 pi)) at which :func:`disc_extreme` samples a rim of ``radius_mm``:
    :data:`RIM_SAMPLES` even ones and those where the rim around a node crosses a grid line."""
    even = 2.0 * math.pi * np.arange(RIM_SAMPLES) / RIM_SAMPLES
    m = np.arange(-math.floor(radius_mm / spacing_mm), math.floor(radius_mm / spacing_mm) + 1) * spacing_mm
    c = np.arccos(np.clip(m / radius_mm, -1.0, 1.0))  # x = m h: cos(theta) = m h / r
    s = np.arcsin(np.clip(m / radius_mm, -1.0, 1.0))  # y = m h
    cross = np.concatenate((c, -c, s, math.pi - s)) % (2.0 * math.pi)
    return np.unique(np.round(np.concatenate((even, cross)), 12))


def disc_extreme(grid: np.ndarray, spacing_mm: float, radius_mm: float, mode: str) -> np.ndarray:
    """Max (``mode="max"``) or min (``"min"``) of ``grid``'s bilinear interpolant over the disc of ``radius_mm``
    around each node, (ny, nx) like ``grid`` (mm).

    ``grid`` may hold NaN (no value: no sample counts there, no rim point over a cell with a NaN corner) and
    +-inf. Nodes whose disc holds no value get -inf (max) or +inf (min). A radius under half a grid spacing
    still samples its rim, so a thin face is followed as smoothly as a wide one.
    """
    from scipy import ndimage  # here: `nozzlepath check --help` loads no scipy

    if mode not in ("max", "min"):
        raise ValueError(f"mode must be 'max' or 'min', got {mode!r}")
    g = np.asarray(grid, dtype=np.float64)
    worst = -np.inf if mode == "max" else np.inf
    better = np.fmax if mode == "max" else np.fmin
    filled = np.where(np.isnan(g), worst, g)
    k = int(math.floor(radius_mm / spacing_mm + 1e-9))
    d = np.arange(-k, k + 1) * spacing_mm
    foot = d[:, None] ** 2 + d[None, :] ** 2 <= radius_mm * radius_mm * (1 + 1e-9)
    op = ndimage.grey_dilation if mode == "max" else ndimage.grey_erosion
    out = op(filled, footprint=foot, mode="constant", cval=worst)
    pad = k + 2
    p = np.full((g.shape[0] + 2 * pad, g.shape[1] + 2 * pad), np.nan)
    p[pad:-pad, pad:-pad] = g
    ny, nx = g.shape
    fin = np.isfinite(p)
    cell = np.zeros(p.shape, bool)  # cell (i, j): its four corners (i..i+1, j..j+1) hold values
    cell[:-1, :-1] = fin[:-1, :-1] & fin[1:, :-1] & fin[:-1, 1:] & fin[1:, 1:]
    for theta in rim_angles(radius_mm, spacing_mm):
        # offsets in cells, rounded so that a rim point on a grid line takes only that line's values
        di = round(radius_mm * math.sin(theta) / spacing_mm, 9)
        dj = round(radius_mm * math.cos(theta) / spacing_mm, 9)
        i0, j0 = math.floor(di), math.floor(dj)
        fi, fj = di - i0, dj - j0
        rows = []
        for ii in ((i0,) if fi == 0 else (i0, i0 + 1)):
            a = p[pad + ii:pad + ii + ny, pad + j0:pad + j0 + nx]
            b = p[pad + ii:pad + ii + ny, pad + j0 + 1:pad + j0 + 1 + nx]
            rows.append(a if fj == 0 else (1 - fj) * a + fj * b)
        v = rows[0] if fi == 0 else (1 - fi) * rows[0] + fi * rows[1]
        # a point on a grid line lies in the cells either side of it: it counts where one of them is whole
        whole = np.zeros((ny, nx), bool)
        for ci in ((i0,) if fi > 0 else (i0 - 1, i0)):
            for cj in ((j0,) if fj > 0 else (j0 - 1, j0)):
                whole |= cell[pad + ci:pad + ci + ny, pad + cj:pad + cj + nx]
        v = np.where(whole, v, np.nan)
        out = better(out, v)  # NaN (a corner off the part) loses to any value
    return out
