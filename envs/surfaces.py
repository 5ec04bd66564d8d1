"""Procedural random smooth design surfaces (bumps, waves, ridges) for the step-length environments.

A surface is a base height plus a few smooth features, each drawn from a numpy ``Generator``
(the environment's ``np_random``), so a seed fixes the surface:

* bump: a Gaussian ``A exp(-r^2 / (2 s^2))``, peak curvature ``|A| / s^2``;
* wave: a plane wave ``A sin(2 pi (x . n) / L + phi)``, peak curvature ``|A| (2 pi / L)^2``;
* ridge: a Gaussian profile across a straight line, ``A exp(-d^2 / (2 s^2))``, peak curvature ``|A| / s^2``.

The feature size (s, or L / (2 pi) for a wave) is drawn from ``feature_size_mm`` and the peak
curvature from ``curvature_per_mm`` (log-uniform), which fixes the amplitude; the sign is random
(bump or dent, crest or trough). The sum is scaled down, if needed, so that its steepest slope
stays within ``max_slope_deg`` (keep it below 90 deg minus the nozzle's half-angle and the surface
stays printable).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nozzlepath.checks import number
from nozzlepath.errors import ParameterError
from nozzlepath.surface.zmap import ZMap

FEATURE_KINDS = ("bump", "wave", "ridge")


def number_range(name: str, value, low: float) -> tuple[float, float]:
    """A pair (min, max) of finite numbers with low < min <= max; ParameterError naming ``name`` otherwise."""
    try:
        a, b = value
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a pair (min, max), got {value!r}") from None
    a, b = number(f"{name} min", a, low=low, low_open=True), number(f"{name} max", b, low=low, low_open=True)
    if a > b:
        raise ParameterError(f"{name} must satisfy min <= max, got {value!r}")
    return a, b


@dataclass(frozen=True)
class SurfaceSpec:
    """Parameters of the random surface generator (mm, degrees, 1/mm).

    Parameters
    ----------
    size_mm : float
        Side of the square patch, mm (> 4 grid spacings).
    spacing_mm : float
        Grid spacing h, mm (> 0).
    n_features : (int, int)
        Inclusive range of the number of features per surface (1 <= min <= max).
    feature_size_mm : (float, float)
        Range of the feature size (Gaussian sigma, or wavelength / 2 pi), mm.
    curvature_per_mm : (float, float)
        Range of the peak curvature of each feature, 1/mm (drawn log-uniform).
    max_slope_deg : float
        The steepest slope allowed, degrees in (0, 90); a steeper sum is scaled down.
    base_height_mm : float
        Height of the flat base the features sit on, mm.
    kinds : tuple of str
        Feature kinds to draw from, a non-empty subset of ``FEATURE_KINDS``.
    """

    size_mm: float = 16.0
    spacing_mm: float = 0.1
    n_features: tuple[int, int] = (2, 6)
    feature_size_mm: tuple[float, float] = (1.5, 6.0)
    curvature_per_mm: tuple[float, float] = (0.005, 0.25)
    max_slope_deg: float = 35.0
    base_height_mm: float = 5.0
    kinds: tuple[str, ...] = FEATURE_KINDS

    def __post_init__(self):
        set_ = object.__setattr__
        h = number("spacing_mm", self.spacing_mm, low=0.0, low_open=True)
        size = number("size_mm (at least 4 grid spacings)", self.size_mm, low=4 * h)
        try:
            n0, n1 = (number("n_features", v, integer=True) for v in self.n_features)
        except (TypeError, ValueError):
            raise ParameterError(f"n_features must be a pair of integers (min, max), got {self.n_features!r}") from None
        if not 1 <= n0 <= n1 <= 64:
            raise ParameterError(f"n_features must satisfy 1 <= min <= max <= 64, got {self.n_features!r}")
        slope = number("max_slope_deg", self.max_slope_deg, low=0.0, low_open=True, high=90.0, high_open=True)
        base = number("base_height_mm", self.base_height_mm)
        kinds = tuple(self.kinds)
        bad = sorted(set(kinds) - set(FEATURE_KINDS))
        if not kinds or bad:
            raise ParameterError(f"kinds must be a non-empty subset of {FEATURE_KINDS}, got {self.kinds!r}")
        set_(self, "spacing_mm", h)
        set_(self, "size_mm", size)
        set_(self, "n_features", (n0, n1))
        set_(self, "feature_size_mm", number_range("feature_size_mm", self.feature_size_mm, 0.0))
        set_(self, "curvature_per_mm", number_range("curvature_per_mm", self.curvature_per_mm, 0.0))
        set_(self, "max_slope_deg", slope)
        set_(self, "base_height_mm", base)
        set_(self, "kinds", kinds)

    @property
    def n_nodes(self) -> int:
        """Nodes per side of the square grid."""
        return int(round(self.size_mm / self.spacing_mm)) + 1


def random_heights(rng: np.random.Generator, spec: SurfaceSpec) -> np.ndarray:
    """Heights (n, n) float64 mm of one random smooth surface; every draw comes from ``rng``."""
    n = spec.n_nodes
    h = spec.spacing_mm
    coords = h * np.arange(n)
    x, y = np.meshgrid(coords, coords)  # row i = y, column j = x
    z = np.zeros((n, n))
    lo, hi = spec.curvature_per_mm
    for _ in range(int(rng.integers(spec.n_features[0], spec.n_features[1] + 1))):
        kind = spec.kinds[int(rng.integers(len(spec.kinds)))]
        size = rng.uniform(*spec.feature_size_mm)
        curvature = math.exp(rng.uniform(math.log(lo), math.log(hi)))
        amplitude = curvature * size * size * (1.0 if rng.random() < 0.5 else -1.0)
        cx, cy = rng.uniform(0.0, spec.size_mm, size=2)
        theta = rng.uniform(0.0, math.pi)
        nx_, ny_ = math.cos(theta), math.sin(theta)
        if kind == "bump":
            z += amplitude * np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * size * size))
        elif kind == "wave":
            phase = rng.uniform(0.0, 2 * math.pi)
            z += amplitude * np.sin(((x - cx) * nx_ + (y - cy) * ny_) / size + phase)
        else:
            d = (x - cx) * nx_ + (y - cy) * ny_
            z += amplitude * np.exp(-(d * d) / (2 * size * size))
    gy, gx = np.gradient(z, h)
    steepest = float(np.sqrt(gx * gx + gy * gy).max())
    limit = math.tan(math.radians(spec.max_slope_deg))
    if steepest > limit:
        z *= limit / steepest
    return spec.base_height_mm + z


def random_surface(rng: np.random.Generator, spec: SurfaceSpec) -> ZMap:
    """One random smooth surface as a validated ZMap (origin (0, 0), spacing ``spec.spacing_mm``)."""
    return ZMap(random_heights(rng, spec), spec.spacing_mm)
