"""Seeded top surfaces for the fall-line environment: random smooth surfaces, terrain tiles and faceted mesh tops.

Every draw comes from a numpy ``Generator`` (the environment's ``np_random``), so a seed fixes the surface:

* ``smooth``: :func:`envs.surfaces.random_heights` (bumps, waves, ridges) on a square patch;
* ``terrain``: a fractal tile, white noise filtered to a power spectrum ``|k|^-beta`` (beta drawn from
  ``terrain_beta``), with no wavelength shorter than ``min_wavelength_mm`` (a bead cannot follow finer relief),
  scaled to a relief (peak to valley) drawn from ``relief_mm``;
* ``mesh``: the top envelope (:func:`nozzlepath.surface.mesh.mesh_zmap`, as an STL's) of a random triangle
  mesh: a Delaunay triangulation of random points over the patch (its corners included), each vertex at the
  height of a smooth random surface, so the top is faceted with creases along the edges.

Each surface is scaled down, if needed, so that its steepest grid slope stays within ``max_slope_deg``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay

from nozzlepath.checks import number
from nozzlepath.errors import ParameterError
from nozzlepath.surface.mesh import MeshParams, mesh_zmap
from nozzlepath.surface.zmap import ZMap

from .surfaces import SurfaceSpec, number_range, random_heights

TOP_KINDS = ("smooth", "terrain", "mesh")


@dataclass(frozen=True)
class TopSpec:
    """Parameters of the seeded top surfaces (mm, degrees).

    Parameters
    ----------
    size_mm : float
        Side of the square patch, mm (at least 16 grid spacings).
    spacing_mm : float
        Grid spacing, mm (> 0).
    kinds : tuple of str
        Kinds drawn from (uniformly), a non-empty subset of ``TOP_KINDS``.
    max_slope_deg : float
        Steepest slope allowed, degrees in (0, 90).
    base_height_mm : float
        Height the relief sits on, mm.
    relief_mm : (float, float)
        Range of the terrain's and the mesh's peak-to-valley relief, mm.
    terrain_beta : (float, float)
        Range of the terrain's spectral exponent (2: rough, 4: smooth).
    min_wavelength_mm : float
        Shortest wavelength of the terrain, mm.
    mesh_vertices : (int, int)
        Range of the number of random interior vertices of the mesh.
    """

    size_mm: float = 8.0
    spacing_mm: float = 0.1
    kinds: tuple[str, ...] = TOP_KINDS
    max_slope_deg: float = 35.0
    base_height_mm: float = 5.0
    relief_mm: tuple[float, float] = (0.3, 2.0)
    terrain_beta: tuple[float, float] = (2.5, 4.0)
    min_wavelength_mm: float = 2.0
    mesh_vertices: tuple[int, int] = (6, 30)

    def __post_init__(self):
        s = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        h = number("spacing_mm", self.spacing_mm, low=0.0, low_open=True)
        s("spacing_mm", h)
        s("size_mm", number("size_mm (at least 16 grid spacings)", self.size_mm, low=16 * h))
        kinds = tuple(self.kinds)
        if not kinds or set(kinds) - set(TOP_KINDS):
            raise ParameterError(f"kinds must be a non-empty subset of {TOP_KINDS}, got {self.kinds!r}")
        s("kinds", kinds)
        s("max_slope_deg", number("max_slope_deg", self.max_slope_deg, low=0.0, low_open=True, high=90.0,
                                  high_open=True))
        s("base_height_mm", number("base_height_mm", self.base_height_mm))
        s("relief_mm", number_range("relief_mm", self.relief_mm, 0.0))
        s("terrain_beta", number_range("terrain_beta", self.terrain_beta, 0.0))
        s("min_wavelength_mm", number("min_wavelength_mm", self.min_wavelength_mm, low=0.0, low_open=True))
        try:
            v0, v1 = (number("mesh_vertices", v, integer=True) for v in self.mesh_vertices)
        except (TypeError, ValueError):
            raise ParameterError(f"mesh_vertices must be a pair of integers, got {self.mesh_vertices!r}") from None
        if not 0 <= v0 <= v1 <= 10_000:
            raise ParameterError(f"mesh_vertices must satisfy 0 <= min <= max <= 10000, got {self.mesh_vertices!r}")
        s("mesh_vertices", (v0, v1))

    @property
    def n_nodes(self) -> int:
        """Nodes per side of the square grid."""
        return int(round(self.size_mm / self.spacing_mm)) + 1


def _capped(z: np.ndarray, h: float, max_slope_deg: float) -> np.ndarray:
    """``z`` scaled about its minimum so that its steepest grid slope is within ``max_slope_deg``."""
    gy, gx = np.gradient(z, h)
    steepest = float(np.nanmax(np.hypot(gx, gy)))
    limit = math.tan(math.radians(max_slope_deg))
    low = float(np.nanmin(z))
    return low + (z - low) * min(1.0, limit / steepest) if steepest > 0 else z


def terrain_heights(rng: np.random.Generator, spec: TopSpec) -> np.ndarray:
    """(n, n) float64 mm: one fractal terrain tile (module docstring)."""
    n, h = spec.n_nodes, spec.spacing_mm
    k = np.hypot(*np.meshgrid(np.fft.fftfreq(n, h), np.fft.rfftfreq(n, h), indexing="ij"))
    beta = rng.uniform(*spec.terrain_beta)
    amp = np.where((k > 0) & (k <= 1.0 / spec.min_wavelength_mm), np.maximum(k, 1e-12) ** (-beta / 2.0), 0.0)
    noise = rng.standard_normal((n, n // 2 + 1)) + 1j * rng.standard_normal((n, n // 2 + 1))
    z = np.fft.irfft2(noise * amp, s=(n, n))
    z = (z - z.min()) / max(float(np.ptp(z)), 1e-12) * rng.uniform(*spec.relief_mm)
    return spec.base_height_mm + _capped(z, h, spec.max_slope_deg)


def mesh_triangles(rng: np.random.Generator, spec: TopSpec) -> np.ndarray:
    """(m, 3, 3) float64 mm: the random faceted mesh (module docstring), its corners at the patch's corners."""
    size = spec.size_mm
    inner = rng.uniform(0.0, size, size=(int(rng.integers(spec.mesh_vertices[0], spec.mesh_vertices[1] + 1)), 2))
    xy = np.vstack(([[0.0, 0.0], [size, 0.0], [0.0, size], [size, size]], inner))
    smooth = SurfaceSpec(size_mm=size, spacing_mm=spec.spacing_mm, max_slope_deg=spec.max_slope_deg,
                         base_height_mm=0.0)
    field = random_heights(rng, smooth)
    ij = np.clip(np.rint(xy / spec.spacing_mm).astype(int), 0, spec.n_nodes - 1)
    z = field[ij[:, 1], ij[:, 0]]
    z = (z - z.min()) / max(float(np.ptp(z)), 1e-12) * rng.uniform(*spec.relief_mm)
    tri = Delaunay(xy).simplices
    return np.stack([np.column_stack((xy[t], z[t])) for t in tri])


def random_top(rng: np.random.Generator, spec: TopSpec) -> tuple[ZMap, str]:
    """One seeded top surface as a ZMap (origin (0, 0)) and its kind (module docstring)."""
    kind = spec.kinds[int(rng.integers(len(spec.kinds)))]
    h = spec.spacing_mm
    if kind == "smooth":
        smooth = SurfaceSpec(size_mm=spec.size_mm, spacing_mm=h, max_slope_deg=spec.max_slope_deg,
                             base_height_mm=spec.base_height_mm)
        return ZMap(random_heights(rng, smooth), h), kind
    if kind == "terrain":
        return ZMap(terrain_heights(rng, spec), h), kind
    top = mesh_zmap(mesh_triangles(rng, spec), MeshParams(spacing_mm=h), name="random mesh")
    z = _capped(top.z, h, spec.max_slope_deg)
    return ZMap(spec.base_height_mm + z, h), kind
