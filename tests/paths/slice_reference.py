"""Brute-force references for the slicer's tests, written independently of nozzlepath's fast code.

* :func:`collisions`: every move of a sliced part (runs and travels, in print order) sampled densely and
  checked against every grid node the nozzle's cone covers, with the material deposited before it
  (each bead a flat-topped strip w wide at the tip's height, caps left out); beads are deposited after
  their move is checked.
* :func:`plastic_thickness`: the plastic each column holds, summing every bead's cross-section (the
  rounded rectangle that holds the segment's filament: full height over the flat middle, thinner along
  the round sides).
"""

import math

import numpy as np


def _nodes_near(x0, y0, x1, y1, radius, xs, ys):
    """Index arrays (i, j) of grid nodes within ``radius`` of the segment's bounding box, and their XY."""
    j = np.flatnonzero((xs >= min(x0, x1) - radius) & (xs <= max(x0, x1) + radius))
    i = np.flatnonzero((ys >= min(y0, y1) - radius) & (ys <= max(y0, y1) + radius))
    ii, jj = np.meshgrid(i, j, indexing="ij")
    return ii.ravel(), jj.ravel()


def _project(px, py, a, b):
    """Parameter t of the foot of the perpendicular on segment a -> b (XY; NaN off its ends) and the distance."""
    d = b[:2] - a[:2]
    l2 = max(float(d @ d), 1e-300)
    t = ((px - a[0]) * d[0] + (py - a[1]) * d[1]) / l2
    dist = np.abs((px - a[0]) * d[1] - (py - a[1]) * d[0]) / math.sqrt(l2)
    return np.where((t >= 0) & (t <= 1), t, np.nan), dist


def collisions(part, zmap, half_angle_deg=40.0, cone_height_mm=2.0, *, tol_mm=0.01, clearance_mm=0.2,
               sample_mm=None):
    """Moves that come closer to earlier material than allowed: list of (kind, move index, worst penetration).

    Extruding moves and vertical travel moves may sink ``tol_mm`` into earlier material; travel
    moves with XY motion must stay ``clearance_mm`` above it. The nozzle is the default cone
    (half-angle, height; nothing above the cone's top). Material exists at grid nodes only, so a
    point tip between nodes sinks up to cot(half-angle) x its distance to the nearest node unseen.
    """
    h = zmap.spacing_mm
    xs = zmap.origin_mm[0] + h * np.arange(zmap.shape[1])
    ys = zmap.origin_mm[1] + h * np.arange(zmap.shape[0])
    deposit = np.full(zmap.shape, -np.inf)
    cot = 1.0 / math.tan(math.radians(half_angle_deg))
    reach = cone_height_mm / cot
    step = sample_mm or h / 2
    bad = []

    def check(a, b, kind, k, allowed):
        n = max(1, math.ceil(float(np.hypot(*(b[:2] - a[:2]))) / step))
        ii, jj = _nodes_near(a[0], a[1], b[0], b[1], reach, xs, ys)
        d = deposit[ii, jj]
        ok = np.isfinite(d)
        ii, jj, d = ii[ok], jj[ok], d[ok]
        if d.size == 0:
            return
        px, py = xs[jj], ys[ii]
        worst = -np.inf
        for t in np.linspace(0.0, 1.0, n + 1):
            q = a + t * (b - a)
            r = np.hypot(px - q[0], py - q[1])
            under = r <= reach
            if under.any():
                worst = max(worst, float(np.max(d[under] - (q[2] + r[under] * cot))))
        if worst > allowed:
            bad.append((kind, k, worst))

    def lay(a, b, width):
        ii, jj = _nodes_near(a[0], a[1], b[0], b[1], width / 2, xs, ys)
        t, dist = _project(xs[jj], ys[ii], a, b)
        on = np.isfinite(t) & (dist <= width / 2 + 1e-9)
        top = a[2] + t * (b[2] - a[2])
        np.maximum.at(deposit, (ii[on], jj[on]), top[on])

    for k, run in enumerate(part.runs):
        travel = np.asarray(part.travels[k])
        for p, q in zip(travel[:-1], travel[1:], strict=True):
            vertical = np.hypot(*(q[:2] - p[:2])) < 1e-12
            check(p, q, "travel", k, tol_mm if vertical else -clearance_mm)
        pts = run.points
        for p, q in zip(pts[:-1], pts[1:], strict=True):
            check(p, q, "extrude", k, tol_mm)
            lay(p, q, run.width_mm)
    return bad


def plastic_thickness(part, zmap, filament_diameter_mm=1.75):
    """(ny, nx) mm: plastic per area each node's column holds, summed over every bead.

    Each segment's filament (its E) is laid as a rounded-rectangle bead of the run's width whose
    cross-section holds that volume over the segment's 3-D length: height h from w h - (1 - pi/4) h^2 = area.
    """
    h = zmap.spacing_mm
    xs = zmap.origin_mm[0] + h * np.arange(zmap.shape[1])
    ys = zmap.origin_mm[1] + h * np.arange(zmap.shape[0])
    total = np.zeros(zmap.shape)
    loss = 1.0 - math.pi / 4.0
    for run in part.runs:
        w = run.width_mm
        volume = run.filament_mm(filament_diameter_mm) * math.pi / 4.0 * filament_diameter_mm**2
        area = volume / np.linalg.norm(np.diff(run.points, axis=0), axis=1)
        height = (w - np.sqrt(np.maximum(w * w - 4.0 * loss * area, 0.0))) / (2.0 * loss)
        for p, q, hb in zip(run.points[:-1], run.points[1:], height, strict=True):
            ii, jj = _nodes_near(p[0], p[1], q[0], q[1], w / 2, xs, ys)
            t, dist = _project(xs[jj], ys[ii], p, q)
            # The body, each joint counted once (t = 0 in, t = 1 out); round caps are left out.
            inner = np.isfinite(t) & (t < 1) & (dist <= w / 2)
            v = np.maximum(dist[inner] - (w - hb) / 2, 0.0)
            thick = 2.0 * np.sqrt(np.maximum((hb / 2) ** 2 - v * v, 0.0))
            np.add.at(total, (ii[inner], jj[inner]), thick)
    return total
