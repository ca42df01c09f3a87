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
    return convert_weighted(w, (r, 1.0), (1.0, 1.0), name="w")


def number_to_mass_fraction(x, rho_uncoated: float = RHO_UNCOATED,
                            rho_coated: float = RHO_COATED, d_uncoated=None, d_coated=None):
    """Coated mass fraction w from the coated number fraction x (inverse of
    :func:`mass_to_number_fraction`)."""
    r = grain_mass_ratio(rho_uncoated, rho_coated, d_uncoated, d_coated)
    return convert_weighted(x, (1.0, 1.0), (r, 1.0), name="x")


def _fractions(v, name):
    arr = np.asarray(v, dtype=np.float64)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0) or np.any(arr > 1):
        raise ValueError(f"{name}: got {v!r}; expected fraction(s) in [0, 1]")
    return arr


# ---------------------------------------------------------------------------------------------
# Fractions: number <-> volume <-> mass, in one place
# ---------------------------------------------------------------------------------------------

FRACTIONS = ("number", "volume", "mass")


def check_fraction_kind(kind, name: str = "fraction") -> str:
    """Check a fraction kind (``"number"``, ``"volume"`` or ``"mass"``) and return it."""
    k = str(kind).strip().lower()
    if k not in FRACTIONS:
        raise ValueError(f"{name}: got {kind!r}; expected one of {FRACTIONS}")
    return k


def convert_weighted(alpha, w_from, w_to, name: str = "alpha"):
    """Convert a coated fraction between two bases given the per-grain weights of each.

    A fraction in a basis with mean per-grain weights (w_c, w_u) (1 for number, <V> for volume,
    rho <V> for mass) corresponds to the number fraction x = (a / w_c) / (a / w_c + (1 - a) /
    w_u); the target fraction is then x w'_c / (x w'_c + (1 - x) w'_u). Scalars give floats,
    arrays arrays.

    Args:
        alpha: coated fraction(s) in the source basis [dimensionless], in [0, 1].
        w_from, w_to: (coated, uncoated) mean per-grain weights of the source and target bases
            (any units; only each pair's ratio matters), > 0.
        name (str): argument name used in error messages.
    """
    a = _fractions(alpha, name)
    fc, fu = (check_real(v, f"{name} weights", low=0.0, low_open=True) for v in w_from)
    tc, tu = (check_real(v, f"{name} weights", low=0.0, low_open=True) for v in w_to)
    x = (a / fc) / (a / fc + (1.0 - a) / fu)
    out = x * tc / (x * tc + (1.0 - x) * tu)
    return float(out) if np.ndim(out) == 0 else out


# ---------------------------------------------------------------------------------------------
# Size distributions (number-weighted distributions of equivalent-sphere diameters)
# ---------------------------------------------------------------------------------------------

