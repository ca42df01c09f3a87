"""Two species, ordinary and coated sand: densities, size distributions, draws before packing."""

from __future__ import annotations

import numpy as np

from .._validate import check_int, check_real
from .coating import COATED, UNCOATED, coated_mask
from .fractions import FRACTIONS, check_alpha, check_fraction_kind, convert_fraction
from .sizes import SizeDistribution, size_distribution


def _eq_dist(a: SizeDistribution, b: SizeDistribution) -> bool:
    return a.to_dict() == b.to_dict()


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

    def convert(self, alpha, frm: str = "number", to: str = "mass"):
        """Coated fraction(s) ``alpha`` in basis ``frm`` expressed in basis ``to``
        (:func:`gelgrain.mixture.convert_fraction` with this mixture's densities and mean grain
        volumes, from the distributions' moments <d^3>).

        Example::

            >>> from gelgrain.mixture import preset
            >>> m = preset("experiment")
            >>> round(m.convert(0.6, "mass", "number"), 3)
            0.759
        """
        frm = check_fraction_kind(frm, "frm (fraction)")
        to = check_fraction_kind(to, "to (fraction)")
        vc = vu = 1.0
        if (frm, to) != ("number", "number"):  # a number fraction alone needs no moments
            vc, vu = self.coated.sizes.moment(3.0), self.uncoated.sizes.moment(3.0)
        return convert_fraction(alpha, frm, to, density_coated=self.coated.density,
                                density_uncoated=self.uncoated.density, volume_coated=vc,
                                volume_uncoated=vu)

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
