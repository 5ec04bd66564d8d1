"""The step environments' actions: a ladder of fractions of lambda_max (discrete) or a number in [-1, 1]."""

from __future__ import annotations

import operator

import numpy as np

from nozzlepath.errors import ParameterError


def parse_fractions(name: str, values) -> np.ndarray:
    """``values`` as a non-empty, strictly increasing float64 array of numbers > 0; ParameterError naming ``name``."""
    try:
        arr = np.array([float(v) for v in values], dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a sequence of numbers, got {values!r}") from None
    if arr.size == 0 or not np.isfinite(arr).all() or (arr <= 0).any() or (np.diff(arr) <= 0).any():
        raise ParameterError(f"{name} must be a non-empty, strictly increasing sequence of numbers > 0, got {values!r}")
    return arr


class StepActions:
    """Mixin of the step environments: ``continuous``, ``min_fraction`` and ``step_fractions`` set by the env.

    Discrete action k asks for ``step_fractions[k]`` of lambda_max; a continuous a in [-1, 1] for
    ``min_fraction + (a + 1) / 2 * (1 - min_fraction)``. ``continuous_dtype`` is the dtype of the continuous
    actions :meth:`action_for_fraction` makes.
    """

    continuous_dtype = np.float32

    def fraction_of(self, action) -> float:
        """The fraction of lambda_max that ``action`` asks for; ParameterError for an action outside the space.

        Continuous: one finite number, clipped to [-1, 1]. Discrete: an integer rung in [0, n - 1].
        """
        if self.continuous:
            try:
                a = np.asarray(action, dtype=np.float64)
            except (TypeError, ValueError):
                a = np.array([np.nan])
            if a.size != 1 or not np.isfinite(a).all():
                raise ParameterError(f"action must be one finite number (clipped to [-1, 1]), got {action!r}")
            a = min(1.0, max(-1.0, float(a.ravel()[0])))
            return self.min_fraction + 0.5 * (a + 1.0) * (1.0 - self.min_fraction)
        n = self.step_fractions.size
        try:
            k = operator.index(action)
        except TypeError:
            k = -1
        if not 0 <= k < n:
            raise ParameterError(f"action must be an integer in [0, {n - 1}] (a rung of step_fractions), "
                                 f"got {action!r}")
        return float(self.step_fractions[k])

    def action_for_fraction(self, fraction: float):
        """The action asking for ``fraction`` of lambda_max (continuous: clipped; discrete: the largest rung <= it)."""
        if self.continuous:
            f = min(1.0, max(self.min_fraction, float(fraction)))
            return np.array([2.0 * (f - self.min_fraction) / (1.0 - self.min_fraction) - 1.0],
                            dtype=self.continuous_dtype)
        k = int(np.searchsorted(self.step_fractions, float(fraction) * (1 + 1e-9), side="right")) - 1
        return max(k, 0)
