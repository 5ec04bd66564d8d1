import os

import numpy as np
import pytest
from hypothesis import settings

# Property tests draw the same examples on every run (CI, a fresh clone, a developer's machine), so a
# result never depends on a random seed or on a local example database; HYPOTHESIS_PROFILE=explore
# searches afresh.
settings.register_profile("ci", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

# The shared test surfaces (dome, saddle, wave, peaks: 401 x 401 at 0.1 mm) ship in examples/.
EXAMPLES = os.path.join(os.path.dirname(__file__), "..", "examples")


def shared_surface(name: str) -> np.ndarray:
    return np.load(os.path.join(EXAMPLES, f"{name}.npy"))


@pytest.fixture
def shared():
    return shared_surface
