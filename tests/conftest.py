import os

import numpy as np
import pytest

# The shared test surfaces (dome, saddle, wave, peaks: 401 x 401 at 0.1 mm) ship in examples/.
EXAMPLES = os.path.join(os.path.dirname(__file__), "..", "examples")


def shared_surface(name: str) -> np.ndarray:
    return np.load(os.path.join(EXAMPLES, f"{name}.npy"))


@pytest.fixture
def shared():
    return shared_surface
