import os

import numpy as np
import pytest

SHARED = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "surfaces")


def shared_surface(name: str) -> np.ndarray:
    path = os.path.join(SHARED, f"{name}.npy")
    if not os.path.exists(path):
        pytest.skip(f"shared surface {path} not present")
    return np.load(path)


@pytest.fixture
def shared():
    return shared_surface
