"""Flat harmonic walls of the simulated laboratory tests, and gravity.

Every wall is a plane pushing overlapping grains back with a harmonic force
``F = k_wall (d_i/2 - distance)`` along its normal (frictionless):

* the floor z = 0 (fixed);
* the compression plate z = z_p(t) = z_p0 - v t (horizontal at all times);
* the shear plates x = x_l + g(t) z and x = x_r + g(t) z, hinged at the floor and tilting to the
  shear strain g = tan(theta); the grains within ``grip`` of a shear plate at the start follow it
  (no-slip: they are moved by the affine simple shear dx = dg z and ignore forces).

Gravity is given as the dimensionless number

.. math::

    G = \\frac{m g}{k_{att} (r_c - 1) \\bar d},

the weight of a grain of mean diameter over the largest attractive force a coated pair can exert
(the well's force at its edge, r = r_c s with s = <d> = 1). A grain of diameter d weighs
``G k_att (r_c - 1) d^3`` [force] (mass proportional to volume). The laboratory value for
0.3 mm sand grains (weight ~ 4e-7 N) against a capillary-type adhesion of ~2e-5 N is G ~ 0.02,
but the weight a bottom bond carries scales with the sample height in grains (~140 in the
experiments, ~10-30 here), so simulations use larger G to reproduce the load per bond.

Functions here are NumPy references used by the tests and the drivers; the hot loop is in
:mod:`gelgrain._kernels.mechanics`.
"""

from __future__ import annotations

import numpy as np

from .._validate import check_real

__all__ = ["floor_forces", "grain_weights", "max_attractive_force", "plate_forces"]


def max_attractive_force(k_att: float, rc: float, d_mean: float = 1.0) -> float:
    """Largest attractive pair force k_att (r_c - 1) <d> [force]."""
    return float(k_att) * (float(rc) - 1.0) * float(d_mean)


def grain_weights(diameters, gravity: float, k_att: float, rc: float) -> np.ndarray:
    """Weight of every grain [force] for the dimensionless gravity ``gravity`` (module doc).

    Args:
        diameters ((N,) float): grain diameters [length].
        gravity (float): G = weight of a mean grain / max attractive force [dimensionless], >= 0.
        k_att (float): well stiffness [energy/length^2].
        rc (float): well range [dimensionless].
    """
    gravity = check_real(gravity, "gravity", low=0.0)
    fa = max_attractive_force(k_att, rc)
    if gravity > 0 and fa <= 0:
        raise ValueError(f"gravity: G = {gravity} needs an attraction (k_att (rc - 1) = {fa}); "
                         "expected k_att > 0 and rc > 1")
    return gravity * fa * np.asarray(diameters, dtype=np.float64) ** 3


def floor_forces(z, diameters, k_wall: float) -> np.ndarray:
    """Upward force of the floor z = 0 on every grain [force] (NumPy reference)."""
    o = 0.5 * np.asarray(diameters, float) - np.asarray(z, float)
    return np.where(o > 0, k_wall * o, 0.0)


def plate_forces(z, diameters, z_plate: float, k_wall: float) -> np.ndarray:
    """Downward force of a horizontal plate at ``z_plate`` on every grain [force]."""
    o = np.asarray(z, float) + 0.5 * np.asarray(diameters, float) - z_plate
    return np.where(o > 0, k_wall * o, 0.0)
