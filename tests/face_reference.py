"""Brute-force references of the tip-face model (nozzlepath.deposit.face): release by a loop over the moves, the
squeeze by dense samples of each face's sweep."""

import numpy as np

from nozzlepath.deposit.beads import rasterise


def brute_release(move, start_mm, end_mm, n_moves, diameter_mm):
    """Each bead's release move, walking the file's moves one by one (runs, XY path length, the first move d past)."""
    at = {int(m): b for b, m in enumerate(move)}
    release = np.empty(len(move), np.int64)
    for b, m in enumerate(move):
        gone, k = 0.0, int(m) + 1  # path from the bead's end to move k's start
        while True:
            c = at.get(k)
            if c is None or not np.array_equal(start_mm[c][:2], end_mm[at[k - 1]][:2]) or gone >= diameter_mm:
                break
            gone += float(np.hypot(*(end_mm[c][:2] - start_mm[c][:2])))
            k += 1
        release[b] = k
    return release


def one_bead(beads, b):
    return type(beads)(*(getattr(beads, f)[b:b + 1] if isinstance(getattr(beads, f), np.ndarray) else getattr(beads, f)
                         for f in beads.__dataclass_fields__))


def brute_tops(beads, release, radius_mm, zm, samples=4001, rim_mm=2e-3):
    """(m, ny, nx) each bead's top (NaN where it covers no node), resting on its bed (the highest top of the beads
    of earlier runs, where that lies between the hanging bead's bottom and the face's radius below it) and
    squeezed by its window's faces sampled at ``samples`` points per move; and (ny, nx) bool: nodes within
    ``rim_mm`` of a face's rim, where the samples can miss a short covered stretch (compare elsewhere)."""
    ny, nx = zm.shape
    i, j = np.mgrid[0:ny, 0:nx]
    px, py = j * zm.spacing_mm, i * zm.spacing_mm
    seg = np.concatenate([beads.start_mm, beads.end_mm], axis=1)
    tops = np.empty((len(seg), ny, nx))
    rim = np.zeros((ny, nx), bool)
    ts = np.linspace(0.0, 1.0, samples)
    bed = np.full((ny, nx), -np.inf)
    for b in range(len(seg)):
        raw, _, _ = rasterise(one_bead(beads, b), zm)
        tops[b] = raw
        if radius_mm == 0:
            continue
        continued = b > 0 and beads.move[b] == beads.move[b - 1] + 1 and np.array_equal(seg[b, :2], seg[b - 1, 3:5])
        if not continued:  # a new run: its bed is every earlier bead
            bed = np.fmax.reduce(np.where(np.isnan(tops[:b]), -np.inf, tops[:b]), axis=0, initial=-np.inf)
        a, e = seg[b, :3], seg[b, 3:]
        d = e[:2] - a[:2]
        t_own = np.clip(((px - a[0]) * d[0] + (py - a[1]) * d[1]) / (d @ d), 0.0, 1.0)
        hanging = a[2] + t_own * (e[2] - a[2])
        hb = beads.height_mm[b]
        rests = (bed >= hanging - hb - radius_mm) & (bed < hanging - hb)
        zc = np.where(rests, bed + hb, hanging)
        raw = raw - (hanging - zc)
        floor = np.full((ny, nx), np.inf)
        for c in range(b, b + int(release[b] - beads.move[b])):
            q0, q1 = seg[c, :3], seg[c, 3:]
            for t in ts:
                q = q0 + t * (q1 - q0)
                d2 = (px - q[0]) ** 2 + (py - q[1]) ** 2
                ok = d2 <= radius_mm**2
                if c == b:
                    ok &= t >= t_own
                floor = np.where(ok, np.minimum(floor, q[2]), floor)
            if c == b:  # the point where the tip laid the node, exactly
                q = q0 + t_own[..., None] * (q1 - q0)
                ok = (px - q[..., 0]) ** 2 + (py - q[..., 1]) ** 2 <= radius_mm**2
                floor = np.where(ok, np.minimum(floor, q[..., 2]), floor)
            dist = np.hypot(*_to_segment(px, py, q0, q1))
            rim |= np.abs(dist - radius_mm) < rim_mm
        squeezed = np.where(floor < raw, np.maximum(floor, zc - beads.height_mm[b]), raw)
        tops[b] = np.where(np.isfinite(raw), squeezed, np.nan)
    return tops, rim


def _to_segment(px, py, a, b):
    d = b[:2] - a[:2]
    t = np.clip(((px - a[0]) * d[0] + (py - a[1]) * d[1]) / (d @ d), 0.0, 1.0)
    return px - (a[0] + t * d[0]), py - (a[1] + t * d[1])
