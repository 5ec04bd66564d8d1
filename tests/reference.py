"""Brute-force references for the tests, written independently of nozzlepath's fast code."""

import math

import numpy as np


def envelope_cells(nozzle, dx, dy, h):
    """T (mm) at integer/fractional offsets (cells), closed footprints with a 1e-9 cells^2 slack."""
    rt = nozzle.tip_diameter_mm / 2 / h
    rc = rt + nozzle.cone_height_mm * math.tan(math.radians(nozzle.half_angle_deg)) / h
    rb = max(rc, (nozzle.body_diameter_mm or 0) / 2 / h)
    cot = 1 / math.tan(math.radians(nozzle.half_angle_deg))
    d2 = dx * dx + dy * dy
    r = np.sqrt(d2)
    t = np.where(r <= rt, 0.0, np.minimum((r - rt) * cot * h, nozzle.cone_height_mm))
    t = np.where(d2 <= rb * rb + 1e-9, t, np.inf)
    if nozzle.block_size_mm is not None:
        w, d = nozzle.block_size_mm
        ox, oy = nozzle.block_offset_mm
        x0, x1, y0, y1 = (ox - w / 2) / h, (ox + w / 2) / h, (oy - d / 2) / h, (oy + d / 2) / h
        e = 1e-9
        inb = (dx >= x0 - e) & (dx <= x1 + e) & (dy >= y0 - e) & (dy <= y1 + e)
        t = np.where(inb, np.minimum(t, nozzle.block_height_mm), t)
    for part in getattr(nozzle, "parts", ()):
        t = np.minimum(t, part_cells(part, dx, dy, h))
    return t


def part_cells(part, dx, dy, h):
    """A toolhead part's bottom height (mm) at offsets (cells) over its closed footprint, +inf elsewhere."""
    ox, oy = part.offset_mm[0] / h, part.offset_mm[1] / h
    e = 1e-9
    if part.kind in ("cylinder", "hex"):
        r = part.size_mm / 2 / h * (2 / math.sqrt(3) if part.kind == "hex" else 1.0)
        inside = (dx - ox) ** 2 + (dy - oy) ** 2 <= r * r + e
    elif part.kind == "box":
        w, d = part.size_mm[0] / 2 / h, part.size_mm[1] / 2 / h
        inside = (np.abs(dx - ox) <= w + e) & (np.abs(dy - oy) <= d + e)
    else:  # a slab: unbounded along its axis over any test grid
        across, centre = (dy, oy) if part.axis == "x" else (dx, ox)
        inside = np.abs(across - centre) <= part.size_mm / 2 / h + e + 0 * dx
    return np.where(inside, part.height_mm, np.inf)


def brute_cspace_points(z, h, nozzle, qi, qj):
    """max over all samples p of S(p) - T(p - q) at grid-unit points (qi, qj); NaN if none in reach."""
    ii, jj = np.nonzero(np.isfinite(z))
    s = z[ii, jj]
    out = np.empty(len(qi))
    for k, (a, b) in enumerate(zip(qi, qj, strict=True)):
        v = s - envelope_cells(nozzle, jj - b, ii - a, h)
        m = v.max() if v.size else -np.inf
        out[k] = m if np.isfinite(m) else np.nan
    return out


def brute_face_rim(z, h, r, mode, angles=16384):
    """Max or min (``mode``) of z's bilinear interpolant over the rim of a disc of radius r (mm) around every node,
    sampled at ``angles`` points, cells with a NaN corner or off the grid skipped; -inf / +inf where none."""
    ny, nx = z.shape
    ii, jj = np.mgrid[0:ny, 0:nx].astype(float)
    best = np.full((ny, nx), -np.inf if mode == "max" else np.inf)
    for t in np.linspace(0.0, 2 * math.pi, angles, endpoint=False):
        gi, gj = ii + r * math.sin(t) / h, jj + r * math.cos(t) / h
        i0, j0 = np.floor(gi).astype(int), np.floor(gj).astype(int)
        ok = (i0 >= 0) & (j0 >= 0) & (i0 + 1 < ny) & (j0 + 1 < nx)
        a, b = np.clip(i0, 0, ny - 2), np.clip(j0, 0, nx - 2)
        fi, fj = gi - a, gj - b
        v = (z[a, b] * (1 - fi) * (1 - fj) + z[a, b + 1] * (1 - fi) * fj + z[a + 1, b] * fi * (1 - fj)
             + z[a + 1, b + 1] * fi * fj)
        v = np.where(ok & np.isfinite(v), v, best)
        best = np.maximum(best, v) if mode == "max" else np.minimum(best, v)
    return best


