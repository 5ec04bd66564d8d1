"""Collision-free travel between extruding runs: lift, move straight at a safe height, descend.

The NL-surface is the C-space of the whole nozzle (cone, shoulder, block): above it the nozzle
touches nothing. A vertical move up from an NL-point stays above it; the straight XY move is
made at the exact supremum of the C-space along it (``NLSurface.max_along``, true across posts
and the block's footprint) plus the clearance; then it descends vertically.
"""

from __future__ import annotations

import numpy as np

from ..cspace.nlsurface import NLSurface


def safe_height_mm(nls: NLSurface, a_mm, b_mm, clearance_mm: float) -> float:
    """Height (mm) at which the straight XY move a -> b clears the C-space (and both ends) by ``clearance_mm``."""
    top = nls.max_along(float(a_mm[0]), float(a_mm[1]), float(b_mm[0]), float(b_mm[1]))
    return float(np.nanmax([top, a_mm[2], b_mm[2]])) + clearance_mm


def travel_between(nls: NLSurface, a_mm, b_mm, clearance_mm: float) -> np.ndarray:
    """(4, 3) polyline (mm): a, above a, above b, b at the safe height of :func:`safe_height_mm`."""
    z = safe_height_mm(nls, a_mm, b_mm, clearance_mm)
    return np.array([a_mm, (a_mm[0], a_mm[1], z), (b_mm[0], b_mm[1], z), b_mm], dtype=np.float64)


def approach(first_mm, safe_z_mm: float) -> np.ndarray:
    """(2, 3): from the safe height above the first NL-point down to it."""
    return np.array([(first_mm[0], first_mm[1], safe_z_mm), first_mm], dtype=np.float64)


def lift_off(last_mm, safe_z_mm: float) -> np.ndarray:
    """(2, 3): from the last NL-point up to the safe height."""
    return np.array([last_mm, (last_mm[0], last_mm[1], safe_z_mm)], dtype=np.float64)
