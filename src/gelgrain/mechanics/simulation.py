"""Driver of the simulated laboratory tests on the frictional granular engine.

:class:`Simulation` holds a :class:`gelgrain.granular.GranularState` (grains with rotations,
their contact, rolling, wall and bond history) and advances it with
:func:`gelgrain.granular.run` (velocity Verlet, Hooke contacts with Coulomb friction and
rolling resistance, the coated pairs' well, walls): the floor z = 0 and the plates are
frictional :class:`~gelgrain.granular.Wall` planes. Python loops over chunks only (records,
moving the tilting plates, checkpoints).

Units (reduced): length <d> (mean diameter 1), stiffness k_n = ``k`` = 1 [force / length],
mass rho_u <d>^3 (the uncoated sand's density is 1; another species' density is its ratio to
it), time sqrt(rho_u <d>^3 / k_n). Gravity is set by the dimensionless
G = m g / (k_att (r_c - 1) <d>) of a grain of mean mass (:func:`gravity_acceleration`), so the
cohesion-to-weight ratio of the overdamped model is kept.

Defaults: the repose-calibrated friction (:data:`gelgrain.granular.DEFAULT_MU`,
``DEFAULT_MU_ROLL`` and the rough floor's ``FLOOR_MU``, ``FLOOR_MU_ROLL``), scaled by
``friction`` (0: frictionless grains and walls), restitution 0.5, the time step a fifteenth of
the shortest binary contact time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._config import get_num_threads, num_threads
from .._kernels import granular as _kg
from .._validate import check_int, check_real
from ..granular import (
    DEFAULT_GAMMA_ROLL,
    DEFAULT_K_ROLL,
    DEFAULT_MU,
    DEFAULT_MU_ROLL,
    FLOOR_MU,
    FLOOR_MU_ROLL,
    GranularState,
    HookeHistory,
    Wall,
    bond_well_pairs,
    kinetic_energy,
)
from ..granular import run as granular_run
from ..packing import Packing
from .walls import max_attractive_force

__all__ = ["MechanicsParams", "Simulation", "gravity_acceleration", "inertial_number"]

SERIAL_BELOW = 4000  # samples with fewer grains run on one thread (start-up costs more)
# the time step as a fraction of the shortest undamped binary contact time (the engine refuses
# more than a tenth)
DT_FRACTION = 1.0 / 15.0
_KA = _kg.KA  # the well's columns of the model's pair table
_RC = _kg.RC
# the old overdamped names of the pair overrides, as HookeHistory spells them
_PAIR_KEYS = {"k": "kn", "rc": "r_c"}


@dataclass
class MechanicsParams:
    """Model and integration parameters of the simulated tests (units: module doc).

    Attributes:
        k (float): normal contact stiffness k_n [force / length] (1: the unit).
        k_att (float): stiffness of the coated pairs' well [force / length] (paper: 0.1).
        rc (float): reach of the well as a multiple of s = (d_i + d_j)/2 (paper: 1.05).
        k_wall (float): normal stiffness of the floor and plates [force / length].
        gravity (float): G = weight of a grain of mean mass / k_att (r_c - 1) <d>
            [dimensionless].
        tau (float or None): bond lifetime [time] (HookeHistory's ``bond_lifetime``); None:
            a coated pair attracts whenever s <= r < r_c s (the paper's rule).
        dt (float or None): velocity Verlet time step [time]; None: a fifteenth of the
            shortest undamped binary contact time pi sqrt(m_eff / k) of the sample.
        gamma (float): background drag rate [1 / time] during the tests (force -m gamma v;
            0: none, the contacts' damping alone).
        relax_drag (float): drag rate [1 / time] while a sample is prepared (relaxed and
            settled), which brings it to rest sooner.
        restitution (float): normal coefficient of restitution of the contacts, in (0, 1].
        mu, mu_roll (float): sliding friction and rolling resistance of the grains (the
            repose calibration), times ``friction``.
        k_roll, gamma_roll (float): rolling spring [force / length] and dashpot
            [force time / length] (LAMMPS ``rolling sds``).
        floor_mu, floor_mu_roll (float): of the floor and plates, times ``friction``.
        friction (float): factor on mu, mu_roll, floor_mu, floor_mu_roll (0: frictionless).
        density (dict or None): {type name: density} [rho_u]; None: 1 for every type.
        skin (float): Verlet skin [length].
        seed (int): seed of the bond-breaking draws.
        pair_params (dict): {(type_a, type_b): {name: value}} overrides of the contact model
            (HookeHistory's names, or the old ``k`` and ``rc``).
    """

    k: float = 1.0
    k_att: float = 0.1
    rc: float = 1.05
    k_wall: float = 1.0
    gravity: float = 0.05
    tau: float | None = None
    dt: float | None = None
    gamma: float = 0.0
    relax_drag: float = 0.05
    restitution: float = 0.5
    mu: float = DEFAULT_MU
    mu_roll: float = DEFAULT_MU_ROLL
    k_roll: float = DEFAULT_K_ROLL
    gamma_roll: float = DEFAULT_GAMMA_ROLL
    floor_mu: float = FLOOR_MU
    floor_mu_roll: float = FLOOR_MU_ROLL
    friction: float = 1.0
    density: dict | None = None
    skin: float = 0.3
    seed: int = 0
    pair_params: dict | None = None

    def __post_init__(self):
        self.k = check_real(self.k, "k", low=0.0, low_open=True)
        self.k_att = check_real(self.k_att, "k_att", low=0.0)
        self.rc = check_real(self.rc, "rc", low=1.0)
        self.k_wall = check_real(self.k_wall, "k_wall", low=0.0, low_open=True)
        self.gravity = check_real(self.gravity, "gravity", low=0.0)
        if self.tau is not None:
            self.tau = check_real(self.tau, "tau", low=0.0, low_open=True)
        if self.dt is not None:
            self.dt = check_real(self.dt, "dt", low=0.0, low_open=True)
        self.gamma = check_real(self.gamma, "gamma", low=0.0)
        self.relax_drag = check_real(self.relax_drag, "relax_drag", low=0.0)
        self.restitution = check_real(self.restitution, "restitution", low=0.0, high=1.0,
                                      low_open=True)
        for name in ("mu", "mu_roll", "k_roll", "gamma_roll", "floor_mu", "floor_mu_roll",
                     "friction"):
            setattr(self, name, check_real(getattr(self, name), name, low=0.0))
        if self.density is not None:
            self.density = {str(t): check_real(v, f"density[{t!r}]", low=0.0, low_open=True)
                            for t, v in dict(self.density).items()}
        self.skin = check_real(self.skin, "skin", low=0.0, low_open=True)
        self.seed = check_int(self.seed, "seed", low=0)

    def model(self, types, bond_lifetime=None) -> HookeHistory:
        """The contact model for the grain types ``types``: the well on the coated pair."""
        f = self.friction
        over = {}
        if "coated" in types:
            over[("coated", "coated")] = {"k_att": self.k_att, "r_c": self.rc}
        for (a, b), val in (self.pair_params or {}).items():
            v = {_PAIR_KEYS.get(k, k): x for k, x in dict(val).items()}
            for name in ("mu", "mu_roll"):
                if name in v:
                    v[name] = f * v[name]
            key = (a, b) if (a, b) in over or (b, a) not in over else (b, a)
            over[key] = {**over.get(key, {}), **v}
        return HookeHistory(kn=self.k, restitution=self.restitution, mu=f * self.mu,
                            mu_roll=f * self.mu_roll, k_roll=self.k_roll,
                            gamma_roll=self.gamma_roll, pair_params=over,
                            floor_params={"kn": self.k_wall, "mu": f * self.floor_mu,
                                          "mu_roll": f * self.floor_mu_roll},
                            bond_lifetime=bond_lifetime)

    def densities(self, types) -> np.ndarray:
        """Density per type [rho_u] (1 where not given)."""
        d = self.density or {}
        bad = sorted(set(d) - set(types))
        if bad:
            raise ValueError(f"density: type(s) {bad} are not among the sample's {list(types)}")
        return np.array([float(d.get(t, 1.0)) for t in types])

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["pair_params"] = {f"{a}-{b}": v for (a, b), v in (self.pair_params or {}).items()}
        d["density"] = dict(self.density) if self.density is not None else None
        return d


def gravity_acceleration(G: float, k_att: float, rc: float, mean_mass: float) -> float:
    """g [length / time^2] for which a grain of mass ``mean_mass`` weighs G k_att (r_c - 1)
    <d> (<d> = 1)."""
    G = check_real(G, "gravity", low=0.0)
    fa = max_attractive_force(k_att, rc)
    if G > 0 and fa <= 0:
        raise ValueError(f"gravity: G = {G} needs an attraction (k_att (rc - 1) = {fa}); "
                         "expected k_att > 0 and rc > 1")
    return G * fa / mean_mass


def inertial_number(rate: float, pressure: float, density: float = 1.0,
                    d: float = 1.0) -> float:
    """I = gdot <d> sqrt(rho / P) of a loading at strain rate ``rate`` [1 / time] under the
    pressure ``pressure`` [force / length^2] (GDR MiDi, Eur. Phys. J. E 14, 341 (2004));
    quasi-static below about 1e-3. Infinite without pressure."""
    if pressure <= 0:
        return math.inf
    return float(rate * d * math.sqrt(density / pressure))


def _time_step(state: GranularState, prm: MechanicsParams) -> tuple[float, float]:
    """(dt, t_c): the shortest undamped contact time pi sqrt(m_eff / k) of two of the lightest
    grains (the stiffest pair term) and of one on a wall, and the step ``prm.dt`` or
    DT_FRACTION of it."""
    m = float(np.min(state.masses))
    kmax = max([prm.k, prm.k_att]
               + [float(v.get("k", v.get("kn", 0.0))) for v in (prm.pair_params or {}).values()])
    tc = min(math.pi * math.sqrt(0.5 * m / kmax), math.pi * math.sqrt(m / prm.k_wall))
    return (prm.dt if prm.dt is not None else DT_FRACTION * tc), tc


class Simulation:
    """A free-standing sample on the frictional floor z = 0, driven by the granular engine.

    Args:
        packing (Packing): the sample in a box large enough that nothing interacts across it
            in x and y (and tall enough above it: the box is not periodic in z).
        params (MechanicsParams): model and integration parameters; gravity acts from the
            start (``set_gravity`` switches it), the bond lifetime ``params.tau`` too
            (``start_bond_lifetime`` switches it on later).
    """

    def __init__(self, packing: Packing, params: MechanicsParams | None = None):
        self.params = params or MechanicsParams()
        prm = self.params
        self.types = packing.types
        self.metadata = dict(packing.metadata)
        self.box = packing.box
        self.state = GranularState.from_packing(packing, density=prm.densities(packing.types))
        self.diam = self.state.diameters
        self.typeid = self.state.typeid
        self.dt, self.t_contact = _time_step(self.state, prm)
        self.mean_mass = float(np.mean(self.state.masses))
        self.tau = prm.tau
        self.G = prm.gravity
        self.g = gravity_acceleration(prm.gravity, prm.k_att, prm.rc, self.mean_mass)
        self.drag = prm.gamma
        self.walls: tuple = ()
        self._models = {}

    # ------------------------------------------------------------------ state
    @property
    def n(self) -> int:
        return self.state.n

    @property
    def step(self) -> int:
        return self.state.step

    @property
    def weight(self) -> np.ndarray:
        """Weight of every grain [force] (0 without gravity)."""
        return self.state.masses * self.g

    def model(self) -> HookeHistory:
        """The contact model now (with the bond lifetime once it acts)."""
        key = self.tau
        if key not in self._models:
            self._models[key] = self.params.model(self.types, bond_lifetime=self.tau)
        return self._models[key]

    def set_gravity(self, G: float) -> None:
        """Switch gravity to the dimensionless strength ``G`` (see MechanicsParams)."""
        self.G = check_real(G, "gravity", low=0.0)
        self.g = gravity_acceleration(self.G, self.params.k_att, self.params.rc,
                                      self.mean_mass)

    def start_bond_lifetime(self, tau: float) -> None:
        """Switch the bond lifetime ``tau`` [time] on now: every coated pair within the well
        becomes bonded and breaks at rate 1/tau from here on (while stretched)."""
        self.tau = check_real(tau, "tau", low=0.0, low_open=True)
        if self.state._engine is None:
            self.run(0)
        self.state = bond_well_pairs(self.state, self.model())

    def positions(self) -> np.ndarray:
        """Unwrapped positions (N, 3) [length]."""
        return self.state.unwrapped_positions()

    def packing(self, **metadata) -> Packing:
        """The current configuration as a Packing (metadata updated with ``metadata``)."""
        md = dict(self.metadata)
        md.update(metadata)
        md["step"] = int(self.step)
        st = self.state
        return Packing(self.box, st.positions.copy(), st.diameters.copy(), st.typeid.copy(),
                       self.types, st.images.copy(), md)

    def kinetic_energy(self) -> float:
        """Translational plus rotational kinetic energy [energy]."""
        return float(sum(kinetic_energy(self.state)))

    def active_bonds(self) -> np.ndarray:
        """(M, 2) int64 pairs i < j of types with a well that attract now: within r_c s
        and, with a bond lifetime, bonded."""
        if self.tau is not None and self.state._engine is not None:
            return self.state.bonds().astype(np.int64)
        from scipy.spatial import cKDTree

        pair, _ = self.model().tables(self.types, self.state.type_masses())
        if not np.any(pair[:, _KA] > 0):
            return np.empty((0, 2), np.int64)
        x = self.positions()
        reach = float(np.max(pair[:, _RC])) * float(np.max(self.diam))
        ij = cKDTree(x).query_pairs(reach, output_type="ndarray").astype(np.int64)
        i, j = ij[:, 0], ij[:, 1]
        q = self.typeid[i] * len(self.types) + self.typeid[j]
        r = np.linalg.norm(x[j] - x[i], axis=1)
        sel = (pair[q, _KA] > 0) & (r < pair[q, _RC] * 0.5 * (self.diam[i] + self.diam[j]))
        out = np.sort(ij[sel], axis=1)
        return out[np.lexsort((out[:, 1], out[:, 0]))]

    def num_bonds(self) -> int:
        return int(self.active_bonds().shape[0])

    # ------------------------------------------------------------------ dynamics
    def run(self, n_steps: int, *, record: bool = False, drag: float | None = None):
        """Advance ``n_steps`` steps with the current walls (moving plates move) and gravity.

        Returns:
            with ``record``: the wall force on every grain at the last step (N, 3) [force];
            else None.
        """
        n_steps = check_int(n_steps, "n_steps", low=0)
        # the result is the same on any number of threads (the force chunks are fixed)
        with num_threads(1 if self.n < SERIAL_BELOW else get_num_threads()):
            self.state = granular_run(self.state, self.model(), self.dt, n_steps,
                                      gravity=(0.0, 0.0, -self.g), floor=0.0,
                                      walls=self.walls, skin=self.params.skin,
                                      drag=self.drag if drag is None else drag,
                                      record=record, seed=self.params.seed)
        self.walls = self.state.walls
        if record:
            return self.state.last_pair_forces[2]
        return None

    def wall_force(self, wall_forces, wall: Wall | None) -> float:
        """The force along +z that the grains touching ``wall`` (None: the floor z = 0) get
        from walls, out of the per-grain wall forces ``wall_forces`` (N, 3) of
        :meth:`run`; a grain touching two walls is refused (the samples are taller)."""
        z = self.state.positions[:, 2]
        r = 0.5 * self.diam
        on_floor = np.abs(z) < r
        if wall is None:
            sel = on_floor
        else:
            d = (self.state.positions - np.asarray(wall.point)) @ np.asarray(wall.normal)
            sel = np.abs(d) < r
            if np.any(sel & on_floor):
                raise ValueError("a grain touches the floor and a plate at once: the sample is "
                                 "too thin for the plate's force to be told apart")
        return float(np.sum(wall_forces[sel, 2]))

    def relax(self, ftol: float = 1e-5, max_steps: int = 20000, chunk: int = 500) -> int:
        """Run with the preparation drag ``params.relax_drag`` until the largest force on a
        grain (gravity, walls and contacts) is below ``ftol`` [force] or ``max_steps``;
        return the steps taken."""
        done = 0
        while done < max_steps:
            m = min(chunk, max_steps - done)
            self.run(m, drag=self.params.relax_drag)
            done += m
            if self.fmax < ftol:
                break
        return done

    @property
    def fmax(self) -> float:
        """Largest |F| on a grain at the last step (drag included) [force]."""
        f = self.state.forces
        if f is None or f.shape[0] == 0:
            return math.inf
        return float(np.sqrt(np.max(np.sum(f * f, axis=1))))

    # ------------------------------------------------------------------ checkpoints
    def exact_state(self) -> dict:
        """Everything :meth:`run` depends on, bit for bit (the granular state with its list
        and histories, the walls, gravity and the lifetime), as JSON data and 1-D / 2-D
        arrays for :class:`gelgrain.io.checkpoint.Checkpoint`."""
        plain, arrays = self.state.checkpoint_data()
        shapes = {k: [list(v.shape), v.dtype.str] for k, v in arrays.items()}
        out = {"sim_plain": plain, "sim_shapes": shapes, "sim_G": float(self.G),
               "sim_tau": self.tau, "sim_drag": float(self.drag),
               "sim_walls": [w.row() for w in self.walls]}
        for k, v in arrays.items():
            if v.size:  # GSD holds no empty chunk: the shape is in sim_shapes
                out[f"gs.{k}"] = v if v.ndim <= 2 else v.reshape(v.shape[0], -1)
        return out

    def restore_exact(self, state: dict) -> None:
        """Continue from :meth:`exact_state` output (the same sample and parameters)."""
        arrays = {}
        for k, (shape, dtype) in state["sim_shapes"].items():
            if f"gs.{k}" in state:
                arrays[k] = np.ascontiguousarray(np.asarray(state[f"gs.{k}"], dtype)
                                                 .reshape(shape))
            else:
                arrays[k] = np.empty(shape, dtype)
        st = GranularState.from_checkpoint_data(state["sim_plain"], arrays)
        if st.n != self.n:
            raise ValueError(f"state: {st.n} grains; expected {self.n} (a checkpoint of "
                             "another sample)")
        self.state = st
        self.set_gravity(float(state["sim_G"]))
        self.tau = None if state["sim_tau"] is None else float(state["sim_tau"])
        self.drag = float(state["sim_drag"])
        self.walls = tuple(Wall.from_row(r) for r in state["sim_walls"])


def open_checkpoint(path, every: int, test: str):
    """``(Checkpoint, Restart or None)`` of mechanics test ``test`` at ``path``, or
    ``(None, None)`` when ``path`` is None; a checkpoint written by another test is refused."""
    if path is None:
        return None, None
    from ..io.checkpoint import Checkpoint

    ckpt = Checkpoint(path, every=every)
    restart = ckpt.load()
    if restart is not None and restart.state.get("test") != test:
        raise ValueError(f"checkpoint: {path} is not a {test} checkpoint")
    return ckpt, restart


def frames_to_state(frames, key: str = "strain") -> dict:
    """Snapshots as stacked arrays (positions, images) plus their ``key`` metadata and steps,
    for checkpoints."""
    return {"frames_pos": np.concatenate([f.positions for f in frames]),
            "frames_img": np.concatenate([f.images for f in frames]).astype(np.int64),
            "frames_value": np.asarray([f.metadata.get(key, 0.0) for f in frames], float),
            "frames_step": np.asarray([f.metadata.get("step", 0) for f in frames], np.int64)}


def frames_from_state(sim, st, test: str = "compress", key: str = "strain") -> list:
    n = sim.n
    pos, img = np.asarray(st["frames_pos"]), np.asarray(st["frames_img"])
    out = []
    for k, (e, step) in enumerate(zip(st["frames_value"], st["frames_step"], strict=True)):
        p = sim.packing(test=test, **{key: float(e)})
        p = p.replace(positions=pos[k * n:(k + 1) * n].copy(),
                      images=img[k * n:(k + 1) * n].copy())
        p.metadata["step"] = int(step)
        out.append(p)
    return out
