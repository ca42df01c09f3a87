"""Pair potentials and the observables they give: energy, forces, virial stress, contacts.

The model of Fujio et al. (Methods): harmonic repulsion between all pairs and a harmonic
attractive well between coated grains,

.. math::

    U(r) = \\frac{k}{2}(r - s)^2 \\quad (r < s), \\qquad
    U(r) = \\frac{k_{att}}{2}(r - s)^2 \\quad (s \\le r < r_c s,\\ \\text{coated pairs}),

with :math:`s = (d_i + d_j)/2`; defaults k = 1, k_att = 0.1, r_c = 1.05 (reduced units: length =
mean diameter, energy = k x length^2). The paper's well is written without an offset, so the
energy jumps by k_att/2 ((r_c - 1) s)^2 at r = r_c s; ``shift_well=True`` subtracts that constant
inside the interaction range of attracting pairs (same forces, continuous energy).
Harmonic soft spheres: O'Hern et al., PRE 68, 011306 (2003), doi:10.1103/PhysRevE.68.011306.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._kernels import pair as _kpair
from ._kernels.cells import shift_table
from ._validate import check_real
from .neighbors import NeighborList
from .packing import Packing, from_system


@dataclass
class Harmonic:
    """Harmonic repulsion for all pairs plus a harmonic attractive well for chosen type pairs.

    Args:
        k (float): repulsive stiffness [energy/length^2].
        k_att (float): stiffness of the attractive well [energy/length^2], >= 0.
        rc (float): range of the well as a multiple of s = (d_i + d_j)/2 [dimensionless], >= 1.
        attractive (tuple): type-name pairs that attract (default coated-coated).
        shift_well (bool): subtract the well's energy at r_c (continuous energy).
        pair_params (dict): per type-pair overrides,
            ``{("a", "b"): {"k": .., "k_att": .., "rc": ..}}``.

    Example::

        >>> pot = Harmonic(k_att=0.1, rc=1.05)
        >>> kmat, kamat, rcmat = pot.matrices(("uncoated", "coated"))
        >>> float(kamat[1, 1]), float(kamat[0, 1])
        (0.1, 0.0)
    """

    k: float = 1.0
    k_att: float = 0.1
    rc: float = 1.05
    attractive: tuple = (("coated", "coated"),)
    shift_well: bool = False
    pair_params: dict = field(default_factory=dict)

    def __post_init__(self):
        self.k = check_real(self.k, "k", low=0.0, low_open=True)
        self.k_att = check_real(self.k_att, "k_att", low=0.0)
        self.rc = check_real(self.rc, "rc", low=1.0)
        self.attractive = tuple(tuple(p) for p in self.attractive)
        for p in self.attractive:
            if len(p) != 2:
                raise ValueError(f"attractive: entry {p!r}; expected a pair of type names")

    def matrices(self, types) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(S, S) float64 matrices k, k_att and r_c for the type names ``types``."""
        types = tuple(types)
        s = len(types)
        kmat = np.full((s, s), self.k)
        kamat = np.zeros((s, s))
        rcmat = np.ones((s, s))
        for a, b in self.attractive:
            if a in types and b in types:
                ia, ib = types.index(a), types.index(b)
                kamat[ia, ib] = kamat[ib, ia] = self.k_att
                rcmat[ia, ib] = rcmat[ib, ia] = self.rc
        for (a, b), vals in self.pair_params.items():
            if a not in types or b not in types:
                continue
            ia, ib = types.index(a), types.index(b)
            for key, mat, low in (("k", kmat, 0.0), ("k_att", kamat, 0.0), ("rc", rcmat, 1.0)):
                if key in vals:
                    v = check_real(vals[key], f"pair_params[{(a, b)!r}][{key!r}]", low=low)
                    mat[ia, ib] = mat[ib, ia] = v
            unknown = set(vals) - {"k", "k_att", "rc"}
            if unknown:
                raise ValueError(f"pair_params[{(a, b)!r}]: unknown keys {sorted(unknown)}; "
                                 "expected 'k', 'k_att', 'rc'")
        return kmat, kamat, rcmat

    def cutoff_factor(self, packing: Packing) -> float:
        """Largest interaction range as a multiple of s among the type pairs present."""
        _, kamat, rcmat = self.matrices(packing.types)
        present = np.unique(packing.typeid)
        sub_ka = kamat[np.ix_(present, present)]
        sub_rc = rcmat[np.ix_(present, present)]
        return float(max(1.0, np.max(np.where(sub_ka > 0, sub_rc, 1.0)))) if present.size else 1.0

    def pair_energy(self, r, s, attract: bool = False):
        """Energy u(r) [energy] and derivative du/dr [energy/length] of one pair (scalar use)."""
        ka = self.k_att if attract else 0.0
        u, du, _ = _kpair.pair_terms(float(r), float(s), self.k, ka, self.rc, self.shift_well)
        return u, du