def _power_integral(a, b, p):
    """int_a^b x^p dx (elementwise; p may be -1)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    if abs(p + 1.0) < 1e-12:
        return np.log(b / a)
    return (b ** (p + 1.0) - a ** (p + 1.0)) / (p + 1.0)


def _uniform_power_moment(lo: float, hi: float, p: float) -> float:
    """<x^p> of the uniform distribution on [lo, hi] (0 < lo <= hi)."""
    if hi == lo:
        return lo**p
    return float(_power_integral(lo, hi, p) / (hi - lo))


def equivalent_diameter(short, long):
    """Equivalent-sphere diameter of a spheroid with axes ``long`` and ``short`` (twice).

    Model: a grain is a spheroid whose symmetry axis has length ``long`` and whose two other axes
    have length ``short`` (prolate when long > short); its volume pi/6 * long * short^2 equals
    that of a sphere of diameter d_eq = (long * short^2)^(1/3).

    Args:
        short, long: axis lengths [length] (full lengths, not semi-axes), > 0.
    """
    s = np.asarray(short, dtype=np.float64)
    lg = np.asarray(long, dtype=np.float64)
    if not (np.all(np.isfinite(s)) and np.all(np.isfinite(lg))) or np.any(s <= 0) or np.any(
            lg <= 0):
        raise ValueError("short, long: expected positive finite axis lengths")
    d = np.cbrt(lg * s * s)
    return float(d) if d.ndim == 0 else d


class SizeDistribution:
    """Base class: a number-weighted distribution of grain diameters [length].

    Subclasses implement ``sample(n, rng)``, ``moment(k)`` (<d^k>), ``cdf(x)`` and
    ``to_dict()``. Lengths are in any unit (the presets use mm); a draw for a packing rescales
    all diameters together, so only ratios matter.
    """

    kind = "base"

    def sample(self, n: int, rng) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def moment(self, k: float) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def cdf(self, x):  # pragma: no cover - abstract
        raise NotImplementedError

    @property
    def mean(self) -> float:
        """Mean diameter <d> [length]."""
        return self.moment(1.0)

    @property
    def cv(self) -> float:
        """Coefficient of variation std(d) / <d> [dimensionless]."""
        m = self.mean
        return float(np.sqrt(max(self.moment(2.0) - m * m, 0.0)) / m)

    @property
    def mean_volume(self) -> float:
        """Mean grain volume pi/6 <d^3> [length^3]."""
        return float(np.pi / 6.0 * self.moment(3.0))

    def to_dict(self) -> dict:  # pragma: no cover - abstract
        raise NotImplementedError

    def describe(self) -> str:
        """One line: kind, parameters, mean and CV."""
        pars = ", ".join(f"{k} = {v}" for k, v in self.to_dict().items() if k != "kind")
        return f"{self.kind} ({pars}): <d> = {self.mean:.4g}, CV = {self.cv:.3f}"


def _pos(v, name, where):
    try:
        return check_real(v, f"{where}: {name}", low=0.0, low_open=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{exc} (sizes must be positive)") from None


class Gaussian(SizeDistribution):
    """Truncated Gaussian: parent N(mean, (cv mean)^2), values outside mean +- truncation * sd
    redrawn (the paper protocol's distribution; :func:`gelgrain.protocols.diameters` draws the
    same numbers for mean 1).

    ``cv`` is the parent's CV; the realised CV (property ``cv``) is slightly smaller (0.96 cv at
    truncation 2.5). Raises ValueError when the truncation cannot honour the CV with positive
    diameters, i.e. when mean (1 - truncation cv) <= 0 (cv >= 1 / truncation).

    Args:
        mean (float): mean diameter [length], > 0.
        cv (float): parent std / mean [dimensionless], >= 0.
        truncation (float): half-width of the kept interval in parent standard deviations, > 0.
    """

    kind = "gaussian"

    def __init__(self, mean: float, cv: float, truncation: float = 2.5):
        self.mean_ = _pos(mean, "mean", "gaussian")
        self.cv_ = check_real(cv, "gaussian: cv", low=0.0)
        self.truncation = check_real(truncation, "gaussian: truncation", low=0.0, low_open=True)
        if self.cv_ * self.truncation >= 1.0:
            low = self.mean_ * (1 - self.cv_ * self.truncation)
            raise ValueError(
                f"gaussian: cv = {self.cv_} with truncation at {self.truncation} sd gives a lower "
                f"cut mean * (1 - truncation * cv) = {low:g} <= 0; "
                "the truncation cannot honour this CV with positive sizes (expected "
                f"cv < 1 / truncation = {1 / self.truncation:.4g})")

    @property
    def sd(self) -> float:
        return self.cv_ * self.mean_

    @property
    def bounds(self) -> tuple[float, float]:
        t = self.truncation * self.sd
        return self.mean_ - t, self.mean_ + t

    def sample(self, n, rng):
        n = check_int(n, "n", low=0)
        rng = np.random.default_rng(rng)
        d = rng.normal(self.mean_, self.sd, n)
        if self.sd == 0:
            return d
        lo, hi = self.mean_ - self.truncation * self.sd, self.mean_ + self.truncation * self.sd
        bad = (d < lo) | (d > hi)
        while np.any(bad):
            d[bad] = rng.normal(self.mean_, self.sd, int(bad.sum()))
            bad = (d < lo) | (d > hi)
        return d

    def _frozen(self):
        from scipy import stats

        return stats.truncnorm(-self.truncation, self.truncation, loc=self.mean_, scale=self.sd)

    def moment(self, k):
        if self.sd == 0:
            return self.mean_**k
        return float(self._frozen().expect(lambda x: x**k))

    def cdf(self, x):
        if self.sd == 0:
            return (np.asarray(x, float) >= self.mean_).astype(float)
        return self._frozen().cdf(x)

    def to_dict(self):
        return {"kind": self.kind, "mean": self.mean_, "cv": self.cv_,
                "truncation": self.truncation}


class Uniform(SizeDistribution):
    """Uniform diameters on [low, high] [length], 0 < low <= high."""

    kind = "uniform"

    def __init__(self, low: float, high: float):
        self.low = _pos(low, "low", "uniform")
        self.high = _pos(high, "high", "uniform")
        if self.high < self.low:
            raise ValueError(f"uniform: high = {high} < low = {low}; expected low <= high")

    def sample(self, n, rng):
        n = check_int(n, "n", low=0)
        return self.low + (self.high - self.low) * np.random.default_rng(rng).random(n)

    def moment(self, k):
        return _uniform_power_moment(self.low, self.high, k)

    def cdf(self, x):
        x = np.asarray(x, float)
        if self.high == self.low:
            return (x >= self.low).astype(float)
        return np.clip((x - self.low) / (self.high - self.low), 0.0, 1.0)

    def to_dict(self):
        return {"kind": self.kind, "low": self.low, "high": self.high}


class LogNormal(SizeDistribution):
    """Lognormal diameters with the given mean and CV: sigma^2 = ln(1 + cv^2),
    mu = ln(mean) - sigma^2 / 2.

    Args:
        mean (float): mean diameter [length], > 0.
        cv (float): std / mean [dimensionless], > 0.
    """

    kind = "lognormal"

    def __init__(self, mean: float, cv: float):
        self.mean_ = _pos(mean, "mean", "lognormal")
        self.cv_ = check_real(cv, "lognormal: cv", low=0.0, low_open=True)
        self.sigma = float(np.sqrt(np.log1p(self.cv_**2)))
        self.mu = float(np.log(self.mean_) - 0.5 * self.sigma**2)

    def sample(self, n, rng):
        n = check_int(n, "n", low=0)
        return np.random.default_rng(rng).lognormal(self.mu, self.sigma, n)

    def moment(self, k):
        return float(np.exp(k * self.mu + 0.5 * (k * self.sigma) ** 2))

    def cdf(self, x):
        from scipy import stats

        return stats.lognorm(s=self.sigma, scale=np.exp(self.mu)).cdf(x)

    def to_dict(self):
        return {"kind": self.kind, "mean": self.mean_, "cv": self.cv_}


class Sieve(SizeDistribution):
    """A table from sieve analysis: cumulative passing fraction vs sieve opening.

    ``passing[i]`` is the fraction of the sample that passes the sieve of opening ``sizes[i]``;
    between sieves the cumulative curve is linear in d (a constant density per bin). Sieve
    passing is by mass (``basis = "mass"``, the usual case): the number density is then the mass
    density divided by d^3 (grain mass ~ d^3). ``basis = "number"`` reads the table as number
    fractions. The first passing value must be 0 and the last 1 (fractions, not percent).

    Args:
        sizes: (K,) increasing sieve openings [length], > 0, K >= 2.
        passing: (K,) nondecreasing cumulative passing fractions [dimensionless], 0 ... 1.
        basis (str): ``"mass"`` or ``"number"``.
    """

    kind = "sieve"

    def __init__(self, sizes, passing, basis: str = "mass"):
        s = np.asarray(sizes, dtype=np.float64)
        f = np.asarray(passing, dtype=np.float64)
        if s.ndim != 1 or s.size < 2 or f.shape != s.shape:
            raise ValueError(f"sieve: sizes and passing must be 1D of equal length >= 2; got "
                             f"shapes {s.shape} and {f.shape}")
        if not np.all(np.isfinite(s)) or np.any(s <= 0):
            raise ValueError(f"sieve: sizes = {s.tolist()}; expected positive sizes")
        if np.any(np.diff(s) <= 0):
            raise ValueError(f"sieve: sizes = {s.tolist()}; expected strictly increasing")
        if not np.all(np.isfinite(f)) or np.any(f < 0) or np.any(f > 1) or np.any(np.diff(f) < 0):
            raise ValueError(f"sieve: passing = {f.tolist()}; expected nondecreasing fractions "
                             "in [0, 1] (not percent)")
        if f[0] != 0 or f[-1] != 1:
            raise ValueError(f"sieve: passing = {f.tolist()}; expected 0 at the finest and 1 at "
                             "the coarsest sieve")
        if basis not in ("mass", "number"):
            raise ValueError(f"sieve: basis = {basis!r}; expected 'mass' or 'number'")
        self.sizes, self.passing, self.basis = s, f, basis
        self._q = -3.0 if basis == "mass" else 0.0
        self._c = np.diff(f) / np.diff(s)  # density of the table's basis per bin
        self._w = self._c * _power_integral(s[:-1], s[1:], self._q)  # number weight per bin
        self._cum = np.concatenate([[0.0], np.cumsum(self._w)])

    def moment(self, k):
        num = np.sum(self._c * _power_integral(self.sizes[:-1], self.sizes[1:], self._q + k))
        return float(num / self._cum[-1])

    def cdf(self, x):
        x = np.clip(np.asarray(x, float), self.sizes[0], self.sizes[-1])
        b = np.clip(np.searchsorted(self.sizes, x, side="right") - 1, 0, self._w.size - 1)
        part = self._c[b] * _power_integral(self.sizes[b], x, self._q)
        return (self._cum[b] + part) / self._cum[-1]

    def sample(self, n, rng):
        n = check_int(n, "n", low=0)
        u = np.random.default_rng(rng).random(n) * self._cum[-1]
        b = np.clip(np.searchsorted(self._cum, u, side="right") - 1, 0, self._w.size - 1)
        b = np.where(self._w[b] > 0, b, np.searchsorted(self._cum, u, side="left") - 1)
        b = np.clip(b, 0, self._w.size - 1)
        r = (u - self._cum[b]) / np.where(self._c[b] > 0, self._c[b], 1.0)
        a = self.sizes[b]
        p = self._q + 1.0
        if abs(p) < 1e-12:
            x = a * np.exp(r)
        else:
            x = (a**p + p * r) ** (1.0 / p)
        return np.clip(x, self.sizes[b], self.sizes[b + 1])

    def to_dict(self):
        return {"kind": self.kind, "sizes": self.sizes.tolist(), "passing": self.passing.tolist(),
                "basis": self.basis}


class Spheroid(SizeDistribution):
    """Equivalent-sphere diameters of spheroids with independent uniform axes.

    Short axis s ~ U(short), long axis l ~ U(long), independent; d_eq = (l s^2)^(1/3) (the
    sphere with the spheroid's volume pi/6 l s^2, see :func:`equivalent_diameter`). Where the
    ranges overlap a draw may have l < s: that grain is an oblate spheroid of the same volume
    formula (no rejection, so the axis marginals stay the stated uniform ranges).
    Moments are exact: <d^k> = <l^(k/3)> <s^(2k/3)>.

    Args:
        short, long: (low, high) ranges of the short and long axis lengths [length], > 0.
    """

    kind = "spheroid"

    def __init__(self, short, long):
        self.short = tuple(_range(short, "short"))
        self.long = tuple(_range(long, "long"))

    def sample(self, n, rng):
        n = check_int(n, "n", low=0)
        u = np.random.default_rng(rng).random((n, 2))
        (s0, s1), (l0, l1) = self.short, self.long
        return np.cbrt((l0 + (l1 - l0) * u[:, 1]) * (s0 + (s1 - s0) * u[:, 0]) ** 2)

    def moment(self, k):
        return (_uniform_power_moment(*self.long, k / 3.0)
                * _uniform_power_moment(*self.short, 2.0 * k / 3.0))

    def cdf(self, x, nodes: int = 4001):
        x = np.atleast_1d(np.asarray(x, float))
        (s0, s1), (l0, l1) = self.short, self.long
        s = np.linspace(s0, s1, nodes)
        lim = x[:, None] ** 3 / s[None, :] ** 2
        fl = np.clip((lim - l0) / (l1 - l0), 0.0, 1.0) if l1 > l0 else (lim >= l0).astype(float)
        out = np.trapezoid(fl, s, axis=1) / (s1 - s0) if s1 > s0 else fl[:, 0]
        return out

    def to_dict(self):
        return {"kind": self.kind, "short": list(self.short), "long": list(self.long)}


def _range(v, name):
    try:
        lo, hi = (float(x) for x in v)
    except (TypeError, ValueError):
        raise ValueError(f"spheroid: {name} = {v!r}; expected a (low, high) pair") from None
    lo, hi = _pos(lo, f"{name} low", "spheroid"), _pos(hi, f"{name} high", "spheroid")
    if hi < lo:
        raise ValueError(f"spheroid: {name} = {v!r}; expected low <= high")
    return lo, hi


_DISTRIBUTIONS = {c.kind: c for c in (Gaussian, Uniform, LogNormal, Sieve, Spheroid)}


def _eq_dist(a: SizeDistribution, b: SizeDistribution) -> bool:
    return a.to_dict() == b.to_dict()


def size_distribution(spec) -> SizeDistribution:
    """A size distribution from a dict (TOML table) or an existing instance.

    Keys: ``kind`` = ``"gaussian"`` (mean, cv, truncation = 2.5), ``"uniform"`` (low, high),
    ``"lognormal"`` (mean, cv), ``"sieve"`` (sizes, passing, basis = "mass") or ``"spheroid"``
    (short = [low, high], long = [low, high]). Lengths in any unit common to the mixture.
    """
    if isinstance(spec, SizeDistribution):
        return spec
    if not isinstance(spec, dict):
        raise ValueError(f"sizes: got {spec!r}; expected a table with a 'kind' key")
    d = dict(spec)
    kind = d.pop("kind", None)
    if kind not in _DISTRIBUTIONS:
        raise ValueError(f"sizes: kind = {kind!r}; expected one of {sorted(_DISTRIBUTIONS)}")
    try:
        return _DISTRIBUTIONS[kind](**d)
    except TypeError as exc:
        raise ValueError(f"sizes ({kind}): {exc}") from None


# ---------------------------------------------------------------------------------------------
# Species, mixtures and presets
# ---------------------------------------------------------------------------------------------

class Species:
    """One sand: a name, a material density and a size distribution.

    Args:
        name (str): label.
        density (float): material density [mass/length^3] (presets: g/cm^3), > 0.
        sizes: a :class:`SizeDistribution` or its dict (see :func:`size_distribution`).
    """

    def __init__(self, name: str, density: float, sizes):
        self.name = str(name)
        try:
            self.density = check_real(density, f"species {self.name!r}: density", low=0.0,
                                      low_open=True)
        except (TypeError, ValueError) as exc:
            raise ValueError(str(exc)) from None
        self.sizes = size_distribution(sizes)

    def to_dict(self) -> dict:
        return {"name": self.name, "density": self.density, "sizes": self.sizes.to_dict()}

    def __eq__(self, other):
        return isinstance(other, Species) and self.to_dict() == other.to_dict()

    def __repr__(self):
        return f"Species({self.name!r}, {self.density!r}, {self.sizes.to_dict()!r})"


class MixtureDraw:
    """The result of :meth:`Mixture.draw`: per-grain diameters and species before packing.

    Attributes:
        diameters: (N,) float64 diameters [length], rescaled to mean exactly 1.
        coated: (N,) bool coated grains; typeid: (N,) int64 (0 uncoated, 1 coated).
        types: ("uncoated", "coated").
        n_coated (int): number of coated grains, round(x N) with x the target number fraction.
        target (dict): target fraction in each basis (from the distributions' moments).
        realised (dict): realised fractions of this draw's grains in each basis.
        scale (float): length unit of the mixture's distributions per packing length unit.
    """

    def __init__(self, diameters, coated, target, realised, scale):
        self.diameters = diameters
        self.coated = coated
        self.typeid = coated.astype(np.int64)
        self.types = (UNCOATED, COATED)
        self.n_coated = int(coated.sum())
        self.target = target
        self.realised = realised
        self.scale = scale


class Mixture:
    """Two species, ordinary (``uncoated``) and coated sand, each its own sizes and density.

    Fractions of coated grains can be given as ``"number"``, ``"volume"`` or ``"mass"``
    fraction; conversions use the distributions' exact moments: per-grain weights are 1
    (number), <d^3> (volume) and rho <d^3> (mass).

    Args:
        name (str): label.
        uncoated, coated: :class:`Species` or their dicts (name, density, sizes).
        description (str): free text (how the distributions were derived).
    """

    def __init__(self, name: str, uncoated, coated, description: str = ""):
        self.name = str(name)
        self.uncoated = uncoated if isinstance(uncoated, Species) else _species(uncoated,
                                                                                "uncoated")
        self.coated = coated if isinstance(coated, Species) else _species(coated, "coated")
        self.description = str(description)

    # -------------------------------------------------------------- construction
    @classmethod
    def from_dict(cls, d: dict, name: str | None = None) -> Mixture:
        """From a dict with tables ``uncoated`` and ``coated`` (and optional ``name``,
        ``description``); a top-level ``mixture`` table is accepted too."""
        d = d.get("mixture", d)
        bad = set(d) - {"name", "description", "uncoated", "coated"}
        if bad:
            raise ValueError(f"mixture: unknown key(s) {sorted(bad)}; expected name, "
                             "description, uncoated, coated")
        for key in ("uncoated", "coated"):
            if key not in d:
                raise ValueError(f"mixture: missing table [{key}] (name, density, sizes)")
        return cls(d.get("name", name or "custom"), d["uncoated"], d["coated"],
                   d.get("description", ""))

    @classmethod
    def from_toml(cls, path) -> Mixture:
        """Read a TOML file (see :meth:`from_dict`); errors name the file."""
        import tomllib
        from pathlib import Path

        path = Path(path)
        try:
            with open(path, "rb") as fh:
                raw = tomllib.load(fh)
        except FileNotFoundError:
            raise FileNotFoundError(f"mixture: {str(path)!r} does not exist") from None
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"mixture: {path} is not valid TOML ({exc})") from exc
        try:
            return cls.from_dict(raw, name=path.stem)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None

    def to_dict(self) -> dict:
        return {"name": self.name, "description": self.description,
                "uncoated": self.uncoated.to_dict(), "coated": self.coated.to_dict()}

    def __repr__(self):
        return f"Mixture.from_dict({self.to_dict()!r})"

    def __eq__(self, other):
        return isinstance(other, Mixture) and self.to_dict() == other.to_dict()

    # -------------------------------------------------------------- properties
    @property
    def equal_sizes(self) -> bool:
        """True if both species have the same size distribution (replacement is size-neutral)."""
        return _eq_dist(self.uncoated.sizes, self.coated.sizes)

    @property
    def equal(self) -> bool:
        """True if sizes and densities are equal (all three fractions coincide)."""
        return self.equal_sizes and self.uncoated.density == self.coated.density

    def weights(self, kind: str) -> tuple[float, float]:
        """(coated, uncoated) mean per-grain weight in a basis: 1, <d^3> or rho <d^3>."""
        kind = check_fraction_kind(kind)
        if kind == "number":
            return 1.0, 1.0
        vc, vu = self.coated.sizes.moment(3.0), self.uncoated.sizes.moment(3.0)
        if kind == "volume":
            return vc, vu
        return self.coated.density * vc, self.uncoated.density * vu

    def convert(self, alpha, frm: str = "number", to: str = "mass"):
        """Coated fraction(s) ``alpha`` in basis ``frm`` expressed in basis ``to``.

        Example::

            >>> m = preset("experiment")
            >>> round(m.convert(0.6, "mass", "number"), 3)
            0.759
        """
        frm = check_fraction_kind(frm, "frm (fraction)")
        to = check_fraction_kind(to, "to (fraction)")
        return convert_weighted(alpha, self.weights(frm), self.weights(to), name=f"alpha_{frm}")

    def fractions(self, alpha, kind: str = "number") -> dict:
        """The coated fraction ``alpha`` (basis ``kind``) in all three bases."""
        return {k: self.convert(alpha, kind, k) for k in FRACTIONS}

    def realised(self, diameters, coated) -> dict:
        """Realised coated fractions of a set of grains: number, volume (sum d^3) and mass
        (sum rho d^3).

        Args:
            diameters: (N,) diameters [length] (any common scale).
            coated: (N,) bool mask.
        """
        d = np.asarray(diameters, float)
        c = np.asarray(coated, bool)
        v = d**3
        vc, vu = float(v[c].sum()), float(v[~c].sum())
        mc, mu = self.coated.density * vc, self.uncoated.density * vu
        n = d.size
        return {"number": float(c.sum()) / n if n else 0.0,
                "volume": vc / (vc + vu) if vc + vu > 0 else 0.0,
                "mass": mc / (mc + mu) if mc + mu > 0 else 0.0}

    # -------------------------------------------------------------- drawing
    def draw(self, n: int, alpha: float, fraction: str = "number", size_seed=0, order=None,
             order_seed=None) -> MixtureDraw:
        """Species and diameters of ``n`` grains before packing.

        The coated count is round(x n) with x the number fraction equivalent (from the
        distributions' moments) of the target ``alpha``; the coated grains are the first of
        ``order`` (a permutation, default :func:`replacement_order` of ``order_seed``), so draws
        at increasing alpha with one order are nested. Sizes: when both species have the same
        distribution, all n diameters come from one stream ``default_rng(size_seed)`` (so the
        diameters do not depend on alpha and equal :func:`gelgrain.protocols.diameters` for the
        ``equal`` preset); otherwise each species draws its own grains from an independent
        child stream of ``size_seed``. All diameters are then divided by their mean (the
        packing's length unit is the mixture's mean diameter).

        Args:
            n (int): grains, >= 2.
            alpha (float): target coated fraction [dimensionless] in [0, 1].
            fraction (str): basis of ``alpha``: number, volume or mass.
            size_seed: seed of the size streams (int or SeedSequence).
            order: optional (n,) permutation.
            order_seed: seed of the order when ``order`` is None.
        """
        n = check_int(n, "n", low=2)
        fraction = check_fraction_kind(fraction)
        alpha = check_alpha(alpha, f"alpha ({fraction} fraction)")
        x = self.convert(alpha, fraction, "number")
        mask = coated_mask(n, x, seed=order_seed, order=order)
        k = int(mask.sum())
        if self.equal_sizes:
            d = self.uncoated.sizes.sample(n, np.random.default_rng(size_seed))
        else:
            ss = size_seed if isinstance(size_seed, np.random.SeedSequence) else \
                np.random.SeedSequence(size_seed)
            su, sc = ss.spawn(2)
            d = np.empty(n)
            d[~mask] = self.uncoated.sizes.sample(n - k, np.random.default_rng(su))
            d[mask] = self.coated.sizes.sample(k, np.random.default_rng(sc))
        scale = float(d.mean())
        d = d / scale
        return MixtureDraw(d, mask, self.fractions(alpha, fraction), self.realised(d, mask),
                           scale)

    def describe(self) -> str:
        """Markdown lines describing both species and the conversion at a few fractions."""
        L = [f"Mixture `{self.name}`" + (f": {self.description}" if self.description else "")]
        for role, s in (("uncoated", self.uncoated), ("coated", self.coated)):
            L.append(f"- {role}: {s.name}, density {s.density:g}, sizes {s.sizes.describe()}")
        r = self.coated.sizes.moment(3.0) / self.uncoated.sizes.moment(3.0)
        L.append(f"- <d^3>_coated / <d^3>_uncoated = {r:.4f}; mass fraction 0.3 / 0.5 / 0.6 = "
                 "number fraction " + " / ".join(f"{self.convert(w, 'mass', 'number'):.3f}"
                                                 for w in (0.3, 0.5, 0.6)))
        return "\n".join(L)


def _species(d, role) -> Species:
    if not isinstance(d, dict):
        raise ValueError(f"mixture: [{role}] must be a table (name, density, sizes); got {d!r}")
    bad = set(d) - {"name", "density", "sizes"}
    if bad:
        raise ValueError(f"mixture [{role}]: unknown key(s) {sorted(bad)}; expected name, "
                         "density, sizes")
    for key in ("density", "sizes"):
        if key not in d:
            raise ValueError(f"mixture [{role}]: missing {key!r}")
    return Species(d.get("name", role), d["density"], d["sizes"])


#: the paper's samples (Fujio et al., Methods): axis ranges [mm] and densities [g/cm^3]
TOHOKU_AXES_MM = {"short": (0.08, 0.35), "long": (0.23, 0.55)}
KINETIC_AXES_MM = {"short": (0.09, 0.29), "long": (0.16, 0.41)}

_EXPERIMENT_DESCRIPTION = (
    "the two sands of the paper's experiments. Each grain is a spheroid with independent short "
    "and long axes drawn uniformly over the stated ranges (Tohoku Silica Sand No. 5: short "
    "0.08-0.35 mm, long 0.23-0.55 mm, 2.62 g/cm^3; Kinetic Sand, coated: short 0.09-0.29 mm, "
    "long 0.16-0.41 mm, 2.26 g/cm^3) and enters the simulation as the sphere of equal volume, "
    "d_eq = (long * short^2)^(1/3); the diameters of each packing are divided by their mean "
    "(length unit = the mixture's mean diameter)")


def preset(name: str) -> Mixture:
    """A named mixture: ``"experiment"`` (the paper's two sands) or ``"equal"`` (the paper's
    simulation: one Gaussian, mean 1, CV 0.2, truncated at 2.5 sd, equal densities)."""
    if name == "experiment":
        return Mixture("experiment",
                       Species("Tohoku Silica Sand No. 5", RHO_UNCOATED,
                               Spheroid(**TOHOKU_AXES_MM)),
                       Species("Kinetic Sand (coated)", RHO_COATED, Spheroid(**KINETIC_AXES_MM)),
                       _EXPERIMENT_DESCRIPTION)
    if name == "equal":
        g = Gaussian(1.0, 0.2, 2.5)
        return Mixture("equal", Species("grain", 1.0, g), Species("coated grain", 1.0, g),
                       "the paper's simulation: one Gaussian size distribution (mean 1, CV 0.2, "
                       "truncated at 2.5 sd) and equal densities for both species")
    raise ValueError(f"mixture: got {name!r}; expected one of {PRESETS} or a .toml file")


PRESETS = ("experiment", "equal")


def get_mixture(spec) -> Mixture:
    """A :class:`Mixture` from an instance, a preset name, a dict or a TOML file path."""
    if isinstance(spec, Mixture):
        return spec
    if isinstance(spec, dict):
        return Mixture.from_dict(spec)
    s = str(spec)
    if s in PRESETS:
        return preset(s)
    if s.lower().endswith(".toml"):
        return Mixture.from_toml(s)
    raise ValueError(f"mixture: got {spec!r}; expected one of {PRESETS} or a .toml file")
