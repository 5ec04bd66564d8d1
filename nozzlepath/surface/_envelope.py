"""Exact top envelope of triangles on a grid (numba): the highest point of any triangle over each node.

Containment is decided exactly: orientation signs come from a floating-point filter (Shewchuk's bound)
and, where the filter cannot tell, from an exact sum of the determinant's products (error-free
transformations), so a node on an edge or a vertex is inside (closed triangles) whatever rounding does.
Triangles whose XY projection is a segment or a point (vertical walls) give the top of their
intersection with the node's vertical line. Work per triangle: its rows, and per row the nodes of its
span plus one on either side.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# Shewchuk's ccwerrboundA, (3 + 16 eps) eps with eps = 2^-53: |orient - exact| <= this * (|left| + |right|).
_ORIENT_BOUND = 3.3306690738754716e-16
_SPLITTER = 134217729.0  # 2^27 + 1, Dekker's split of a double into two 26-bit halves


@numba.njit(cache=True, inline="always")
def _two_sum(a, b):
    x = a + b
    bv = x - a
    av = x - bv
    return x, (a - av) + (b - bv)


@numba.njit(cache=True, inline="always")
def _two_product(a, b):
    x = a * b
    c = _SPLITTER * a
    ahi = c - (c - a)
    alo = a - ahi
    c = _SPLITTER * b
    bhi = c - (c - b)
    blo = b - bhi
    err = x - ahi * bhi
    err = err - alo * bhi
    err = err - ahi * blo
    return x, alo * blo - err


@numba.njit(cache=True, inline="always")
def _grow(e, m, b):
    """Add ``b`` to the non-overlapping expansion ``e[:m]`` (increasing magnitude) in place; new length."""
    q = b
    k = 0
    for i in range(m):
        q, h = _two_sum(q, e[i])
        if h != 0.0:
            e[k] = h
            k += 1
    if q != 0.0:
        e[k] = q
        k += 1
    return k


@numba.njit(cache=True)
def _orient_exact(ax, ay, bx, by, cx, cy):
    """Exact sign (-1, 0, 1) of ax*by - ay*bx + bx*cy - by*cx + cx*ay - cy*ax (twice the signed area abc)."""
    e = np.empty(12)
    m = 0
    for p, q, s in ((ax, by, 1.0), (ay, bx, -1.0), (bx, cy, 1.0), (by, cx, -1.0), (cx, ay, 1.0), (cy, ax, -1.0)):
        hi, lo = _two_product(p, q)
        m = _grow(e, m, s * lo)
        m = _grow(e, m, s * hi)
    if m == 0:
        return 0
    return 1 if e[m - 1] > 0.0 else -1


@numba.njit(cache=True, inline="always")
def _orient(ax, ay, bx, by, cx, cy):
    """(float value, exact sign) of the orientation of abc (> 0: counter-clockwise); the value is 0 when the sign is."""
    left = (ax - cx) * (by - cy)
    right = (ay - cy) * (bx - cx)
    det = left - right
    bound = _ORIENT_BOUND * (abs(left) + abs(right))
    if det > bound:
        return det, 1
    if det < -bound:
        return det, -1
    s = _orient_exact(ax, ay, bx, by, cx, cy)
    if s == 0 or (s > 0) != (det > 0.0):
        return 0.0, s  # a value of the wrong sign is below its own error bound
    return det, s


@numba.njit(cache=True, inline="always")
def _segment_top(t, px, py):
    """Highest z over (px, py) of triangle ``t`` whose XY projection is a segment or a point (px, py on it).

    The triangle is convex, so the top over the vertical line is the highest of its edges there; -inf if
    no edge's projection holds the point.
    """
    top = -np.inf
    for k in range(3):
        ux, uy, uz = t[k, 0], t[k, 1], t[k, 2]
        vx, vy, vz = t[(k + 1) % 3, 0], t[(k + 1) % 3, 1], t[(k + 1) % 3, 2]
        if not (min(ux, vx) <= px <= max(ux, vx) and min(uy, vy) <= py <= max(uy, vy)):
            continue
        dx, dy = vx - ux, vy - uy
        if dx == 0.0 and dy == 0.0:
            z = max(uz, vz)
        else:
            s = (px - ux) / dx if abs(dx) >= abs(dy) else (py - uy) / dy
            z = uz + min(max(s, 0.0), 1.0) * (vz - uz)
        top = max(top, z)
    return top


@numba.njit(cache=True, inline="always")
def _node_top(t, flat, sign, px, py):
    """Height of triangle ``t`` over node (px, py), or -inf where its closed XY projection misses the node."""
    if flat:
        a, b = 0, 1  # the projection is a segment or point: the node must lie on the segment of the farthest pair
        best = -1.0
        for k in range(3):
            d = abs(t[k, 0] - t[(k + 1) % 3, 0]) + abs(t[k, 1] - t[(k + 1) % 3, 1])
            if d > best:
                best, a, b = d, k, (k + 1) % 3
        if best == 0.0:
            if px != t[0, 0] or py != t[0, 1]:
                return -np.inf
        else:
            _, s = _orient(t[a, 0], t[a, 1], t[b, 0], t[b, 1], px, py)
            if s != 0:
                return -np.inf
        return _segment_top(t, px, py)
    w0, s0 = _orient(t[1, 0], t[1, 1], t[2, 0], t[2, 1], px, py)
    if s0 == -sign:
        return -np.inf
    w1, s1 = _orient(t[2, 0], t[2, 1], t[0, 0], t[0, 1], px, py)
    if s1 == -sign:
        return -np.inf
    w2, s2 = _orient(t[0, 0], t[0, 1], t[1, 0], t[1, 1], px, py)
    if s2 == -sign:
        return -np.inf
    w0, w1, w2 = w0 * sign, w1 * sign, w2 * sign  # barycentric weights, each >= 0, not all 0
    return (w0 * t[0, 2] + w1 * t[1, 2] + w2 * t[2, 2]) / (w0 + w1 + w2)


@numba.njit(cache=True, inline="always")
def _row_span(t, y):
    """[x_lo, x_hi] of the XY projection of ``t`` on the line at height y (float; rounding covered by the caller)."""
    lo, hi = np.inf, -np.inf
    for k in range(3):
        ax, ay = t[k, 0], t[k, 1]
        bx, by = t[(k + 1) % 3, 0], t[(k + 1) % 3, 1]
        if ay == by:
            if ay == y:
                lo, hi = min(lo, ax, bx), max(hi, ax, bx)
            continue
        if min(ay, by) <= y <= max(ay, by):
            x = ax + (y - ay) * (bx - ax) / (by - ay)
            lo, hi = min(lo, x), max(hi, x)
    return lo, hi


@numba.njit(cache=True)
def _index_range(lo, hi, start, h, n):
    """Node indices j with start + j*h possibly in [lo, hi], one extra either side (clipped to 0 .. n-1)."""
    j0 = max(int(math.floor((lo - start) / h)) - 1, 0)
    j1 = min(int(math.floor((hi - start) / h)) + 1, n - 1)
    return j0, j1


@numba.njit(cache=True)
def top_envelope_kernel(tris, xs, ys, h):
    """Highest z of the triangles over every node; -inf where none covers it.

    Parameters
    ----------
    tris : (n, 3, 3) float64, mm
        Triangle vertices (x, y, z), finite.
    xs, ys : (nx,), (ny,) float64, mm
        Node coordinates, increasing, xs[j] ~ xs[0] + j*h (the exact values are used for containment).
    h : float
        Spacing (mm), for the index ranges only.

    Returns
    -------
    (ny, nx) float64, mm
    """
    ny, nx = ys.shape[0], xs.shape[0]
    out = np.full((ny, nx), -np.inf)
    for k in range(tris.shape[0]):
        t = tris[k]
        _, sign = _orient(t[0, 0], t[0, 1], t[1, 0], t[1, 1], t[2, 0], t[2, 1])
        flat = sign == 0
        ymin = min(t[0, 1], t[1, 1], t[2, 1])
        ymax = max(t[0, 1], t[1, 1], t[2, 1])
        xmin = min(t[0, 0], t[1, 0], t[2, 0])
        xmax = max(t[0, 0], t[1, 0], t[2, 0])
        i0, i1 = _index_range(ymin, ymax, ys[0], h, ny)
        for i in range(i0, i1 + 1):
            y = ys[i]
            if y < ymin or y > ymax:
                continue
            lo, hi = _row_span(t, y)
            pad = 1e-9 * (abs(lo) + abs(hi) + h)  # any float error of the span, far below a node
            j0, j1 = _index_range(max(lo - pad, xmin), min(hi + pad, xmax), xs[0], h, nx)
            for j in range(j0, j1 + 1):
                x = xs[j]
                if x < xmin or x > xmax:
                    continue
                z = _node_top(t, flat, sign, x, y)
                if z > out[i, j]:
                    out[i, j] = z
    return out
