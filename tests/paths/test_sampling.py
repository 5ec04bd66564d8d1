"""segment_samples: points at most a step apart over each span, both ends included, spans in order."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from nozzlepath.paths.sampling import segment_samples


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 6), st.floats(0.01, 2.0), st.integers(0, 2**32 - 1))
def test_samples_cover_each_span_at_most_a_step_apart(m, step, seed):
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(-5, 5, (m, 3)), rng.uniform(-5, 5, (m, 3))
    t0 = rng.uniform(0, 0.5, m)
    t1 = t0 + rng.uniform(0, 0.5, m)
    p, seg, t, n = segment_samples(a, b, step, t0, t1)
    assert np.array_equal(np.bincount(seg, minlength=m), n + 1) and np.all(np.diff(seg) >= 0)
    np.testing.assert_allclose(p, a[seg] + t[:, None] * (b[seg] - a[seg]))
    for k in range(m):
        tk, pk = t[seg == k], p[seg == k]
        assert np.isclose(tk[0], t0[k]) and np.isclose(tk[-1], t1[k]) and np.all(np.diff(tk) >= 0)
        assert np.all(np.hypot(*np.diff(pk[:, :2], axis=0).T) <= step * (1 + 1e-12))
