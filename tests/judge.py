"""An independent judge of written G-code: a brute-force C-space and every move sampled at h/2.

Shares nothing with nozzlepath's fast code: its own nozzle envelope (cone, shoulder, block), its
own G0/G1 reader (the subset nozzlepath writes: absolute XYZ, absolute or relative E), and a
brute-force maximum over the Z-map's nodes. Also the surfaces with jumps the tests plan on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Footprints are closed; a point this close to a rim (mm) counts as on it.
RIM_SLACK_MM = 1e-7


@dataclass(frozen=True)
class Verdict:
    """Worst penetrations (mm, > 0 = below the C-space) of the written moves, and where."""

    travel_mm: float
    extrude_mm: float
    travel_at: tuple
    extrude_at: tuple
    n_travel_over: int
    n_extrude_over: int


def _envelope(nozzle, dx, dy):
    """T (mm) of the nozzle's lower envelope at horizontal offsets (mm) from the tip; inf where no nozzle."""
    rt = nozzle.tip_diameter_mm / 2
    cot = 1 / math.tan(math.radians(nozzle.half_angle_deg))
    rc = rt + nozzle.cone_height_mm / cot
    rr = max(rc, (nozzle.body_diameter_mm or 0.0) / 2)
    r = np.hypot(dx, dy)
    t = np.where(r <= rt, 0.0, np.minimum((r - rt) * cot, nozzle.cone_height_mm))
    t = np.where(r <= rr + RIM_SLACK_MM, t, np.inf)
    if nozzle.block_size_mm is not None:
        (w, d), (ox, oy) = nozzle.block_size_mm, nozzle.block_offset_mm
        s = RIM_SLACK_MM
        inb = (np.abs(dx - ox) <= w / 2 + s) & (np.abs(dy - oy) <= d / 2 + s)
        t = np.where(inb, np.minimum(t, nozzle.block_height_mm), t)
    return t


def cspace(z, h, origin, nozzle, x, y, chunk=64):
    """max over material nodes p of S(p) - T(p - q) at points q = (x, y) mm; -inf where nothing is in reach."""
    ii, jj = np.nonzero(np.isfinite(z))
    px, py, s = origin[0] + jj * h, origin[1] + ii * h, z[ii, jj]
    x, y = np.ravel(x), np.ravel(y)
    out = np.full(x.size, -np.inf)
    for k in range(0, x.size, chunk):
        dx = px[None, :] - x[k:k + chunk, None]
        dy = py[None, :] - y[k:k + chunk, None]
        out[k:k + chunk] = (s[None, :] - _envelope(nozzle, dx, dy)).max(axis=1, initial=-np.inf)
    return out


def read_moves(text, shift=(0.0, 0.0)):
    """(start (n, 3), end (n, 3), extruding (n,)) of every G0/G1 move, ``shift`` (mm) subtracted from XY."""
    pos, e, rel_e = [math.nan] * 3, 0.0, False
    starts, ends, ext = [], [], []
    for raw in text.splitlines():
        line = raw.split(";")[0].strip()
        if line.startswith("M83"):
            rel_e = True
        if line.startswith("G92"):
            e = 0.0
            continue
        if not line.startswith(("G0 ", "G1 ")):
            continue
        words = {w[0]: float(w[1:]) for w in line.split()[1:]}
        new = [words.get(a, pos[k]) for k, a in enumerate("XYZ")]
        de = 0.0
        if "E" in words:
            de = words["E"] if rel_e else words["E"] - e
            e = e + words["E"] if rel_e else words["E"]
        moved = new != pos
        if moved and not any(map(math.isnan, pos)):
            starts.append(pos)
            ends.append(new)
            ext.append(de > 0)
        pos = new
    start = np.array(starts, float).reshape(-1, 3)
    end = np.array(ends, float).reshape(-1, 3)
    for a in (start, end):
        a[:, 0] -= shift[0]
        a[:, 1] -= shift[1]
    return start, end, np.array(ext, bool)


def _sampled(start, end, h):
    """(move index (k,), points (k, 3)): every move sampled at most h/2 apart, both ends included."""
    d = end - start
    n = np.maximum(1, np.ceil(np.hypot(d[:, 0], d[:, 1]) / (h / 2))).astype(int)
    move = np.repeat(np.arange(len(n)), n + 1)
    t = np.concatenate([np.linspace(0, 1, k + 1) for k in n]) if len(n) else np.zeros(0)
    return move, start[move] + t[:, None] * d[move]


