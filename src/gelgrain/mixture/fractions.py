"""Coated fractions by number, volume or mass, and the conversion between them.

The paper's simulations count grains (number fraction); its experiments weigh sand (mass
fraction w). A fraction in a basis whose mean per-grain weights are (w_c, w_u) (1 for number,
the mean grain volume V for volume, rho V for mass) corresponds to the number fraction

.. math::

    x = \\frac{a / w_c}{a / w_c + (1 - a) / w_u},

and a number fraction x to the fraction x w'_c / (x w'_c + (1 - x) w'_u) in a basis with weights
(w'_c, w'_u). With the paper's densities (2.62 g/cm^3 for the ordinary Tohoku silica sand, 2.26
g/cm^3 for the coated Kinetic Sand, Fujio et al.) and equal size distributions, the mass fraction
w is the number fraction x = w rho_u / (w rho_u + (1 - w) rho_c).

:func:`convert_fraction` is the one conversion; :meth:`gelgrain.mixture.Mixture.convert` calls
it with a mixture's densities and mean grain volumes (the moments of its size distributions).
"""

from __future__ import annotations

import numpy as np

from .._validate import check_real

DENSITY_UNCOATED = 2.62  # g/cm^3, Tohoku Silica Sand No. 5 (Fujio et al.)
DENSITY_COATED = 2.26  # g/cm^3, Kinetic Sand (Fujio et al.)

FRACTIONS = ("number", "volume", "mass")


def check_alpha(alpha, name: str = "alpha") -> float:
    """Check that a fraction lies in [0, 1] and return it as float."""
    return check_real(alpha, name, low=0.0, high=1.0)


def check_fraction_kind(kind, name: str = "fraction") -> str:
    """Check a fraction kind (``"number"``, ``"volume"`` or ``"mass"``) and return it."""
    k = str(kind).strip().lower()
    if k not in FRACTIONS:
        raise ValueError(f"{name}: got {kind!r}; expected one of {FRACTIONS}")
    return k


def _fractions(v, name):
    arr = np.asarray(v, dtype=np.float64)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0) or np.any(arr > 1):
        raise ValueError(f"{name}: got {v!r}; expected fraction(s) in [0, 1]")
    return arr


def _weights(kind, density_coated, density_uncoated, volume_coated, volume_uncoated):
    """(coated, uncoated) mean per-grain weight in basis ``kind``: 1, V or rho V."""
    if kind == "number":
        return 1.0, 1.0
    if kind == "volume":
        return volume_coated, volume_uncoated
    return density_coated * volume_coated, density_uncoated * volume_uncoated


def convert_fraction(alpha, frm: str = "mass", to: str = "number", *,
                     density_coated: float = DENSITY_COATED,
                     density_uncoated: float = DENSITY_UNCOATED,
                     volume_coated: float = 1.0, volume_uncoated: float = 1.0,
                     name: str | None = None):
    """Coated fraction(s) ``alpha`` in basis ``frm`` expressed in basis ``to``.

    Scalars give floats, arrays arrays.

    Args:
        alpha: coated fraction(s) [dimensionless], in [0, 1].
        frm, to (str): bases, ``"number"``, ``"volume"`` or ``"mass"``.
        density_coated, density_uncoated (float): material densities [mass/length^3] (any
            common unit; defaults: the paper's sands in g/cm^3), > 0.
        volume_coated, volume_uncoated (float): mean grain volume of each species
            [length^3] (any common unit, e.g. <d^3>; only their ratio matters; equal size
            distributions: both 1), > 0.
        name (str): the argument's name in error messages (default ``alpha_<frm>``).

    Example::

        >>> round(convert_fraction(0.5, "mass", "number"), 4)  # 2.62 / (2.62 + 2.26)
        0.5369
    """
    frm = check_fraction_kind(frm, "frm (fraction)")
    to = check_fraction_kind(to, "to (fraction)")
    name = f"alpha_{frm}" if name is None else name
    a = _fractions(alpha, name)
    rho_c = check_real(density_coated, "density_coated", low=0.0, low_open=True)
    rho_u = check_real(density_uncoated, "density_uncoated", low=0.0, low_open=True)
    v_c = check_real(volume_coated, "volume_coated", low=0.0, low_open=True)
    v_u = check_real(volume_uncoated, "volume_uncoated", low=0.0, low_open=True)
    fc, fu = _weights(frm, rho_c, rho_u, v_c, v_u)
    tc, tu = _weights(to, rho_c, rho_u, v_c, v_u)
    x = (a / fc) / (a / fc + (1.0 - a) / fu)
    out = x * tc / (x * tc + (1.0 - x) * tu)
    return float(out) if np.ndim(out) == 0 else out
