"""Points along straight segments at most a given XY distance apart (vectorised over many segments)."""

from __future__ import annotations

import numpy as np


def segment_samples(a: np.ndarray, b: np.ndarray, step_mm: float, t0=0.0, t1=1.0):
    """Points at most ``step_mm`` apart in XY over the spans [t0, t1] of the segments a -> b ((m, 3) each, mm).

    Each span gets n = ceil(XY length of the span / step) >= 1 steps and its n + 1 points, both ends included.
    Returns the points (k, 3), the segment of each (k,), its parameter t on that segment (k,) and every
    segment's n (m,).
    """
    t0, t1 = np.broadcast_to(t0, len(a)), np.broadcast_to(t1, len(a))
    n = np.maximum(1, np.ceil(np.hypot(*(b[:, :2] - a[:, :2]).T) * (t1 - t0) / step_mm)).astype(np.int64)
    seg = np.repeat(np.arange(len(n)), n + 1)
    f = (np.arange(seg.size) - np.repeat(np.cumsum(n + 1) - (n + 1), n + 1)) / n[seg]
    t = t0[seg] + f * (t1 - t0)[seg]
    return a[seg] + t[:, None] * (b[seg] - a[seg]), seg, t, n
