"""Shear test, the paper's figure 3b: a block between two side plates that tilt.

The side plates are the planes x = x_l + g z and x = x_r + g z (hinged on the floor, tilting to
shear strain g = tan(theta)), frictional walls of the granular engine as the floor
(:func:`gelgrain.mechanics.walls.side_plates`): they start at the sample's outer faces, hold it
while it relaxes (gravity on when G > 0) and then turn about their bottom edges at a constant
angular velocity (:class:`gelgrain.granular.Wall` ``angular_velocity``: the plates' surface
velocity enters the contacts), to the strain ``max_strain`` = tan(theta) (default 0.15, the
paper's largest) at the mean rate ``rate``.

Failure: the coated network is labelled by its active bonds (connected components, scipy) before
and after; the sample fails when its largest cluster of coated grains drops below ``fail`` (0.5)
of its initial size. The fraction of the initial coated bonds that are lost is reported too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .._validate import check_int, check_real
from .hold import hold
from .samples import MIN_GRAINS, Sample
from .simulation import MechanicsParams, Simulation, inertial_number
from .walls import side_plates

__all__ = ["ShearResult", "largest_cluster", "shear"]


def largest_cluster(n: int, pairs, nodes) -> int:
    """Size of the largest connected set of ``nodes`` (bool (N,)) through ``pairs`` (M, 2)."""
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    if not np.any(nodes):
        return 0
    a = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, lab = connected_components(a, directed=False)
    sizes = np.bincount(lab[nodes])
    return int(sizes.max())


@dataclass
class ShearResult:
    """Result of :func:`shear`.

    Attributes:
        strain ((T,) float): shear strain at the records.
        largest ((T,) int): largest coated cluster [grains]; bonds ((T,) int) active bonds.
        bonds_lost (float): fraction of the initial coated bonds not active at the end.
        failed (bool): the largest cluster fell below ``fail`` of its initial size.
        frames (list of Packing), params (dict: ``dt``, ``steps``, ``inertial_number``).
        hold (dict): the creep once the plates stop (:func:`gelgrain.mechanics.hold.hold`;
            NaN values without ``hold_time``).
    """

    strain: np.ndarray
    largest: np.ndarray
    bonds: np.ndarray
    bonds_lost: float
    failed: bool
    frames: list = field(default_factory=list)
    params: dict = field(default_factory=dict)
    hold: dict = field(default_factory=dict)


def shear(sample: Sample, params: MechanicsParams | None = None, *, max_strain: float = 0.15,
          rate: float = 2e-5, fail: float = 0.5, relax_steps: int = 5000,
          relax_ftol: float = 1e-5, n_records: int = 15, hold_time: float = 0.0,
          hold_records: int = 10, progress=None) -> ShearResult:
    """Shear ``sample`` between two tilting side plates.

    Args:
        sample (Sample): the block (or cylinder), >= 100 grains.
        params (MechanicsParams): model.
        max_strain (float): final shear strain tan(theta) [dimensionless], in (0, 1).
        rate (float): mean shear rate, max_strain over the test's duration [1/time], > 0
            (the plates turn at the constant angular velocity atan(max_strain) / duration,
            so dg/dt = rate (1 + g^2) atan(max_strain) / max_strain: within 1.5% of it at
            g <= 0.15).
        fail (float): failure threshold on largest cluster / initial [dimensionless].
        relax_steps, relax_ftol: relaxation before the test between the upright plates
            (gravity on when G > 0, the drag ``params.relax_drag``).
        n_records (int): cluster/bond records.
        hold_time (float): after the loading, hold the plates still this long [time], >= 0,
            and record the grains' creep (``result.hold``).
        hold_records (int): records over the hold, >= 2.
        progress: optional callable(done, n_records).
    """
    params = params or MechanicsParams()
    if sample.n < MIN_GRAINS:
        raise ValueError(f"sample: {sample.n} grains; expected at least {MIN_GRAINS}")
    max_strain = check_real(max_strain, "max_strain", low=0.0, high=1.0, low_open=True,
                            high_open=True)
    rate = check_real(rate, "rate", low=0.0, low_open=True)
    hold_time = check_real(hold_time, "hold_time", low=0.0)
    hold_records = check_int(hold_records, "hold_records", low=2)
    pk = sample.packing
    x = pk.unwrapped_positions
    xl = float(np.min(x[:, 0] - 0.5 * pk.diameters))
    xr = float(np.max(x[:, 0] + 0.5 * pk.diameters))
    sim = Simulation(pk, MechanicsParams(**{**params.__dict__, "tau": None}))
    sim.walls = side_plates(xl, xr, 0.0)
    sim.relax(relax_ftol, relax_steps)
    if params.tau is not None:  # prepared with the lifetime on, as before the loading
        sim.start_bond_lifetime(params.tau)
    coated = pk.coated
    b0 = sim.active_bonds()
    l0 = largest_cluster(sim.n, b0, coated)
    n_total = max(round(max_strain / (rate * sim.dt)), n_records)
    per = max(n_total // n_records, 1)
    total = per * n_records
    omega = math.atan(max_strain) / (total * sim.dt)  # the plates' angular velocity [1/time]
    sim.walls = side_plates(xl, xr, 0.0, omega)
    strain, largest, bonds = [0.0], [l0], [len(b0)]
    frames = [sim.packing(test="shear", strain=0.0)]
    for k in range(n_records):
        sim.run(per)
        g = math.tan(omega * sim.dt * per * (k + 1))
        b = sim.active_bonds()
        strain.append(g)
        largest.append(largest_cluster(sim.n, b, coated))
        bonds.append(len(b))
        frames.append(sim.packing(test="shear", strain=g))
        if progress is not None:
            progress(k + 1, n_records)
    b1 = sim.active_bonds()
    held = hold(sim, hold_time, hold_records)
    key0 = set(map(tuple, b0.tolist()))
    key1 = set(map(tuple, b1.tolist()))
    lost = 1.0 - len(key0 & key1) / len(key0) if key0 else float("nan")
    failed = bool(l0 > 0 and largest[-1] < fail * l0)
    weight = float(np.sum(sim.weight))
    area = (xr - xl) * float(np.ptp(x[:, 1]) + 1.0)
    pressure = weight / (2.0 * area)
    info = {"params": params.as_dict(), "max_strain": max_strain, "rate": rate,
            "fail": fail, "n": sample.n, "angular_velocity": omega, "hold_time": hold_time,
            "sample": sample.info, "dt": sim.dt, "t_contact": sim.t_contact, "g": sim.g,
            "steps": per * n_records, "pressure": pressure,
            "inertial_number": inertial_number(rate, pressure,
                                               float(np.mean(sim.state.density)))}
    return ShearResult(strain=np.asarray(strain), largest=np.asarray(largest),
                       bonds=np.asarray(bonds), bonds_lost=float(lost), failed=failed,
                       frames=frames, params=info, hold=held)
