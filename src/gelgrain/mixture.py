"""Coated/uncoated mixtures: replacement draws and mass <-> number fraction conversion.

A mixture at coated number fraction alpha is made from an (uncoated) packing by giving exactly
``round(alpha * N)`` grains the type ``"coated"``. One *replacement draw* is a random permutation
``order`` of the grains (drawn from a seed); the coated grains at alpha are ``order[:round(alpha
N)]``. Draws at different alpha with the same seed are therefore nested (the coated set at 0.3
contains the one at 0.2), which is exactly the site-addition order of the Newman-Ziff sweep in
:mod:`gelgrain.analysis.percolation`; at each alpha the coated set is a uniformly random subset
of the right size, as in the paper's protocol ("we replace a certain number of non-coated sand
grains with coated grains until the number ratio of coated grains becomes alpha"). Independent
draws come from ``numpy.random.SeedSequence(seed).spawn``.

The experiments fix the *mass* fraction w of coated sand. With per-grain mean masses
m = rho * pi/6 * <d^3> (densities 2.62 g/cm^3 for the ordinary Tohoku silica sand and 2.26 g/cm^3
for the coated Kinetic Sand, Fujio et al.), the number fraction is

.. math::

    x = \\frac{w / m_c}{w / m_c + (1 - w) / m_u},

which for equal size distributions reduces to the density ratio: x = w rho_u / (w rho_u +
(1 - w) rho_c).
"""

from __future__ import annotations

import numpy as np

from ._validate import check_int, check_real, convert_array
from .packing import Packing, from_system

RHO_UNCOATED = 2.62  # g/cm^3, Tohoku Silica Sand No. 5 (Fujio et al.)
RHO_COATED = 2.26  # g/cm^3, Kinetic Sand (Fujio et al.)
COATED = "coated"
UNCOATED = "uncoated"


def check_alpha(alpha, name: str = "alpha") -> float:
    """Check that a fraction lies in [0, 1] and return it as float."""
    return check_real(alpha, name, low=0.0, high=1.0)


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


def _mean_d3(d, name: str) -> float:
    if d is None:
        return 1.0
    arr = np.atleast_1d(np.asarray(d, dtype=np.float64))
    arr = convert_array(arr, name, (None,))
    if arr.size == 0 or np.any(arr <= 0):
        raise ValueError(f"{name}: expected a positive diameter (or non-empty array of them)")
    return float(np.mean(arr**3))


def grain_mass_ratio(rho_uncoated: float = RHO_UNCOATED, rho_coated: float = RHO_COATED,
                     d_uncoated=None, d_coated=None) -> float:
    """Mean coated-grain mass over mean uncoated-grain mass, m_c / m_u [dimensionless].

    Args:
        rho_uncoated, rho_coated (float): material densities [mass/length^3] (any common unit).
        d_uncoated, d_coated: diameters [length] of each species (array of samples of the size
            distribution, or one mean diameter); None means equal distributions.
    """
    ru = check_real(rho_uncoated, "rho_uncoated", low=0.0, low_open=True)
    rc = check_real(rho_coated, "rho_coated", low=0.0, low_open=True)
    mu = ru * _mean_d3(d_uncoated, "d_uncoated")
    mc = rc * _mean_d3(d_coated, "d_coated")
    return mc / mu


def mass_to_number_fraction(w, rho_uncoated: float = RHO_UNCOATED,
                            rho_coated: float = RHO_COATED, d_uncoated=None, d_coated=None):
    """Coated number fraction x from the coated mass fraction w (scalar or array).

    Args:
        w: coated mass fraction(s) [dimensionless], in [0, 1].
        rho_uncoated, rho_coated, d_uncoated, d_coated: see :func:`grain_mass_ratio`.

    Example::

        >>> round(float(mass_to_number_fraction(0.5)), 4)  # 2.62 / (2.62 + 2.26)
        0.5369
    """
    r = grain_mass_ratio(rho_uncoated, rho_coated, d_uncoated, d_coated)
    w_arr = _fractions(w, "w")
    x = (w_arr / r) / (w_arr / r + (1.0 - w_arr))
    return x if np.ndim(w) else float(x)


def number_to_mass_fraction(x, rho_uncoated: float = RHO_UNCOATED,
                            rho_coated: float = RHO_COATED, d_uncoated=None, d_coated=None):
    """Coated mass fraction w from the coated number fraction x (inverse of
    :func:`mass_to_number_fraction`)."""
    r = grain_mass_ratio(rho_uncoated, rho_coated, d_uncoated, d_coated)
    x_arr = _fractions(x, "x")
    w = x_arr * r / (x_arr * r + (1.0 - x_arr))
    return w if np.ndim(x) else float(w)


def _fractions(v, name):
    arr = np.asarray(v, dtype=np.float64)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0) or np.any(arr > 1):
        raise ValueError(f"{name}: got {v!r}; expected fraction(s) in [0, 1]")
    return arr
