"""The pyramid search returns the exact maximum over the samples, bit for bit: max over p of S(p) - T(p - q) with T
the kernels' own envelope at each offset (cspace.pyramid.envelope_height), for heads whose parts cover the whole
grid (the blocks a footprint holds entirely take the search's shortcut) and for the round part alone."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from nozzlepath import Nozzle
from nozzlepath.cspace.parts import Part
from nozzlepath.cspace.pyramid import build_pyramids, envelope_height, kernel_params, search_points

H = 1.0  # mm per cell: offsets in cells are the offsets in mm, so the reference computes T at the very same offsets


def _exact(z, nozzle, qi, qj):
    """max over the grid's samples of S - T(p - q) for each query (cells); -inf where no sample is in reach."""
    ii, jj = np.nonzero(np.isfinite(z))
    out = np.full(qi.size, -np.inf)
    for k in range(qi.size):
        t = envelope_height(nozzle, jj - qj[k], ii - qi[k], H)
        out[k] = max(out[k], np.max(z[ii, jj] - t, initial=-np.inf))
    return out


def _head(rng, n):
    """A cone and 1-5 parts from a few cells across to wider than the grid (n cells), bottoms 0.5-12 mm."""
    noz = Nozzle(tip_diameter_mm=float(rng.choice([0.0, 2.0, 5.0])), half_angle_deg=float(rng.uniform(20, 70)),
                 cone_height_mm=float(rng.uniform(0.5, 3.0)))
    parts = []
    for _ in range(int(rng.integers(1, 6))):
        kind = str(rng.choice(["box", "cylinder", "hex", "slab"]))
        size = float(rng.uniform(2.0, 3.0 * n))
        parts.append(Part(kind=kind, size_mm=(size, float(rng.uniform(2.0, 3.0 * n))) if kind == "box" else size,
                          height_mm=float(rng.uniform(0.5, 12.0)),
                          offset_mm=(float(rng.uniform(-n, n)), float(rng.uniform(-n, n))),
                          axis=str(rng.choice(["x", "y"])) if kind == "slab" else None))
    return noz.replace(parts=tuple(parts))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31), ny=st.integers(1, 40), nx=st.integers(1, 40), holes=st.booleans(),
       amp=st.sampled_from([0.1, 2.0, 20.0]), parts=st.booleans())
def test_search_is_the_exact_maximum(seed, ny, nx, holes, amp, parts):
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:ny, 0:nx]
    z = amp * (np.sin(0.3 * x + rng.uniform(0, 6)) * np.cos(0.2 * y) + 0.2 * rng.normal(size=(ny, nx)))
    if holes:
        z[rng.random(z.shape) < 0.3] = np.nan
    noz = _head(rng, max(ny, nx)) if parts else Nozzle(tip_diameter_mm=float(rng.choice([0.0, 4.0])),
                                                       cone_height_mm=float(rng.uniform(0.5, 30.0)))
    qi = np.ascontiguousarray(rng.uniform(-3, ny + 2, 30))
    qj = np.ascontiguousarray(rng.uniform(-3, nx + 2, 30))
    qi[:5], qj[:5] = np.round(qi[:5]), np.round(qj[:5])  # on nodes too
    got = search_points(*build_pyramids(z, noz, H), qi, qj, kernel_params(noz, H))
    assert got.tobytes() == _exact(z, noz, qi, qj).tobytes()
