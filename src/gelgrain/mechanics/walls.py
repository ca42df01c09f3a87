"""The walls of the simulated laboratory tests, and gravity.

Every wall is a frictional plane of the granular engine (:class:`gelgrain.granular.Wall`,
LAMMPS ``fix wall/gran`` semantics: Hooke normal spring ``k_wall`` with damping, tangential
spring with history capped at floor_mu |F_n|, rolling resistance):

* the floor z = 0 (fixed);
* the compression plate z = z_p(t) = z_p0 - v t (:func:`plate`, horizontal, moving down);
* the shear plates x = x_l + g z and x = x_r + g z (:func:`side_plates`), hinged at the floor
  and turning about their bottom edges to the shear strain g = tan(theta).

Gravity is given as the dimensionless number

.. math::

    G = \\frac{m g}{k_{att} (r_c - 1) \\bar d},

the weight of a grain of mean mass over the largest attractive force a coated pair can exert
(the well's force at its edge, r = r_c s with s = <d> = 1). The laboratory value for
0.3 mm sand grains (weight ~ 4e-7 N) against a capillary-type adhesion of ~2e-5 N is G ~ 0.02,
but the weight a bottom bond carries scales with the sample height in grains (~140 in the
experiments, ~10-30 here), so simulations use larger G to reproduce the load per bond.
"""

from __future__ import annotations

import math

import numpy as np

from .._validate import check_real
from ..granular import Wall

__all__ = ["grain_weights", "max_attractive_force", "plate", "side_plates"]


def max_attractive_force(k_att: float, rc: float, d_mean: float = 1.0) -> float:
    """Largest attractive pair force k_att (r_c - 1) <d> [force]."""
    return float(k_att) * (float(rc) - 1.0) * float(d_mean)


def grain_weights(masses, gravity: float, k_att: float, rc: float) -> np.ndarray:
    """Weight of every grain [force] for the dimensionless gravity ``gravity`` (module doc):
    m_i g with g such that a grain of the mean mass weighs G k_att (r_c - 1) <d>.

    Args:
        masses ((N,) float): grain masses [mass].
        gravity (float): G [dimensionless], >= 0.
        k_att (float): well stiffness [force / length].
        rc (float): well range [dimensionless].
    """
    gravity = check_real(gravity, "gravity", low=0.0)
    fa = max_attractive_force(k_att, rc)
    if gravity > 0 and fa <= 0:
        raise ValueError(f"gravity: G = {gravity} needs an attraction (k_att (rc - 1) = {fa}); "
                         "expected k_att > 0 and rc > 1")
    m = np.asarray(masses, dtype=np.float64)
    return gravity * fa * m / float(np.mean(m))


def plate(z: float, v: float = 0.0) -> Wall:
    """The horizontal compression plate at height ``z`` [length], facing down, moving down at
    ``v`` [length / time]."""
    return Wall((0.0, 0.0, float(z)), (0.0, 0.0, -1.0), (0.0, 0.0, -float(v)))


def side_plates(x_left: float, x_right: float, g: float,
                omega: float = 0.0) -> tuple[Wall, Wall]:
    """The shear plates x = x_left + g z and x = x_right + g z, normals towards the sample
    (+-(1, 0, -g) / sqrt(1 + g^2)), hinged at z = 0 and turning about their bottom edges (the
    y axis) at ``omega`` [rad / time] (g grows as tan(theta0 + omega t))."""
    c = 1.0 / math.sqrt(1.0 + g * g)
    w = (0.0, float(omega), 0.0)
    return (Wall((float(x_left), 0.0, 0.0), (c, 0.0, -g * c), angular_velocity=w),
            Wall((float(x_right), 0.0, 0.0), (-c, 0.0, g * c), angular_velocity=w))
