"""The half-angle search's shortcut (printability._half_angle_test) against a whole NL-surface per angle.

The search tries angles in any order and answers from monotonicity and from the nodes a wider angle left
unreachable; every answer must be the one ``is_printable`` gives from scratch.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reference import rough_terrain

from nozzlepath import Nozzle, ZMap, nl_surface
from nozzlepath.cspace.printability import _half_angle_test, is_printable, max_half_angle_deg, max_printable_half_angle


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1), st.booleans())
def test_every_answer_is_a_whole_nl_surface_s(seed, with_nls):
    rng = np.random.default_rng(seed)
    zm = ZMap(rough_terrain(rng, int(rng.integers(8, 28))), 0.1)
    noz = Nozzle(tip_diameter_mm=float(rng.choice([0.0, 0.3])), half_angle_deg=float(rng.uniform(5, 80)),
                 cone_height_mm=float(rng.uniform(0.2, 1.0)))
    if rng.random() < 0.3:
        noz = noz.replace(block_size_mm=(0.8, 0.6), block_height_mm=noz.cone_height_mm + 0.1)
    tol = float(rng.choice([0.005, 0.02, 0.1]))
    ok = _half_angle_test(zm, noz, tol, nl_surface(zm, noz) if with_nls else None)
    # Angles near each other and far apart, repeated: each answer from whatever was tried before it.
    angles = list(rng.uniform(0.5, 89.5, 6)) + [noz.half_angle_deg]
    angles += [a + d for a in angles[:3] for d in (-0.01, 0.01)] + angles[:2]
    for a in angles:
        assert ok(a) == is_printable(zm, noz.replace(half_angle_deg=a), tol), a
    # A bisection, as the search runs it: the narrow bracket ends are where a node's gap is just over tol.
    lo, hi = 0.5, 89.5
    while hi - lo > 0.05:
        mid = 0.5 * (lo + hi)
        want = is_printable(zm, noz.replace(half_angle_deg=mid), tol)
        assert ok(mid) == want, mid
        lo, hi = (mid, hi) if want else (lo, mid)


def test_the_search_stops_where_the_shoulder_is_as_wide_as_the_cone():
    """A gentle dome prints with any cone: with a 5 mm shoulder on a 2 mm cone the widest cone that exists is
    atan(2.5 / 2) = 51.34 deg (a wider one's top would stick out of the shoulder), and the search says so instead
    of failing on the impossible nozzle; with the shoulder exactly the cone's top the nozzle's own angle is all."""
    ii, jj = np.mgrid[0:41, 0:41]
    zm = ZMap(1.0 - ((ii - 20.0) ** 2 + (jj - 20.0) ** 2) * 1e-4, 0.1)
    noz = Nozzle(body_diameter_mm=5.0)
    widest = max_half_angle_deg(noz)
    assert widest == pytest.approx(math.degrees(math.atan(1.25)), abs=1e-6)
    angle, reason = max_printable_half_angle(zm, noz, 0.01, 5.0)
    assert reason is None and angle == widest and is_printable(zm, noz.replace(half_angle_deg=angle), 0.01)
    tight = Nozzle(half_angle_deg=30.0).replace(body_diameter_mm=2 * Nozzle(half_angle_deg=30.0).cone_radius_mm)
    assert max_half_angle_deg(tight) == pytest.approx(30.0, abs=1e-6)
    assert max_printable_half_angle(zm, tight, 0.01, 5.0)[0] == max_half_angle_deg(tight)
