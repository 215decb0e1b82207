import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from tensegrity_mj.model.design import Design  # noqa: E402


@pytest.fixture(scope="session")
def paper_design():
    return Design.paper()


@pytest.fixture(scope="session")
def other_design():
    # S0 != D0 here (1.77 m vs 3.63 m), so checks at q0 cannot pass by the α = δ = 60° coincidence
    return Design.from_degrees(45.0, 40.0)


def random_q(rng, n=None, scale=0.3, z=3.5):
    """Poses around the prestress region: angles in a ±0.3 rad ball (ψ about 300°)."""
    shape = (6,) if n is None else (n, 6)
    q = rng.normal(size=shape) * scale
    q[..., 0] += math.radians(300.0)
    q[..., 5] += z
    return q


@pytest.fixture
def rng():
    return np.random.default_rng(20240611)
