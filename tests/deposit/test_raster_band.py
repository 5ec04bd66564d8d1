"""The rasteriser visits each row's band of a segment, not its bounding box: the same top surface as a brute
force over every node, for long diagonals, joints and caps."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from nozzlepath.deposit.bead import edge_drop_mm
from nozzlepath.deposit.beads import _row_span, rasterise_segments
from nozzlepath.tolerances import BEAD_EDGE_EPS_MM


def brute_force(seg, width, height, prev_dir, next_dir, spacing, shape):
    """Every node against every bead, with the kernel's per-node rule (caps, joints, level top, rounded sides)."""
    top = np.full(shape, -np.inf)
    for k in range(seg.shape[0]):
        x0, y0, z0, x1, y1, z1 = seg[k]
        dx, dy = x1 - x0, y1 - y0
        l2 = dx * dx + dy * dy
        for i in range(shape[0]):
            for j in range(shape[1]):
                px, py = j * spacing - x0, i * spacing - y0
                t = (px * dx + py * dy) / l2
                if t < 0:
                    if prev_dir[k] @ prev_dir[k] > 0 and px * prev_dir[k, 0] + py * prev_dir[k, 1] <= 0:
                        continue
                    t = 0.0
                elif t > 1:
                    if next_dir[k] @ next_dir[k] > 0 and (px - dx) * next_dir[k, 0] + (py - dy) * next_dir[k, 1] >= 0:
                        continue
                    t = 1.0
                drop = edge_drop_mm(math.hypot(px - t * dx, py - t * dy), width[k], height[k])
                if drop != np.inf:
                    top[i, j] = max(top[i, j], z0 + t * (z1 - z0) - drop)
    return top


@settings(max_examples=15, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-1.0, 7.0)] * 4, st.floats(0.05, 1.5)), min_size=1, max_size=6),
       st.booleans())
def test_band_equals_brute_force(segments, joined):
    pts = []
    for x0, y0, x1, y1, w in segments:
        if math.hypot(x1 - x0, y1 - y0) < 1e-3:
            x1 += 0.5
        pts.append((x0, y0, 0.3, x1, y1, 0.5, w))
    if joined:  # a polyline: each segment starts where the previous ended (moves without XY length lay no bead)
        for k in range(1, len(pts)):
            pts[k] = (*pts[k - 1][3:6], *pts[k][3:])
        pts = [p for p in pts if math.hypot(p[3] - p[0], p[4] - p[1]) >= 1e-3]
    a = np.array(pts)
    seg, width = np.ascontiguousarray(a[:, :6]), a[:, 6].copy()
    height = np.minimum(width, 0.2)
    d = seg[:, 3:5] - seg[:, 0:2]
    unit = d / np.linalg.norm(d, axis=1, keepdims=True)
    prev_dir, next_dir = np.zeros_like(unit), np.zeros_like(unit)
    if joined:
        prev_dir[1:], next_dir[:-1] = unit[:-1], unit[1:]
    shape, h = (21, 19), 0.3
    top = np.full(shape, -np.inf)
    owner = np.full(shape, -1, dtype=np.int64)
    rasterise_segments(seg, width, height, prev_dir, next_dir, h, top, owner, np.zeros(len(pts), bool), 0, seg,
                       np.ones(len(pts), np.int64), 0.0, np.zeros(len(pts), np.int64), np.full(shape, -1, np.int64),
                       np.full(shape, -np.inf))
    ref = brute_force(seg, width, height, prev_dir, next_dir, h, shape)
    np.testing.assert_array_equal(np.isfinite(top), np.isfinite(ref))  # the same nodes covered
    np.testing.assert_allclose(top[np.isfinite(ref)], ref[np.isfinite(ref)], rtol=0, atol=1e-6)  # rounding at a rim


def test_row_span_of_a_long_diagonal_is_its_band():
    half = 0.225 + BEAD_EDGE_EPS_MM
    lo, hi = _row_span(20.0, 40.0, 40.0, 3200.0, half)  # half way up a 45 deg segment 56 mm long
    assert abs(hi - lo - 2 * half * math.sqrt(2)) < 1e-9
    assert abs((lo + hi) / 2 - 20.0) < 1e-9
    assert _row_span(-1.0, 40.0, 40.0, 3200.0, half)[0] > _row_span(-1.0, 40.0, 40.0, 3200.0, half)[1]  # below it
