"""Size distributions: number-weighted distributions of equivalent-sphere diameters.

Five kinds (:func:`size_distribution` reads them from a TOML table): a truncated Gaussian (the
paper's simulations), uniform, lognormal, a sieve-analysis table and spheroids with uniform axes
(the paper's sands). Each gives samples, moments <d^k> and its CDF.
"""

from __future__ import annotations

import numpy as np

from .._validate import check_int, check_real


def truncated_normal(n: int, mean: float, sd: float, truncation: float, rng) -> np.ndarray:
    """``n`` draws of N(mean, sd^2) kept within mean +- truncation * sd.

    A draw outside the interval is redrawn (and again, until all are inside), in index order
    from ``rng``, so a seed gives the same numbers for any caller: the paper protocol's diameters
    (:func:`gelgrain.protocols.diameters`, mean 1) and :class:`Gaussian` share this draw.

    Args:
        n (int): number of draws, >= 0.
        mean (float): parent mean [length].
        sd (float): parent standard deviation [length], >= 0 (0: all equal to mean).
        truncation (float): half-width of the kept interval in parent standard deviations.
        rng: a ``numpy.random.Generator`` (or a seed for ``numpy.random.default_rng``).
    """
    rng = np.random.default_rng(rng)
    d = rng.normal(mean, sd, n)
    if sd == 0:
        return d
    lo, hi = mean - truncation * sd, mean + truncation * sd
    bad = (d < lo) | (d > hi)
    while np.any(bad):
        d[bad] = rng.normal(mean, sd, int(bad.sum()))
        bad = (d < lo) | (d > hi)
    return d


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
    redrawn (the paper protocol's distribution; :func:`truncated_normal`, which
    :func:`gelgrain.protocols.diameters` draws too: the same numbers for mean 1).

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
        return truncated_normal(n, self.mean_, self.sd, self.truncation, rng)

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
