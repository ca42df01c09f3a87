"""Coated grains in a packing: replacement draws.

A mixture at coated number fraction alpha is made from an (uncoated) packing by giving exactly
``round(alpha * N)`` grains the type ``"coated"``. One *replacement draw* is a random permutation
``order`` of the grains (drawn from a seed); the coated grains at alpha are ``order[:round(alpha
N)]``. Draws at different alpha with the same seed are therefore nested (the coated set at 0.3
contains the one at 0.2), which is exactly the site-addition order of the Newman-Ziff sweep in
:mod:`gelgrain.analysis.percolation`; at each alpha the coated set is a uniformly random subset
of the right size, as in the paper's protocol ("we replace a certain number of non-coated sand
grains with coated grains until the number ratio of coated grains becomes alpha"). Independent
draws come from ``numpy.random.SeedSequence(seed).spawn``.
"""

from __future__ import annotations

import numpy as np

from .._validate import check_int, convert_array
from ..packing import Packing, from_system
from .fractions import check_alpha

COATED = "coated"
UNCOATED = "uncoated"


def n_coated(n: int, alpha: float) -> int:
    """Number of coated grains at number fraction alpha: ``round(alpha * n)`` (half to even)."""
    n = check_int(n, "n", low=0)
    alpha = check_alpha(alpha)
    return round(alpha * n)


def replacement_seeds(seed, n_draws: int) -> list:
    """``n_draws`` independent child seeds (``numpy.random.SeedSequence``) of ``seed``.

    Args:
        seed: an int, a sequence of ints or a SeedSequence.
        n_draws (int): number of independent replacement draws, >= 1.
    """
    n_draws = check_int(n_draws, "n_draws", low=1)
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return ss.spawn(n_draws)


def replacement_order(n: int, seed) -> np.ndarray:
    """The order in which grains are replaced by coated ones: a random permutation (N,) int64.

    Args:
        n (int): number of grains.
        seed: anything ``numpy.random.default_rng`` accepts (int, SeedSequence...).
    """
    n = check_int(n, "n", low=0)
    return np.random.default_rng(seed).permutation(n).astype(np.int64)


def coated_mask(n: int, alpha: float, seed=None, order=None) -> np.ndarray:
    """(N,) bool mask with exactly round(alpha N) True entries: the first of ``order``.

    Args:
        n (int): number of grains.
        alpha (float): coated number fraction [dimensionless], in [0, 1].
        seed: seed of the replacement draw (used when ``order`` is None).
        order: (N,) permutation of 0..N-1 (see :func:`replacement_order`).
    """
    n = check_int(n, "n", low=0)
    k = n_coated(n, alpha)
    if order is None:
        order = replacement_order(n, seed)
    else:
        order = convert_array(order, "order", (n,), dtype=np.int64)
        if n and not np.array_equal(np.sort(order), np.arange(n)):
            raise ValueError("order: expected a permutation of 0..N-1")
    mask = np.zeros(n, bool)
    mask[order[:k]] = True
    return mask


def coat(system, alpha: float, seed=None, order=None) -> Packing:
    """A copy of ``system`` where exactly round(alpha N) grains have the type ``"coated"``.

    Every other grain gets the type ``"uncoated"``; positions and diameters are unchanged
    (the paper replaces grains in a fixed packing). The draw and alpha are recorded in the
    metadata under ``"mixture"``.

    Args:
        system: a Packing (or anything :func:`gelgrain.packing.from_system` accepts).
        alpha (float): coated number fraction [dimensionless], in [0, 1].
        seed: seed of the replacement draw (ignored when ``order`` is given).
        order: (N,) replacement order (see :func:`replacement_order`).

    Example::

        >>> from gelgrain.box import Box
        >>> p = Packing(Box.cube(5.0), np.zeros((10, 3)), np.ones(10))
        >>> int(coat(p, 0.3, seed=1).coated.sum())
        3
    """
    p = from_system(system)
    alpha = check_alpha(alpha)
    mask = coated_mask(p.n, alpha, seed=seed, order=order)
    types = tuple(p.types)
    if COATED not in types:
        types = (*types, COATED)
    if UNCOATED not in types:
        types = (UNCOATED, *types)
    typeid = np.where(mask, types.index(COATED), types.index(UNCOATED)).astype(np.int64)
    q = p.replace(typeid=typeid, types=types)
    seed_repr = None
    if isinstance(seed, np.random.SeedSequence):
        seed_repr = {"entropy": str(seed.entropy), "spawn_key": list(seed.spawn_key)}
    elif seed is not None:
        seed_repr = seed
    q.metadata["mixture"] = {"alpha": alpha, "n_coated": int(mask.sum()), "seed": seed_repr}
    return q