def _prepare(system, potential: Harmonic, skin: float = 0.0):
    p = from_system(system)
    if not isinstance(potential, Harmonic):
        kind = type(potential).__name__
        raise TypeError(f"potential: got {kind}; expected gelgrain.potentials.Harmonic")
    kmat, kamat, rcmat = potential.matrices(p.types)
    factor = potential.cutoff_factor(p)
    nl = NeighborList.build(p, factor=factor, skin=skin, half=False)
    h = p.box.to_matrix()
    return p, (kmat, kamat, rcmat), nl, shift_table(h)


def energy_and_forces(system, potential: Harmonic | None = None) -> tuple[float, np.ndarray]:
    """Total energy [energy] and forces (N, 3) [energy/length] of a packing."""
    potential = potential or Harmonic()
    p, (kmat, kamat, rcmat), nl, t = _prepare(system, potential)
    f = np.zeros((p.n, 3))
    ep = np.zeros(p.n)
    e = _kpair.forces_full(p.positions, p.diameters, p.typeid, kmat, kamat, rcmat,
                           potential.shift_well, nl.start, nl.nbr, nl.code, t, f, ep)
    return float(e), f


def energy(system, potential: Harmonic | None = None) -> float:
    """Total potential energy [energy]."""
    return energy_and_forces(system, potential)[0]


def forces(system, potential: Harmonic | None = None) -> np.ndarray:
    """Forces on all particles (N, 3) [energy/length]."""
    return energy_and_forces(system, potential)[1]


def virial(system, potential: Harmonic | None = None) -> np.ndarray:
    """Pair virial W_ab = sum_pairs r_ij^a f_ij^b (3, 3) [energy] (compressive contacts > 0)."""
    potential = potential or Harmonic()
    p, (kmat, kamat, rcmat), nl, t = _prepare(system, potential)
    return _kpair.virial_full(p.positions, p.diameters, p.typeid, kmat, kamat, rcmat,
                              potential.shift_well, nl.start, nl.nbr, nl.code, t)


def stress(system, potential: Harmonic | None = None) -> np.ndarray:
    """Pressure tensor P_ab = W_ab / V (3, 3) [energy/length^3], compression positive.

    At T = 0 there is no kinetic part; the Cauchy stress (tension positive) is ``-stress``.
    """
    p = from_system(system)
    return virial(p, potential) / p.box.volume


def pressure(system, potential: Harmonic | None = None) -> float:
    """Virial pressure P = tr(W) / (3 V) [energy/length^3]; equals -dU/dV under affine scaling."""
    return float(np.trace(stress(system, potential)) / 3.0)


def contact_counts(system, potential: Harmonic | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per-particle number of overlapping contacts (r < s) and of attractive bonds (r < r_c s).

    Returns:
        (contacts, bonds): two (N,) int64 arrays.
    """
    potential = potential or Harmonic()
    p, (_, kamat, rcmat), nl, t = _prepare(system, potential)
    return _kpair.contact_counts_full(p.positions, p.diameters, p.typeid, kamat, rcmat,
                                      nl.start, nl.nbr, nl.code, t)
