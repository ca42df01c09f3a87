"""Named mixtures (the paper's two sands, the paper's simulation) and mixtures from TOML."""

from __future__ import annotations

from .fractions import DENSITY_COATED, DENSITY_UNCOATED
from .sizes import Gaussian, Spheroid
from .species import Mixture, Species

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
                       Species("Tohoku Silica Sand No. 5", DENSITY_UNCOATED,
                               Spheroid(**TOHOKU_AXES_MM)),
                       Species("Kinetic Sand (coated)", DENSITY_COATED,
                               Spheroid(**KINETIC_AXES_MM)),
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
