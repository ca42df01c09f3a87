"""Counter-based random numbers for the kernels: a uniform number from a tuple of integers.

The draw of a pair and step depends on (seed, step, i, j) only, not on the order in which a
list or a thread visits the pairs, so a run split into parts or run on another number of
threads breaks the same bonds.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._config import NJIT

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_G = np.uint64(0x9E3779B97F4A7C15)


@njit(**NJIT)
def _mix(x):
    x = (x ^ (x >> np.uint64(30))) * _M1
    x = (x ^ (x >> np.uint64(27))) * _M2
    return x ^ (x >> np.uint64(31))


@njit(**NJIT)
def pair_uniform(seed, step, a, b):
    """Uniform number in [0, 1) from (seed, step, a, b) (splitmix64 chain), symmetric if a < b."""
    x = _mix(np.uint64(seed) + _G)
    x = _mix(x ^ (np.uint64(step) * _G))
    x = _mix(x ^ (np.uint64(a) + _G))
    x = _mix(x ^ (np.uint64(b) * _M1))
    return np.float64(x >> np.uint64(11)) * (1.0 / 9007199254740992.0)
