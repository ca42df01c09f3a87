"""Coated/uncoated mixtures: which grains are coated, fractions, size distributions, presets.

Modules:

* :mod:`.coating`: replacement draws, the coated grains of a packing (:func:`coat`).
* :mod:`.fractions`: number, volume and mass fractions and their conversion
  (:func:`convert_fraction`), the paper's densities.
* :mod:`.sizes`: five size distributions (:func:`size_distribution`).
* :mod:`.species`: two species with their densities and sizes (:class:`Mixture`), draws before
  packing.
* :mod:`.presets`: the named mixtures and TOML files (:func:`get_mixture`).
"""

from .coating import (
    COATED,
    UNCOATED,
    coat,
    coated_mask,
    n_coated,
    replacement_order,
    replacement_seeds,
)
from .fractions import (
    DENSITY_COATED,
    DENSITY_UNCOATED,
    FRACTIONS,
    check_alpha,
    check_fraction_kind,
    convert_fraction,
)
from .presets import KINETIC_AXES_MM, PRESETS, TOHOKU_AXES_MM, get_mixture, preset
from .sizes import (
    Gaussian,
    LogNormal,
    Sieve,
    SizeDistribution,
    Spheroid,
    Uniform,
    equivalent_diameter,
    size_distribution,
    truncated_normal,
)
from .species import Mixture, MixtureDraw, Species

__all__ = [
    "COATED",
    "DENSITY_COATED",
    "DENSITY_UNCOATED",
    "FRACTIONS",
    "KINETIC_AXES_MM",
    "PRESETS",
    "TOHOKU_AXES_MM",
    "UNCOATED",
    "Gaussian",
    "LogNormal",
    "Mixture",
    "MixtureDraw",
    "Sieve",
    "SizeDistribution",
    "Species",
    "Spheroid",
    "Uniform",
    "check_alpha",
    "check_fraction_kind",
    "coat",
    "coated_mask",
    "convert_fraction",
    "equivalent_diameter",
    "get_mixture",
    "n_coated",
    "preset",
    "replacement_order",
    "replacement_seeds",
    "size_distribution",
    "truncated_normal",
]
