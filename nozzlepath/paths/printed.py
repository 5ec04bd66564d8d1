"""The material a plan lays above the design: beads printed where the NL-surface stands above the surface.

Where the nozzle reaches the design the bead's top is the design (within tol). Where it cannot (beside
a post, around a steep dome with ``allow_unprintable``) the tip rides the NL-surface, millimetres above
the design, and the bead stands there: a travel that clears only the design's C-space would pass
through it. :func:`printed_surface` is the design raised by those beads (their top at the tip's height,
out to half the path width plus a grid spacing, a superset of the bead), so the C-space of that surface
is one a travel must clear as well; the beads of every run are in it, those printed before a travel
among them.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from ..cspace.nlsurface import NLSurface, nl_surface
from ..surface.zmap import ZMap
from .sampling import segment_samples


def printed_surface(nls: NLSurface, runs, width_mm: float, above_mm: float) -> NLSurface | None:
    """NL-surface of the design raised by the beads whose tip stands over ``above_mm`` above it; None if none does.

    Parameters
    ----------
    nls : NLSurface
        The design's NL-surface (its Z-map and nozzle are used).
    runs : sequence of (n, 3) float arrays, mm
        The extruding runs' NL-points.
    width_mm : float
        Path width w: a bead covers w / 2 either side of its line.
    above_mm : float
        A tip this far above the design (the reach tolerance) lays its bead on the design, not above it.
    """
    zm = nls.zmap
    h = zm.spacing_mm
    ny, nx = zm.shape
    top = np.full(zm.shape, -np.inf)
    lines = [(np.asarray(r, dtype=np.float64)[:-1], np.asarray(r, dtype=np.float64)[1:]) for r in runs]
    if lines:
        a, b = np.concatenate([a for a, _ in lines]), np.concatenate([b for _, b in lines])
        p, line, _, n = segment_samples(a, b, 0.5 * h)
        dz = np.abs(b[line, 2] - a[line, 2]) / n[line]  # the most the line's Z changes within a step
        over = p[:, 2] > np.nan_to_num(nls.design_at(p[:, 0], p[:, 1]), nan=np.inf) + above_mm
        j = np.clip(np.rint((p[over, 0] - zm.origin_mm[0]) / h).astype(np.int64), 0, nx - 1)
        i = np.clip(np.rint((p[over, 1] - zm.origin_mm[1]) / h).astype(np.int64), 0, ny - 1)
        np.maximum.at(top, (i, j), p[over, 2] + dz[over])  # the line's highest point within a step
    if not np.isfinite(top).any():
        return None
    # A node within w/2 of a line is within w/2 + h/4 of a sample, whose nearest node is within h/sqrt(2) of it.
    r = (0.5 * width_mm + 0.25 * h) / h + 2**-0.5
    k = int(np.ceil(r))
    di, dj = np.mgrid[-k:k + 1, -k:k + 1]
    beads = ndimage.maximum_filter(top, footprint=di * di + dj * dj <= r * r, mode="constant", cval=-np.inf)
    raised = np.where(np.isfinite(beads), np.fmax(zm.z, beads), zm.z)
    return nl_surface(ZMap(raised, h, zm.origin_mm), nls.nozzle)