def judge(text, z, h, nozzle, tol_mm, *, origin=(0.0, 0.0), offset=(0.0, 0.0)) -> Verdict:
    """Penetration of every written move into the C-space, sampled at most h/2 apart (ends included).

    A travel may not enter the C-space (1e-6 mm slack for float arithmetic); an extruding move
    may dip below it by ``tol_mm``. ``offset`` is the G-code XY of design point (0, 0).
    """
    start, end, ext = read_moves(text, (offset[0] - origin[0], offset[1] - origin[1]))
    move, p = _sampled(start, end, h)
    pen = cspace(z, h, origin, nozzle, p[:, 0], p[:, 1]) - p[:, 2]
    worst = {}
    for name, sel, limit in (("travel", ~ext[move], 1e-6), ("extrude", ext[move], tol_mm + 1e-6)):
        if sel.any():
            k = np.flatnonzero(sel)[np.argmax(pen[sel])]
            over = np.unique(move[sel & (pen > limit)]).size
            worst[name] = (float(pen[k]), tuple(float(c) for c in p[k]), over)
        else:
            worst[name] = (-math.inf, (), 0)
    return Verdict(worst["travel"][0], worst["extrude"][0], worst["travel"][1], worst["extrude"][1],
                   worst["travel"][2], worst["extrude"][2])


def bead_surface(z, h, origin, text, width_mm, above_mm, *, offset=(0.0, 0.0)):
    """The design raised by the beads the written file lays above it: (ny, nx) mm.

    A bead covers the nodes within w/2 of its extruding move, its top at the tip's height at the
    move's nearest point; it counts where the tip stands more than ``above_mm`` above the design
    under the tip (nearest node), as the issue's model has it (beads laid at the NL-surface's height
    where it stands above the design).
    """
    start, end, ext = read_moves(text, (offset[0] - origin[0], offset[1] - origin[1]))
    ny, nx = z.shape
    py, px = np.mgrid[0:ny, 0:nx] * h
    px, py = px + origin[0], py + origin[1]
    raised = z.copy()
    for a, b in zip(start[ext], end[ext], strict=True):
        d = b - a
        ll = d[0] ** 2 + d[1] ** 2
        t = np.clip(((px - a[0]) * d[0] + (py - a[1]) * d[1]) / ll, 0, 1) if ll > 0 else np.zeros_like(px)
        cx, cy, tip = a[0] + t * d[0], a[1] + t * d[1], a[2] + t * d[2]
        ci = np.clip(np.rint((cy - origin[1]) / h).astype(int), 0, ny - 1)
        cj = np.clip(np.rint((cx - origin[0]) / h).astype(int), 0, nx - 1)
        under = np.where(np.isfinite(z[ci, cj]), z[ci, cj], np.inf)
        on = (np.hypot(px - cx, py - cy) <= width_mm / 2) & (tip > under + above_mm)
        raised = np.where(on, np.fmax(raised, tip), raised)
    return raised


def travel_over(text, surface, h, nozzle, *, origin=(0.0, 0.0), offset=(0.0, 0.0)) -> float:
    """Worst penetration (mm) of the written moves that travel sideways into the C-space of ``surface``."""
    start, end, ext = read_moves(text, (offset[0] - origin[0], offset[1] - origin[1]))
    side = ~ext & (np.hypot(*(end[:, :2] - start[:, :2]).T) > 0)
    _, p = _sampled(start[side], end[side], h)
    pen = cspace(surface, h, origin, nozzle, p[:, 0], p[:, 1]) - p[:, 2]
    return float(pen.max(initial=-np.inf))


# Surfaces with jumps of the C-space (row = y, column = x, h mm apart, plate at z = 0).

def _grid(size_mm, h):
    n = int(round(size_mm / h)) + 1
    y, x = np.mgrid[0:n, 0:n] * h
    return x, y


def post_on_plate(size_mm=12.0, h=0.2, radius_mm=0.6, height_mm=10.0):
    """A thin tall post (a cylinder) standing in the middle of a flat plate."""
    x, y = _grid(size_mm, h)
    c = size_mm / 2
    return np.where(np.hypot(x - c, y - c) <= radius_mm, height_mm, 0.0)


def hemisphere(size_mm=14.0, h=0.2, radius_mm=5.0):
    """A steep hemisphere on a plate: vertical at its rim."""
    x, y = _grid(size_mm, h)
    c = size_mm / 2
    return np.sqrt(np.maximum(radius_mm**2 - (x - c) ** 2 - (y - c) ** 2, 0.0))


def v_groove(size_mm=12.0, h=0.2, width_mm=1.0, depth_mm=3.0):
    """A narrow V groove along y across a plate at z = depth."""
    x, _ = _grid(size_mm, h)
    return depth_mm - np.maximum(0.0, depth_mm - np.abs(x - size_mm / 2) * 2 * depth_mm / width_mm)


def noisy_terrain(size_mm=12.0, h=0.2, relief_mm=3.0, seed=0):
    """Rough random terrain: smooth hills plus node-to-node noise (a real elevation model's texture)."""
    rng = np.random.default_rng(seed)
    x, y = _grid(size_mm, h)
    z = np.zeros_like(x)
    for _ in range(6):
        cx, cy, s, a = rng.uniform(0, size_mm), rng.uniform(0, size_mm), rng.uniform(1, 4), rng.uniform(-1, 1)
        z += a * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * s * s))
    z += 0.15 * rng.standard_normal(z.shape)
    z -= z.min()
    return z * relief_mm / z.max()