def rim_tolerance_mm(z, h, r, samples=64, reference=16384):
    """The documented bound on how far nozzlepath.cspace.face's rim, sampled at ``samples`` even angles and the
    grid-line crossings, misses the rim's extreme of z's bilinear interpolant: (G r + 2 D r^2) (pi / samples)^2 /
    2, G the steepest slope of a cell, D its largest twist (mm / mm^2); plus what brute_face_rim's ``reference``
    even angles miss at a cell's edge, where the bilinear along the rim has a kink: G r pi / reference."""
    zz = np.where(np.isfinite(z), z, np.nan)
    gx, gy = np.abs(np.diff(zz, axis=1)) / h, np.abs(np.diff(zz, axis=0)) / h
    g = math.sqrt(2) * max(np.nanmax(gx, initial=0.0), np.nanmax(gy, initial=0.0))
    twist = np.abs(zz[:-1, :-1] - zz[:-1, 1:] - zz[1:, :-1] + zz[1:, 1:]) / (h * h)
    d = np.nanmax(twist, initial=0.0)
    return (g * r + 2 * d * r * r) * (math.pi / samples) ** 2 / 2 + g * r * math.pi / reference + 1e-9


def ito_tolerance_mm(z, h, nozzle):
    """How close nl_surface's grid C-space must be to brute_ito's: rounding, and the rim's sampling with a face."""
    r = nozzle.tip_diameter_mm / 2
    return rim_tolerance_mm(z, h, r) if r > 0 else 1e-9


def brute_ito(z, h, nozzle):
    """The grid C-space: max over samples of S(p) - T(p - q), and with a flat tip face also at least the highest
    point of the bilinear design on the face's rim (nozzlepath.cspace.face; compare within rim_tolerance_mm)."""
    ny, nx = z.shape
    qi, qj = np.mgrid[0:ny, 0:nx]
    out = brute_cspace_points(z, h, nozzle, qi.ravel().astype(float), qj.ravel().astype(float)).reshape(ny, nx)
    r = nozzle.tip_diameter_mm / 2
    if r > 0:
        out = np.where(np.isnan(out), np.nan, np.fmax(out, brute_face_rim(z, h, r, "max")))
    return out


def rough_terrain(rng, n):
    """(n, n) random heights (mm at 0.1 mm) with what makes a C-space jump: tall thin posts, a wall, no-material
    holes."""
    z = np.cumsum(np.cumsum(rng.normal(0, 0.03, (n, n)), 0), 1)
    for _ in range(rng.integers(0, 4)):
        i, j = rng.integers(0, n, 2)
        z[i, j] += rng.uniform(0.1, 2.0)
    if rng.random() < 0.4:
        z[:, rng.integers(0, n):] += rng.uniform(0.2, 1.5)
    z[rng.random((n, n)) < rng.uniform(0, 0.2)] = np.nan
    return z


def random_part(rng, above_mm=0.0):
    """A random toolhead part (nozzlepath.cspace.parts.Part) a few cells across, its bottom 0..1 mm above
    ``above_mm`` (mm offsets and sizes for grids of 0.05-0.2 mm)."""
    from nozzlepath.cspace.parts import Part

    kind = str(rng.choice(["box", "cylinder", "hex", "slab"]))
    size = float(rng.uniform(0.1, 1.5))
    if kind == "box":
        size = (size, float(rng.uniform(0.1, 1.5)))
    return Part(kind=kind, size_mm=size, height_mm=above_mm + float(rng.uniform(0.01, 1.0)),
                offset_mm=(float(rng.uniform(-1.0, 1.0)), float(rng.uniform(-1.0, 1.0))),
                axis=str(rng.choice(["x", "y"])) if kind == "slab" else None)
