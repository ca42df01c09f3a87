"""Driver of the overdamped free-standing-sample dynamics (walls, gravity, bond lifetime).

:class:`Simulation` keeps the state between chunks of steps (positions, Verlet list, per-entry
bond states, step counter) and calls :func:`gelgrain._kernels.mechanics.run_chunk`, so a whole
chunk runs inside numba; Python only loops over chunks (progress bars, recording, checkpoints).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._config import FORCE_CHUNKS, get_num_threads, num_threads
from .._kernels import mechanics as _km
from .._kernels.cells import build_list, shift_table
from .._validate import check_int, check_real
from ..errors import raise_for_status
from ..packing import Packing
from ..potentials import Harmonic
from .walls import grain_weights

__all__ = ["MechanicsParams", "Simulation"]

SERIAL_BELOW = 4000  # samples with fewer grains run on one thread


@dataclass
class MechanicsParams:
    """Model and integration parameters of the simulated tests.

    Attributes:
        k (float): repulsive stiffness [energy/length^2] (1: the unit).
        k_att (float): coated well stiffness [energy/length^2] (paper: 0.1).
        rc (float): well range as a multiple of s [dimensionless] (paper: 1.05).
        k_wall (float): wall stiffness [energy/length^2].
        gravity (float): G = weight of a mean grain / k_att (r_c - 1) <d> [dimensionless]
            (see :mod:`gelgrain.mechanics.walls`).
        tau (float or None): bond lifetime [time = gamma/k]; None: bonds never break while in
            the well (the paper's model).
        dt (float): Euler time step [time]; stable for dt < ~2 gamma / (z k) (0.1 is safe for
            k = k_wall = 1).
        gamma (float): drag [force time / length].
        skin (float): Verlet skin [length].
        seed (int): seed of the bond-breaking random numbers.
        pair_params (dict): per type-pair overrides passed to :class:`Harmonic`.
    """

    k: float = 1.0
    k_att: float = 0.1
    rc: float = 1.05
    k_wall: float = 1.0
    gravity: float = 0.05
    tau: float | None = None
    dt: float = 0.1
    gamma: float = 1.0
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
        self.dt = check_real(self.dt, "dt", low=0.0, low_open=True)
        self.gamma = check_real(self.gamma, "gamma", low=0.0, low_open=True)
        self.skin = check_real(self.skin, "skin", low=0.0, low_open=True)
        self.seed = check_int(self.seed, "seed", low=0)

    def potential(self) -> Harmonic:
        """The pair interaction."""
        return Harmonic(k=self.k, k_att=self.k_att, rc=self.rc,
                        pair_params=dict(self.pair_params or {}))

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["pair_params"] = {f"{a}-{b}": v for (a, b), v in (self.pair_params or {}).items()}
        return d


class Simulation:
    """Overdamped dynamics of a free-standing sample on the floor z = 0.

    Args:
        packing (Packing): the sample in a box large enough that nothing interacts across it.
        params (MechanicsParams): model and integration parameters.
        mobile ((N,) bool): grains that move by the forces (default all); the others follow the
            shear plates' affine motion.
    """

    def __init__(self, packing: Packing, params: MechanicsParams | None = None, mobile=None):
        self.params = params or MechanicsParams()
        prm = self.params
        self.types = packing.types
        self.metadata = dict(packing.metadata)
        self.box = packing.box
        self.h = packing.box.to_matrix()
        self.pos = packing.unwrapped_positions.copy()
        self.images = np.zeros((packing.n, 3), np.int64)
        self.diam = packing.diameters.copy()
        self.typeid = packing.typeid.copy()
        self.kmat, self.kamat, self.rcmat = prm.potential().matrices(packing.types)
        self.factor = float(max(1.0, np.max(np.where(self.kamat > 0, self.rcmat, 1.0))))
        self.weight = grain_weights(self.diam, prm.gravity, prm.k_att, prm.rc) \
            if prm.gravity > 0 else np.zeros(packing.n)
        self.mobile = np.ones(packing.n, np.bool_) if mobile is None else \
            np.asarray(mobile, np.bool_).copy()
        self.step = 0
        self.rebuilds = 0
        self.fmax = math.inf
        self._wrap_build()
        self.bond = _km.init_bonds(self.pos, self.diam, self.typeid, self.kamat, self.rcmat,
                                   self.start, self.nbr, self.code, shift_table(self.h))

    # ------------------------------------------------------------------ state
    @property
    def n(self) -> int:
        return int(self.pos.shape[0])

    def _wrap_build(self):
        from .._kernels.box import wrap_positions

        wrap_positions(self.pos, self.images, self.h)
        start, nbr, code, status = build_list(self.pos, self.diam, self.h, self.factor,
                                              self.params.skin, True)
        raise_for_status(status, "mechanics")
        self.start, self.nbr, self.code = start, nbr, code
        self.ref = self.pos.copy()

    def set_gravity(self, gravity: float) -> None:
        """Switch gravity to the dimensionless strength ``gravity`` (see MechanicsParams)."""
        self.params.gravity = check_real(gravity, "gravity", low=0.0)
        self.weight = grain_weights(self.diam, self.params.gravity, self.params.k_att,
                                    self.params.rc) if gravity > 0 else np.zeros(self.n)

    def start_bond_lifetime(self, tau: float) -> None:
        """Switch the finite bond lifetime ``tau`` [time] on now: every coated pair in the
        well becomes bonded (:func:`gelgrain._kernels.mechanics.init_bonds`) and breaks at
        rate 1/tau from here on."""
        self.params.tau = check_real(tau, "tau", low=0.0, low_open=True)
        self.bond = _km.init_bonds(self.pos, self.diam, self.typeid, self.kamat, self.rcmat,
                                   self.start, self.nbr, self.code, shift_table(self.h))

    @property
    def use_bonds(self) -> bool:
        return self.params.tau is not None

    def positions(self) -> np.ndarray:
        """Unwrapped positions (N, 3) [length]."""
        return self.box.unwrap(self.pos, self.images)

    def packing(self, **metadata) -> Packing:
        """The current configuration as a Packing (metadata updated with ``metadata``)."""
        md = dict(self.metadata)
        md.update(metadata)
        md["step"] = self.step
        return Packing(self.box, self.pos.copy(), self.diam.copy(), self.typeid.copy(),
                       self.types, self.images.copy(), md)

    def num_bonds(self) -> int:
        """Active coated bonds (pairs in the well, and bonded when tau is set)."""
        return int(_km.count_bonds(self.pos, self.diam, self.typeid, self.kamat, self.rcmat,
                                   self.start, self.nbr, self.code, shift_table(self.h),
                                   self.bond, self.use_bonds))

    def active_bonds(self) -> np.ndarray:
        """(M, 2) int64 coated pairs i < j that attract now (in the well and, with tau, bonded)."""
        i = np.repeat(np.arange(self.n), np.diff(self.start))
        j = self.nbr
        t = shift_table(self.h)
        vec = self.pos[j] + t[self.code.astype(np.int64)] - self.pos[i]
        r = np.sqrt(np.sum(vec * vec, axis=1))
        si, sj = self.typeid[i], self.typeid[j]
        s = 0.5 * (self.diam[i] + self.diam[j])
        sel = (i < j) & (self.kamat[si, sj] > 0) & (r < self.rcmat[si, sj] * s)
        if self.use_bonds:
            sel &= self.bond == 1
        return np.stack([i[sel], j[sel]], axis=1).astype(np.int64)

    def bonded_pairs(self) -> np.ndarray:
        """(M, 2) int64 pairs i < j whose bond state is 1 (for checkpoints)."""
        i = np.repeat(np.arange(self.n), np.diff(self.start))
        sel = (self.bond == 1) & (i < self.nbr)
        return np.stack([i[sel], self.nbr[sel]], axis=1).astype(np.int64)

    def set_bonded_pairs(self, pairs) -> None:
        """Restore bond states from :meth:`bonded_pairs` output (other entries set to 0)."""
        pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
        i = np.repeat(np.arange(self.n), np.diff(self.start))
        key = np.minimum(i, self.nbr) * self.n + np.maximum(i, self.nbr)
        want = pairs[:, 0] * self.n + pairs[:, 1]
        self.bond = np.isin(key, want).astype(np.int8)

    def state(self) -> dict:
        """JSON/array state for :class:`gelgrain.io.checkpoint.Checkpoint`."""
        return {"sim_step": self.step, "bonded": self.bonded_pairs(),
                "mobile": self.mobile.astype(np.int64)}

    def restore(self, packing: Packing, state: dict) -> None:
        """Continue from a checkpointed packing and :meth:`state`."""
        self.pos = packing.positions.copy()
        self.images = packing.images.copy()
        self.step = int(state["sim_step"])
        self.mobile = np.asarray(state["mobile"]).astype(np.bool_)
        self._wrap_build()
        self.set_bonded_pairs(state["bonded"])

    def exact_state(self) -> dict:
        """Everything :meth:`run` depends on, bit for bit (for checkpoints that resume to the
        identical trajectory): wrapped positions, images, the Verlet list and its reference
        positions, bond states, mobility, step and counters."""
        return {"sim_step": int(self.step), "sim_rebuilds": int(self.rebuilds),
                "sim_fmax": float(self.fmax), "sim_gravity": float(self.params.gravity),
                "pos": self.pos.copy(), "images": self.images.copy(), "ref": self.ref.copy(),
                "start": self.start.copy(), "nbr": self.nbr.copy(),
                "code": self.code.astype(np.int64), "bond": self.bond.astype(np.int64),
                "mobile": self.mobile.astype(np.int64)}

    def restore_exact(self, state: dict) -> None:
        """Continue from :meth:`exact_state` output (the same sample and parameters)."""
        pos = np.asarray(state["pos"], np.float64)
        if pos.shape != self.pos.shape:
            raise ValueError(f"state: positions of shape {pos.shape}; expected {self.pos.shape} "
                             "(a checkpoint of another sample)")
        self.pos = np.ascontiguousarray(pos)
        self.images = np.ascontiguousarray(np.asarray(state["images"], np.int64))
        self.ref = np.ascontiguousarray(np.asarray(state["ref"], np.float64))
        self.start = np.ascontiguousarray(np.asarray(state["start"], self.start.dtype))
        self.nbr = np.ascontiguousarray(np.asarray(state["nbr"], self.nbr.dtype))
        self.code = np.ascontiguousarray(np.asarray(state["code"], self.code.dtype))
        self.bond = np.ascontiguousarray(np.asarray(state["bond"], np.int8))
        self.mobile = np.asarray(state["mobile"]).astype(np.bool_)
        self.step = int(state["sim_step"])
        self.rebuilds = int(state["sim_rebuilds"])
        self.fmax = float(state["sim_fmax"])
        self.set_gravity(float(state["sim_gravity"]))

    # ------------------------------------------------------------------ dynamics
    def run(self, n_steps: int, *, plate_z=None, plate_v: float = 0.0, shear=None,
            rec_every: int = 0) -> np.ndarray:
        """Advance ``n_steps`` steps.

        Args:
            n_steps (int): number of Euler steps.
            plate_z (float or None): top plate height at the first step [length]; None: no plate.
            plate_v (float): plate speed (downwards positive) [length/time].
            shear (tuple or None): ``(x_left, x_right, g0, gdot)``: side plates at
                x = x_l + g z, x_r + g z with strain g = g0 + gdot t [length, length,
                dimensionless, 1/time].
            rec_every (int): record a row every this many steps (0: none).

        Returns:
            (rows, 6) array: step, plate height, plate force, floor force, shear strain,
            max |F| on mobile grains [-, length, force, force, -, force].
        """
        n_steps = check_int(n_steps, "n_steps", low=0)
        prm = self.params
        nrec = n_steps // rec_every if rec_every > 0 else 0
        rec = np.zeros((max(nrec, 1), 6))
        use_plate = plate_z is not None
        use_side = shear is not None
        xl, xr, g0, gdot = shear if use_side else (0.0, 0.0, 0.0, 0.0)
        p_break = prm.dt / prm.tau if prm.tau is not None else 0.0
        # small samples: thread start-up per step costs more than it saves
        nthr = 1 if self.n < SERIAL_BELOW else get_num_threads()
        with num_threads(nthr):
            out = self._run(n_steps, use_plate, plate_z, plate_v, use_side, xl, xr, g0, gdot,
                            p_break, rec_every, rec)
        self.start, self.nbr, self.code, self.bond, reb, status, fmax = out
        self.rebuilds += reb
        self.step += n_steps
        self.fmax = float(fmax)
        raise_for_status(status, "mechanics")
        return rec[:nrec]

    def _run(self, n_steps, use_plate, plate_z, plate_v, use_side, xl, xr, g0, gdot, p_break,
             rec_every, rec):
        prm = self.params
        return _km.run_chunk(
            self.pos, self.images, self.diam, self.typeid, self.kmat, self.kamat, self.rcmat,
            self.h, self.factor, prm.skin, self.start, self.nbr, self.code, self.bond, self.ref,
            self.weight, self.mobile, prm.k_wall, prm.dt, prm.gamma, n_steps, self.step,
            use_plate, float(plate_z) if use_plate else 0.0, float(plate_v), use_side,
            float(xl), float(xr), float(g0), float(gdot), self.use_bonds, min(p_break, 1.0),
            prm.seed, rec_every, rec, FORCE_CHUNKS)

    def relax(self, ftol: float = 1e-5, max_steps: int = 20000, chunk: int = 500) -> int:
        """Run (no plate) until max |F| < ``ftol`` or ``max_steps``; return the steps taken."""
        done = 0
        while done < max_steps:
            m = min(chunk, max_steps - done)
            self.run(m)
            done += m
            if self.fmax < ftol:
                break
        return done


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
