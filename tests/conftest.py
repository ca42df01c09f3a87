import numpy as np
import pytest

from gelgrain import Box, Packing


def make_random(n=200, phi=0.6, seed=0, frac_coated=0.5, tilt=(0.0, 0.0, 0.0),
                aspect=(1.0, 1.0, 1.0)):
    """Random polydisperse configuration with overlaps and coated grains."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.8, 1.2, n)
    vol = np.pi / 6 * np.sum(d**3)
    a = np.asarray(aspect, float)
    L = (vol / phi / np.prod(a)) ** (1 / 3) * a
    box = Box(L[0], L[1], L[2], *tilt)
    frac = rng.random((n, 3)) - 0.5
    pos = frac @ box.to_matrix().T
    typeid = (rng.random(n) < frac_coated).astype(np.int64)
    return Packing(box, pos, d, typeid)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def random_packing():
    return make_random()
