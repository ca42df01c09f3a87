"""Frictional granular dynamics: rotating grains with Coulomb friction and contact history.

The contact model is LAMMPS's ``pair gran/hooke/history`` (see :mod:`gelgrain._kernels.granular`
for the formulas) with parameters per pair of grain types, and the floor is ``fix wall/gran
hooke/history ... zplane``; the integrator is velocity Verlet for positions and angular
velocities (``fix nve/sphere``), masses m = rho pi d^3 / 6 and moments of inertia 2/5 m R^2
from each type's density. ``HookeHistory(normal="hertz")`` is ``gran/hertz/history`` (and
``fix wall/gran hertz/history``): the same law times the contact radius sqrt(delta R_eff).
``tangential="linear_history"`` with ``contact_torque=True`` is ``pair granular hooke ...
tangential linear_history`` (with ``rolling sds`` and ``twisting sds`` or ``marshall`` where
on). Walls (:class:`Wall`) translate and turn (tilting side plates).
The box is periodic in x and y; with a floor the grains stay
between it and the box's top in z (no pair crosses z, checked at each list build), without
one the box is periodic in z too.

Units: reduced, as the rest of gelgrain (length = mean diameter, k_n = 1 by default, mass
from density [mass / length^3]); times follow from k / m [1 / time^2].

Example::

    model = HookeHistory(mu=0.5, restitution=0.5)
    state = GranularState.from_packing(packing, density=1.0)
    state = run(state, model, dt=0.02, n_steps=1000, gravity=(0, 0, -1e-3), floor=0.0)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ._config import force_chunks, get_num_threads
from ._kernels import box as _kbox
from ._kernels import granular as _kg
from ._kernels.cells import build_list, pair_rows, shift_table
from ._validate import check_int, check_real, convert_array
from .box import Box
from .errors import GelgrainError, raise_for_status

PARAM_NAMES = ("kn", "kt", "gamma_n", "gamma_t", "mu", "k_roll", "gamma_roll", "mu_roll",
               "k_twist", "gamma_twist", "mu_twist", "k_att", "r_c")

#: The repose calibration (:mod:`gelgrain.studies.repose`, whose CALIBRATION lists the runs):
#: with these the heap of uncoated grains stands at 20-25 degrees, the paper's angle for its
#: sand. Sliding friction and rolling resistance of the grains, the rolling spring [k_n] and
#: dashpot [force time / length] (k_n = 1, density 1, <d> = 1), and the floor's friction and
#: rolling resistance (rougher than the grains').
DEFAULT_MU = 0.5
DEFAULT_MU_ROLL = 0.3
DEFAULT_K_ROLL = 2.0 / 7.0
DEFAULT_GAMMA_ROLL = 0.05
FLOOR_MU = 1.0
FLOOR_MU_ROLL = 0.5


# the grains' arrays of a checkpoint (see GranularState.checkpoint_data)
_STATE_ARRAYS = ("positions", "images", "diameters", "typeid", "density", "velocities",
                 "omegas")


class TimeStepError(GelgrainError, ValueError):
    """The time step is too long for the contact time of the model."""


@dataclass(frozen=True)
class Wall:
    """A frictional plane: through ``point`` [length] with unit ``normal`` towards the grains,
    moving at ``velocity`` [length / time] and turning at ``angular_velocity`` Omega [rad /
    time] about the axis along Omega through ``axis_point`` [length] (default: ``point``;
    the axis point moves with ``velocity`` too). A side plate tilting about its bottom edge
    on the floor, the grains at x > x0: ``Wall(point=(x0, 0, 0), normal=(1, 0, 0),
    angular_velocity=(0, w, 0))`` leans over them (its top towards +x) at the rate w, its
    normal after time t is (cos w t, 0, -sin w t). Its
    contacts follow ``fix wall/gran hooke/history`` with the model's ``floor_params`` (both
    sides of the plane repel, as LAMMPS's ``zplane``); the plate's velocity at a contact is
    its surface's there, ``velocity`` + Omega x (x_c - axis point) at the foot x_c of the
    grain's centre on the plane, and rolling and twisting resistance act on the grain's spin
    relative to Omega (LAMMPS's planes do not rotate). The distance is taken from the grains'
    positions in the box's primary cell: a plane whose normal has a component along a
    periodic direction needs the grains to stay clear of the box faces there (a tilted plate
    inside a wide box, side plates inside the box). A run returns the walls where they
    ended (``GranularState.walls``): pass them to the next run to go on."""

    point: tuple = (0.0, 0.0, 0.0)
    normal: tuple = (0.0, 0.0, 1.0)
    velocity: tuple = (0.0, 0.0, 0.0)
    angular_velocity: tuple = (0.0, 0.0, 0.0)
    axis_point: tuple | None = None

    def __post_init__(self):
        p = convert_array(self.point, "Wall.point", (3,))
        nv = convert_array(self.normal, "Wall.normal", (3,))
        v = convert_array(self.velocity, "Wall.velocity", (3,))
        om = convert_array(self.angular_velocity, "Wall.angular_velocity", (3,))
        c = p if self.axis_point is None else convert_array(self.axis_point,
                                                             "Wall.axis_point", (3,))
        norm = float(np.linalg.norm(nv))
        if norm == 0.0:
            raise ValueError("Wall.normal: got the zero vector; expected a direction")
        if abs(norm - 1.0) < 1e-12:
            norm = 1.0  # already unit: kept bit for bit (a moving wall passed on is the same)
        object.__setattr__(self, "point", tuple(float(x) for x in p))
        object.__setattr__(self, "normal", tuple(float(x) for x in nv / norm))
        object.__setattr__(self, "velocity", tuple(float(x) for x in v))
        object.__setattr__(self, "angular_velocity", tuple(float(x) for x in om))
        object.__setattr__(self, "axis_point", tuple(float(x) for x in c))

    def row(self) -> list:
        return [*self.point, *self.normal, *self.velocity, *self.angular_velocity,
                *self.axis_point]

    @classmethod
    def from_row(cls, r) -> Wall:
        """The wall of :meth:`row` (a row of 9 numbers, without rotation, is read too)."""
        r = [float(x) for x in r]
        if len(r) == 9:
            return cls(tuple(r[:3]), tuple(r[3:6]), tuple(r[6:9]))
        return cls(tuple(r[:3]), tuple(r[3:6]), tuple(r[6:9]), tuple(r[9:12]),
                   tuple(r[12:15]))


def _wall_array(floor, walls):
    rows = []
    if floor is not None:
        rows.append(Wall((0.0, 0.0, floor)).row())
    for w in walls:
        if not isinstance(w, Wall):
            raise TypeError(f"walls: got {type(w).__name__}; expected gelgrain.granular.Wall")
        rows.append(w.row())
    return np.array(rows, float).reshape(-1, _kg.NWALL)


def contact_time(kn: float, gamma_n: float, meff: float) -> float:
    """Duration of a binary Hooke contact with viscous damping: pi / sqrt(k_n / m_eff -
    (gamma_n / 2)^2) [time] (the undamped pi sqrt(m_eff / k_n) when overdamped, a bound for
    the explicit integrator)."""
    w0 = kn / meff
    w2 = w0 - 0.25 * gamma_n * gamma_n
    if w2 <= 0.0:
        w2 = w0
    return math.pi / math.sqrt(w2)


# 2 int_0^1 (1 - x^(5/2))^(-1/2) dx = (4/5) B(2/5, 1/2) = 2.9432
HERTZ_TIME = 0.8 * math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)


def hertz_contact_time(kn: float, meff: float, reff: float, v: float) -> float:
    """Duration of an undamped binary Hertz contact, F = k_n sqrt(R_eff delta) delta (LAMMPS
    ``gran/hertz/history``), at impact speed ``v`` > 0: t_c = 2.9432 delta_max / v with
    delta_max = (5 m_eff v^2 / (4 k_n sqrt(R_eff)))^(2/5) (energy balance; Johnson, Contact
    Mechanics, 1985, sec. 11.4, t_c = 2.87 (m^2 / (R E*^2 v))^(1/5) with k_n = 4/3 E*)
    [time]. Shorter at higher speed (t_c ~ v^(-1/5)); damping lengthens it."""
    dmax = (1.25 * meff * v * v / (kn * math.sqrt(reff))) ** 0.4
    return HERTZ_TIME * dmax / v


def gamma_from_restitution(e: float, kn: float, meff: float) -> float:
    """gamma_n [1 / time] for which a binary Hooke contact of reduced mass ``meff`` returns
    the normal restitution ``e``: e = exp(-gamma_n t_c / 2), so gamma_n = 2 L w0 /
    sqrt(pi^2 + L^2) with L = -ln e and w0 = sqrt(k_n / m_eff)."""
    if e >= 1.0:
        return 0.0
    lg = -math.log(e)
    return 2.0 * lg * math.sqrt(kn / meff) / math.sqrt(math.pi**2 + lg * lg)


@dataclass(frozen=True)
class HookeHistory:
    """Hooke normal spring and dashpot, Cundall-Strack tangential spring with history and
    Coulomb cap (LAMMPS ``gran/hooke/history`` semantics), or with ``normal="hertz"`` the
    Hertz normal force (LAMMPS ``gran/hertz/history``).

    Args:
        kn (float): normal stiffness [energy / length^2], > 0.
        kt (float | None): tangential stiffness; None: 2/7 kn (LAMMPS's default).
        gamma_n (float | None): normal damping rate [1 / time]: the dashpot force is
            -m_eff gamma_n v_n. None: from ``restitution``, or 0.
        restitution (float | None): normal coefficient of restitution e in (0, 1] of a pair
            of grains of the two types' mean sizes (exact there; other sizes have the same
            gamma_n, so another e); exclusive with ``gamma_n``.
        gamma_t (float | None): tangential damping rate [1 / time]; None: gamma_n / 2.
        mu (float): Coulomb friction coefficient, >= 0.
        k_roll, gamma_roll, mu_roll (float): rolling resistance (LAMMPS ``rolling sds``):
            the torque R_eff n x F_r with F_r = -k_roll xi_r - gamma_roll v_r capped at
            mu_roll |F_n|, v_r = R_eff (w_i - w_j) x n the rolling velocity and xi_r its
            history [energy / length^2, force time / length, dimensionless]; off (0) by
            default. A sphere on a plane tilted by theta then stays put for tan theta <
            min(mu, mu_roll) (R_eff = R on the floor, R/2 between equal grains).
        k_twist, gamma_twist, mu_twist (float): twisting resistance (LAMMPS ``twisting
            sds``): the torque M n, M = -k_twist theta - gamma_twist w_n capped at mu_twist
            |F_n|, w_n = (w_i - w_j) . n the twist rate and theta its history [energy / rad,
            energy time, length]; off (0) by default.
        twisting (str): "sds" (the coefficients above) or "marshall" (LAMMPS ``twisting
            marshall``: k = k_t a^2 / 2, gamma = m_eff gamma_t a^2 / 2, mu = 2/3 mu a from
            the tangential law and the contact radius a = sqrt(delta R_eff); on for every
            contact).
        tangential (str): the frame of the tangential history. "classic" (LAMMPS
            ``gran/hooke/history``: advanced by v_t dt, then projected onto the tangent
            plane, so it shrinks as the contact turns) or "linear_history" (LAMMPS ``pair
            granular ... tangential linear_history``: turned into the tangent plane at
            constant length, then advanced); the same for the walls.
        k_att (float): stiffness of the attractive well [energy / length^2] between grains
            out of contact, s <= r < r_c s (the paper's coated pairs; set it per pair of
            types with ``pair_params``, e.g. {("coated", "coated"): {"k_att": 0.05}}); 0: no
            well. Not applied to the floor.
        r_c (float): the well's reach in units of s = (d_i + d_j) / 2, > 1.
        bond_lifetime (float | None): None: a well pair attracts whenever s <= r < r_c s (the
            paper's rule). A time tau [time] (inf allowed): bond states as the mechanics
            engine's: a well pair bonds on contact, loses the bond beyond r_c s and, while
            stretched, at rate 1 / tau; it attracts only while bonded.
        contact_torque (bool): lever arm R - delta/2 (the contact point, conserves angular
            momentum) instead of R (LAMMPS's classic styles).
        pair_params (mapping): {(type_a, type_b): {name: value}} overrides of ``kn``, ``kt``,
            ``gamma_n``, ``restitution``, ``gamma_t``, ``mu``, the rolling, twisting and well
            parameters for one pair of types.
        floor_params (mapping): {name: value} overrides for grain-floor contacts (m_eff = m_i;
            restitution then refers to a grain of the type's mean size on the floor).
        normal (str): "hooke" (F_n = k_n delta - m_eff gamma_n v_n) or "hertz": F_n and
            F_t (springs and dashpots) times the contact radius sqrt(delta R_eff), R_eff = R_i
            R_j / (R_i + R_j) (R_i on a wall), so k_n is then [energy / length^3]; for every
            pair of types and the walls. Hertz takes gamma_n, not restitution (its e
            depends on the impact speed).
        floor_tangential (str): "hooke" (the floor's tangential spring is k_t, as a pair's)
            or "lammps_contact_radius" (k_t sqrt(delta R), the history rescaled on slip with
            k_t: what ``fix wall/gran hooke/history`` of LAMMPS 22 Jul 2025, the PyPI wheel,
            computes; for comparisons with it).
    """

    kn: float = 1.0
    kt: float | None = None
    gamma_n: float | None = None
    restitution: float | None = None
    gamma_t: float | None = None
    mu: float = 0.5
    k_roll: float = 0.0
    gamma_roll: float = 0.0
    mu_roll: float = 0.0
    k_att: float = 0.0
    r_c: float = 1.05
    bond_lifetime: float | None = None
    contact_torque: bool = False
    pair_params: Mapping = field(default_factory=dict)
    floor_params: Mapping = field(default_factory=dict)
    floor_tangential: str = "hooke"
    normal: str = "hooke"
    k_twist: float = 0.0
    gamma_twist: float = 0.0
    mu_twist: float = 0.0
    twisting: str = "sds"
    tangential: str = "classic"

    def __post_init__(self):
        if self.normal not in ("hooke", "hertz"):
            raise ValueError(f"normal: got {self.normal!r}; expected 'hooke' or 'hertz'")
        if self.twisting not in ("sds", "marshall"):
            raise ValueError(f"twisting: got {self.twisting!r}; expected 'sds' or 'marshall'")
        if self.tangential not in ("classic", "linear_history"):
            raise ValueError(f"tangential: got {self.tangential!r}; expected 'classic' or "
                             "'linear_history'")
        if self.bond_lifetime is not None and not (
                isinstance(self.bond_lifetime, int | float) and self.bond_lifetime > 0):
            raise ValueError(f"bond_lifetime: got {self.bond_lifetime!r}; expected None or a "
                             "time > 0 (inf: bonds break only beyond r_c)")
        if self.floor_tangential not in ("hooke", "lammps_contact_radius"):
            raise ValueError(f"floor_tangential: got {self.floor_tangential!r}; expected "
                             "'hooke' or 'lammps_contact_radius'")
        sets = [(self._resolve(self._base(), "HookeHistory"), "HookeHistory")]
        for key, over in dict(self.pair_params).items():
            if not (isinstance(key, tuple) and len(key) == 2):
                raise ValueError(f"pair_params: got key {key!r}; expected a pair of type names")
            where = f"pair_params[{key!r}]"
            sets.append((self._resolve({**self._base(), **self._checked(over, where)}, where),
                         where))
        sets.append((self._resolve({**self._base(),
                                    **self._checked(self.floor_params, "floor_params")},
                                   "floor_params"), "floor_params"))
        for p, where in sets:
            if self.normal == "hertz" and p["restitution"] is not None:
                raise ValueError(f"{where}: restitution: got a coefficient of restitution "
                                 "with normal='hertz'; expected gamma_n (a Hertz contact's e "
                                 "depends on the impact speed)")

    def _base(self):
        return {"kn": self.kn, "kt": self.kt, "gamma_n": self.gamma_n,
                "restitution": self.restitution, "gamma_t": self.gamma_t, "mu": self.mu,
                "k_roll": self.k_roll, "gamma_roll": self.gamma_roll, "mu_roll": self.mu_roll,
                "k_twist": self.k_twist, "gamma_twist": self.gamma_twist,
                "mu_twist": self.mu_twist, "k_att": self.k_att, "r_c": self.r_c}

    @staticmethod
    def _checked(over, where):
        over = dict(over)
        allowed = set(PARAM_NAMES) | {"restitution"}
        bad = sorted(set(over) - allowed)
        if bad:
            raise ValueError(f"{where}: unknown parameter(s) {bad}; expected some of "
                             f"{sorted(allowed)}")
        # an explicit gamma_n replaces an inherited restitution and the other way round
        if "gamma_n" in over and "restitution" not in over:
            over["restitution"] = None
        if "restitution" in over and "gamma_n" not in over:
            over["gamma_n"] = None
        return over

    @staticmethod
    def _resolve(p, where):
        """Checked values with the defaults filled in, gamma_n still None under a
        restitution (it needs the masses)."""
        kn = check_real(p["kn"], f"{where}: kn", low=0.0, low_open=True)
        kt = 2.0 / 7.0 * kn if p["kt"] is None else check_real(p["kt"], f"{where}: kt", low=0.0)
        e = p["restitution"]
        gn = p["gamma_n"]
        if e is not None and gn is not None:
            raise ValueError(f"{where}: got both gamma_n and restitution; expected one")
        if e is not None:
            e = check_real(e, f"{where}: restitution", low=0.0, high=1.0, low_open=True)
        elif gn is not None:
            gn = check_real(gn, f"{where}: gamma_n", low=0.0)
        else:
            gn = 0.0
        gt = p["gamma_t"]
        if gt is not None:
            gt = check_real(gt, f"{where}: gamma_t", low=0.0)
        mu = check_real(p["mu"], f"{where}: mu", low=0.0)
        roll = {name: check_real(p[name], f"{where}: {name}", low=0.0)
                for name in ("k_roll", "gamma_roll", "mu_roll", "k_twist", "gamma_twist",
                             "mu_twist")}
        k_att = check_real(p["k_att"], f"{where}: k_att", low=0.0)
        r_c = check_real(p["r_c"], f"{where}: r_c", low=1.0, low_open=True)
        return {"kn": kn, "kt": kt, "gamma_n": gn, "restitution": e, "gamma_t": gt, "mu": mu,
                **roll, "k_att": k_att, "r_c": r_c}

    def _row(self, p, meff):
        gn = p["gamma_n"]
        if gn is None:
            gn = gamma_from_restitution(p["restitution"], p["kn"], meff)
        gt = 0.5 * gn if p["gamma_t"] is None else p["gamma_t"]
        if self.twisting == "marshall":
            twist = 2.0
        else:
            twist = 1.0 if p["k_twist"] > 0.0 or p["gamma_twist"] > 0.0 else 0.0
        return [p["kn"], p["kt"], gn, gt, p["mu"], 1.0 if self.contact_torque else 0.0,
                1.0 if self.floor_tangential == "lammps_contact_radius" else 0.0,
                p["k_roll"], p["gamma_roll"], p["mu_roll"], p["k_att"], p["r_c"],
                1.0 if self.normal == "hertz" else 0.0,
                1.0 if self.tangential == "linear_history" else 0.0,
                p["k_twist"], p["gamma_twist"], p["mu_twist"], twist]

    def tables(self, types, ref_mass):
        """(S * S, NPARAM) pair table and (S, NPARAM) wall table for the type names
        ``types``; ``ref_mass`` (S,): the mass of each type's mean grain [mass] (for
        restitution)."""
        s = len(types)
        over = {}
        for (a, b), val in dict(self.pair_params).items():
            for name in (a, b):
                if name not in types:
                    raise ValueError(f"pair_params: type {name!r} is not one of {list(types)}")
            ia, ib = types.index(a), types.index(b)
            over[(ia, ib)] = over[(ib, ia)] = val
        pair = np.empty((s * s, _kg.NPARAM))
        for a in range(s):
            for b in range(s):
                p = {**self._base(), **self._checked(over.get((a, b), {}), "pair_params")}
                p = self._resolve(p, "pair_params")
                meff = ref_mass[a] * ref_mass[b] / (ref_mass[a] + ref_mass[b])
                pair[a * s + b] = self._row(p, meff)
        wall = np.empty((s, _kg.NPARAM))
        pw = self._resolve({**self._base(), **self._checked(self.floor_params, "floor_params")},
                           "floor_params")
        for a in range(s):
            wall[a] = self._row(pw, ref_mass[a])
            wall[a, _kg.KA] = 0.0
        return pair, wall


class GranularState:
    """Grains with translational and rotational state and their contact history.

    Attributes:
        box (Box): periodic in x, y, and in z unless a floor is given (then z must hold the
            grains, floor to top).
        positions (N, 3): wrapped positions [length]; ``images`` (N, 3) int64.
        diameters (N,) [length]; ``typeid`` (N,) int64 into ``types``.
        density (S,): mass density per type [mass / length^3].
        velocities, omegas (N, 3): [length / time], [1 / time].
        forces, torques (N, 3) or None: of the current state (None: computed at the next run).
        step (int): steps run; ``list_builds`` (int): list rebuilds during them.
        walls (tuple of Wall): the ``walls`` of the last run where they ended (moving plates
            advanced), to pass to the next one.
    The list, its history and the walls' history are private (``_engine``); a state that
    holds them continues a run bit for bit.
    """

    def __init__(self, box, positions, diameters, typeid=None, types=("uncoated", "coated"),
                 density=1.0, velocities=None, omegas=None, images=None):
        self.box = Box.from_box(box)
        pos = convert_array(positions, "positions", (None, 3)).copy()
        n = pos.shape[0]
        self.diameters = convert_array(diameters, "diameters", (n,)).copy()
        if np.any(self.diameters <= 0):
            raise ValueError("diameters: got a value <= 0; expected positive diameters")
        self.types = tuple(types)
        tid = np.zeros(n, np.int64) if typeid is None else np.asarray(typeid)
        if tid.shape != (n,) or not np.issubdtype(tid.dtype, np.integer):
            raise ValueError(f"typeid: got shape {tid.shape} dtype {tid.dtype}; expected ({n},) "
                             "integers")
        if n and (tid.min() < 0 or tid.max() >= len(self.types)):
            raise ValueError(f"typeid: got values outside 0..{len(self.types) - 1}")
        self.typeid = tid.astype(np.int64)
        rho = np.broadcast_to(np.asarray(density, float), (len(self.types),)).copy()
        if not np.all(np.isfinite(rho)) or np.any(rho <= 0):
            raise ValueError(f"density: got {rho}; expected positive values, one per type")
        self.density = rho
        self.velocities = (np.zeros((n, 3)) if velocities is None
                           else convert_array(velocities, "velocities", (n, 3)).copy())
        self.omegas = (np.zeros((n, 3)) if omegas is None
                       else convert_array(omegas, "omegas", (n, 3)).copy())
        img = np.zeros((n, 3), np.int64) if images is None else np.asarray(images, np.int64)
        self.images = img.copy()
        self.positions = pos
        self.forces = None
        self.torques = None
        self.step = 0
        self.list_builds = 0
        self.last_pair_forces = None
        self.walls = ()
        self._engine = None

    @classmethod
    def from_packing(cls, packing, density=1.0, velocities=None, omegas=None):
        """A state at rest (or with the given velocities) from a :class:`gelgrain.Packing`."""
        return cls(packing.box, packing.positions, packing.diameters, packing.typeid,
                   packing.types, density, velocities, omegas, packing.images)

    @property
    def n(self) -> int:
        return self.positions.shape[0]

    @property
    def masses(self) -> np.ndarray:
        """m = rho pi d^3 / 6 [mass] (LAMMPS's 4 pi / 3 R^3 rho)."""
        r = 0.5 * self.diameters
        return 4.0 * np.pi / 3.0 * r * r * r * self.density[self.typeid]

    @property
    def inertia(self) -> np.ndarray:
        """2/5 m R^2 [mass length^2]."""
        r = 0.5 * self.diameters
        return _kg.INERTIA * self.masses * r * r

    def unwrapped_positions(self) -> np.ndarray:
        return self.positions + self.images @ self.box.to_matrix().T

    def type_masses(self) -> np.ndarray:
        """Mass of a grain of each type's mean diameter (types without grains: the overall
        mean)."""
        out = np.empty(len(self.types))
        dmean = float(np.mean(self.diameters)) if self.n else 1.0
        for a in range(len(self.types)):
            sel = self.typeid == a
            d = float(np.mean(self.diameters[sel])) if np.any(sel) else dmean
            out[a] = self.density[a] * np.pi * d**3 / 6.0
        return out

    def copy(self) -> GranularState:
        c = GranularState.__new__(GranularState)
        c.__dict__.update({k: (v.copy() if isinstance(v, np.ndarray) else v)
                           for k, v in self.__dict__.items()})
        if self._engine is not None:
            c._engine = {k: (v.copy() if isinstance(v, np.ndarray) else v)
                         for k, v in self._engine.items()}
        return c

    def _pairs(self, bit):
        """The engine's entries with flag ``bit``, as (pairs (K, 2) i < j in this state's
        order, sorted; entry index (K,); sign (K,): -1 where the engine lists the pair as
        (j, i))."""
        e = self._engine
        perm = _perm(e, self.n)
        rows = np.repeat(np.arange(self.n), np.diff(e["start"]))
        sel = np.flatnonzero((e["touch"] & bit) != 0)
        a = perm[rows[sel]]
        b = perm[np.asarray(e["nbr"])[sel]]
        sign = np.where(a < b, 1.0, -1.0)
        pairs = np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1).astype(np.int64)
        order = np.lexsort((pairs[:, 1], pairs[:, 0]))
        return pairs[order], sel[order], sign[order]

    def bonds(self) -> np.ndarray:
        """The bonded pairs (K, 2) int64, i < j (with ``bond_lifetime``; empty otherwise)."""
        if self._engine is None:
            return np.empty((0, 2), np.int64)
        return self._pairs(_kg.BONDED)[0]

    def contacts(self):
        """The touching pairs and their tangential history: (pairs (K, 2) int64 with i < j,
        sorted, shear (K, 3) [length], of the pair as (i, j)); empty before the first run."""
        if self._engine is None:
            return np.empty((0, 2), np.int64), np.empty((0, 3))
        pairs, sel, sign = self._pairs(_kg.TOUCHING)
        return pairs, self._engine["hist"][sel, :3] * sign[:, None]

    def checkpoint_data(self) -> tuple[dict, dict]:
        """Everything a run needs to continue this state bit for bit, as (plain, arrays):
        JSON data and numpy arrays (the grains, forces, walls, and the engine's list with
        its contact, rolling, wall and bond history). :meth:`from_checkpoint_data` inverts
        it; :mod:`gelgrain.io.granular_gsd` stores it in a GSD frame."""
        arrays = {k: getattr(self, k) for k in _STATE_ARRAYS}
        for k in ("forces", "torques"):
            if getattr(self, k) is not None:
                arrays[k] = getattr(self, k)
        plain = {"box": self.box.to_list(), "types": list(self.types), "step": int(self.step),
                 "list_builds": int(self.list_builds),
                 "walls": [w.row() for w in self.walls], "engine": None}
        if self._engine is not None:
            eng = {}
            for k, v in self._engine.items():
                if isinstance(v, np.ndarray):
                    arrays[f"engine.{k}"] = v
                    eng[k] = "array"
                elif isinstance(v, tuple) and all(isinstance(b, bytes) for b in v):
                    for m, b in enumerate(v):
                        arrays[f"engine.{k}.{m}"] = np.frombuffer(b, np.uint8)
                    eng[k] = {"bytes": len(v)}
                elif isinstance(v, bool | int | float):
                    eng[k] = v
                else:
                    raise TypeError(f"checkpoint_data: engine entry {k!r} of type "
                                    f"{type(v).__name__} has no checkpoint form")
            plain["engine"] = eng
        return plain, {k: np.ascontiguousarray(v) for k, v in arrays.items()}

    @classmethod
    def from_checkpoint_data(cls, plain: Mapping, arrays: Mapping) -> GranularState:
        """The state of :meth:`checkpoint_data`'s (plain, arrays)."""
        missing = [k for k in _STATE_ARRAYS if k not in arrays]
        if missing:
            raise ValueError(f"checkpoint: arrays {missing} missing; expected {_STATE_ARRAYS}")
        a = arrays
        st = cls(Box(*plain["box"]), a["positions"], a["diameters"], a["typeid"],
                 tuple(plain["types"]), a["density"], a["velocities"], a["omegas"], a["images"])
        for k in ("forces", "torques"):
            if k in a:
                setattr(st, k, np.array(a[k], float).reshape(st.n, 3))
        st.step = int(plain["step"])
        st.list_builds = int(plain["list_builds"])
        st.walls = tuple(Wall.from_row(r) for r in plain["walls"])
        if plain.get("engine") is not None:
            eng = {}
            for k, v in plain["engine"].items():
                if v == "array":
                    eng[k] = np.array(a[f"engine.{k}"])
                    if k in ("hist", "whist") and eng[k].shape[1] < _kg.NHIST:
                        # a checkpoint written before the twist angle's column: no twist
                        eng[k] = np.pad(eng[k], ((0, 0), (0, _kg.NHIST - eng[k].shape[1])))
                elif isinstance(v, dict):
                    eng[k] = tuple(np.asarray(a[f"engine.{k}.{m}"], np.uint8).tobytes()
                                   for m in range(int(v["bytes"])))
                else:
                    eng[k] = v
            st._engine = eng
        return st


def _zlimits(state, floor):
    """The z range the grains must stay in. With a floor the box is not periodic in z: no
    pair may reach across its z faces (the range ends 2 diameters inside them, and a
    diameter below the floor). Without a floor the box is periodic in all three directions."""
    if floor is None:
        return -np.inf, np.inf
    h = state.box.to_matrix()
    half = 0.5 * h[2, 2]
    rmax = float(np.max(state.diameters)) if state.n else 1.0
    return max(-half + 2.0 * rmax, floor - rmax), half - 2.0 * rmax


def _prepare(state, model, dt, skin, floor, gravity, walls=()):
    # the kernels call the list builder's parallel regions: the threading layer must run
    # before a cached caller of them is the process's first numba call (docs/architecture.md)
    get_num_threads()
    if not isinstance(model, HookeHistory):
        raise TypeError(f"model: got {type(model).__name__}; expected HookeHistory")
    dt = check_real(dt, "dt", low=0.0, low_open=True)
    skin = check_real(skin, "skin", low=0.0, low_open=True)
    g = convert_array(gravity, "gravity", (3,))
    h = state.box.to_matrix()
    if abs(h[0, 2]) > 0 or abs(h[1, 2]) > 0:
        raise ValueError("box: got a tilt xz or yz; expected z perpendicular to x and y "
                         "(the floor is a plane z = const)")
    masses = state.masses
    pair, wall = model.tables(state.types, state.type_masses())
    # the shortest contact of any two grains present, and of a grain on the floor
    tcs = []
    s = len(state.types)
    hertz = model.normal == "hertz"
    if hertz:
        v_ref = _hertz_speed(state, g, walls)
        rad = 0.5 * state.diameters
    for a in range(s):
        ma = masses[state.typeid == a]
        if ma.size == 0:
            continue
        for b in range(s):
            mb = masses[state.typeid == b]
            if mb.size == 0:
                continue
            m1, m2 = ma.min(), mb.min()
            row = pair[a * s + b]
            if hertz:
                r1, r2 = rad[state.typeid == a].min(), rad[state.typeid == b].min()
                tcs.append(hertz_contact_time(row[_kg.KN], m1 * m2 / (m1 + m2),
                                              r1 * r2 / (r1 + r2), v_ref))
            else:
                tcs.append(contact_time(row[_kg.KN], row[_kg.GN], m1 * m2 / (m1 + m2)))
        if (floor is not None or walls) and hertz:
            tcs.append(hertz_contact_time(wall[a, _kg.KN], ma.min(),
                                          rad[state.typeid == a].min(), v_ref))
        elif floor is not None or walls:
            tcs.append(contact_time(wall[a, _kg.KN], wall[a, _kg.GN], ma.min()))
    tc = min(tcs) if tcs else math.inf
    if dt > tc / 10.0:
        raise TimeStepError(f"dt: got {dt!r}, {dt / tc:.3g} of the shortest contact time "
                            f"t_c = {tc:.6g}; expected at most t_c / 10")
    if floor is not None:
        floor = check_real(floor, "floor", low=-0.5 * h[2, 2], high=0.5 * h[2, 2])
    return dt, skin, g, h, masses, pair, wall, floor, tc, _wall_array(floor, tuple(walls or ()))


def _hertz_speed(state, gravity, walls):
    """The impact speed of the Hertz time-step check: the largest of twice the fastest
    grain's |v| + R |w|, the speed of a fall through the box's height sqrt(2 |g| L_z) and
    the walls' speeds (a turning plate's at the farthest grain); 1 (the reduced unit) when all
    are 0."""
    v = 0.0
    if state.n:
        spin = 0.5 * state.diameters * np.linalg.norm(state.omegas, axis=1)
        v = 2.0 * float(np.max(np.linalg.norm(state.velocities, axis=1) + spin))
    lz = state.box.to_matrix()[2, 2]
    v = max(v, math.sqrt(2.0 * float(np.linalg.norm(gravity)) * lz))
    for w in walls or ():
        # a turning plate's surface: as fast as its farthest point under a grain
        reach = (float(np.max(np.linalg.norm(state.positions - np.array(w.axis_point), axis=1)))
                 if state.n else 0.0)
        v = max(v, float(np.linalg.norm(w.velocity))
                + float(np.linalg.norm(w.angular_velocity)) * reach)
    return v if v > 0.0 else 1.0


def _perm(e, n):
    """The engine's order: the state's index of each of its grains (identity without one)."""
    if e is None or "perm" not in e:
        return np.arange(n)
    return e["perm"]


def _engine_for(e, g, factor, skin, h, zlo, zhi):
    """The list and history ``e`` (None: none yet), (re)built when absent or built with
    another skin or cutoff factor; ``g`` the grains' arrays in the engine's order (a build
    renumbers them in place, ``g["ids"]`` with them)."""
    if e is not None and e["skin"] == skin and e["factor"] == factor:
        return e
    n = g["pos"].shape[0]
    if e is None:
        e = {"start": np.zeros(n + 1, np.int64), "nbr": np.empty(0, np.int32),
             "hist": np.empty((0, _kg.NHIST)), "touch": np.empty(0, np.int8),
             "whist": np.zeros((n, _kg.NHIST)), "wtouch": np.zeros(n, np.int8)}
    ref = np.empty((n, 3))
    whist, wtouch = e["whist"].copy(), e["wtouch"].copy()
    start, nbr, code, hist, touch, status = _kg.rebuild(
        g["pos"], g["images"], g["vel"], g["omega"], g["f"], g["tq"], g["radius"], g["mass"],
        g["species"], g["ids"], whist, wtouch, h, factor, skin, e["start"],
        np.ascontiguousarray(e["nbr"], np.int32), e["hist"], e["touch"], ref, zlo, zhi)
    _raise(status, "granular list build")
    return {"start": start, "nbr": nbr, "code": code, "hist": hist, "touch": touch,
            "ref": ref, "whist": whist, "wtouch": wtouch, "skin": skin, "factor": factor}


def _engine_arrays(state, masses, perm):
    """The grains' arrays of a run in the engine's order ``perm`` (copies)."""
    n = state.n
    f = np.zeros((n, 3)) if state.forces is None else state.forces[perm]
    tq = np.zeros((n, 3)) if state.torques is None else state.torques[perm]
    return {"pos": state.positions[perm], "images": state.images[perm],
            "vel": state.velocities[perm], "omega": state.omegas[perm], "f": f, "tq": tq,
            "radius": 0.5 * state.diameters[perm], "mass": masses[perm],
            "species": state.typeid[perm], "ids": np.array(perm, np.int64)}


def _list_factor(pair):
    """The list's cutoff factor on s: the largest well reach, or 1 (contacts only)."""
    wells = pair[:, _kg.KA] > 0
    return float(max(1.0, pair[wells, _kg.RC].max())) if np.any(wells) else 1.0


def _raise(status, where):
    if status == _kg.STATUS_LEFT_BOX:
        raise GelgrainError(f"{where}: a grain left the allowed z range (between the floor "
                            "and the top of the box, 2 diameters from the periodic z faces); "
                            "make the box taller")
    raise_for_status(status, where)


def run(state: GranularState, model: HookeHistory, dt: float, n_steps: int,
        gravity=(0.0, 0.0, 0.0), floor: float | None = None, walls=(), skin: float = 0.3,
        drag: float = 0.0, verbose: bool = False, record: bool = False,
        seed: int = 0) -> GranularState:
    """Integrate ``n_steps`` velocity Verlet steps; returns a new state (``state`` is left
    unchanged).

    Args:
        state (GranularState): grains and their history.
        model (HookeHistory): contact model.
        dt (float): time step [time], at most a tenth of the shortest binary contact time
            (:func:`contact_time` over the pairs of types present and the floor), else
            :class:`TimeStepError` (Hertz: :func:`hertz_contact_time` of the smallest grains
            at the largest of twice the fastest grain's |v| + R |w|, sqrt(2 |g| L_z) and the
            walls' speeds).
        n_steps (int): steps, >= 0.
        gravity (3,): acceleration [length / time^2].
        floor (float | None): z of a fixed frictional plane below the grains [length] (the
            box is then not periodic in z).
        walls (sequence of Wall): more planes (plates, side walls), moving at their
            velocities; the returned state's ``walls`` holds them where they are at its end,
            to pass to the next run.
        skin (float): Verlet skin [length], > 0.
        drag (float): background damping rate [1 / time] (force -m drag v), >= 0.
        verbose (bool): print the fraction of the contact time used.
        record (bool): keep the contact forces of the last step in ``last_pair_forces``:
            (pairs (K, 2), force on the first grain (K, 3), floor force per grain (N, 3)).
        seed (int): seed of the bonds' breaking (with ``model.bond_lifetime``); the draw of a
            pair and step depends on (seed, step, i, j) only, so a continued run is the same.
    """
    n_steps = check_int(n_steps, "n_steps", low=0)
    seed = check_int(seed, "seed", low=0)
    drag = check_real(drag, "drag", low=0.0)
    dt, skin, g, h, masses, pair, wall, floor, tc, wa = _prepare(state, model, dt, skin, floor,
                                                                gravity, walls)
    tau = model.bond_lifetime
    p_break = 0.0 if tau is None or math.isinf(tau) else min(1.0, dt / tau)
    if verbose:
        print(f"granular run: dt = {dt:.6g} = t_c / {tc / dt:.3g}")
    out = state.copy()
    zlo, zhi = _zlimits(out, floor)
    # the stored forces hold for the same model, gravity and walls (where they are now)
    key = (pair.tobytes(), wall.tobytes(), g.tobytes(), wa.tobytes())
    carried = out._engine is not None and out._engine.get("key") == key
    factor = _list_factor(pair)
    # the run works in the engine's order (cell order, renumbered at each list build) and
    # puts the grains back in the state's order at its end
    ga = _engine_arrays(out, masses, _perm(out._engine, out.n))
    e = _engine_for(out._engine, ga, factor, skin, h, zlo, zhi)
    if e["whist"].shape[0] != out.n * wa.shape[0]:
        # another set of walls: their contacts start afresh
        e["whist"] = np.zeros((out.n * wa.shape[0], _kg.NHIST))
        e["wtouch"] = np.zeros(out.n * wa.shape[0], np.int8)
        carried = False
    # a state that carries its list and forces goes on bit for bit; otherwise the forces of
    # the current state first, the history not advanced (LAMMPS's setup)
    setup = out.forces is None or not carried
    ids = ga["ids"]
    start, nbr, code, hist, touch, status, builds, rec, wrec = _kg.run_steps(
        ga["pos"], ga["images"], ga["vel"], ga["omega"], ga["f"], ga["tq"], ga["radius"],
        ga["mass"], ga["species"], ids, len(out.types), pair, wall, wa, g, h, factor, skin,
        dt, n_steps, setup, e["start"], np.ascontiguousarray(e["nbr"], np.int32), e["code"],
        e["hist"], e["touch"], e["ref"], e["whist"], e["wtouch"], zlo, zhi, drag,
        bool(record), model.bond_lifetime is not None, p_break, seed, state.step,
        force_chunks(out.n))
    _raise(status, "granular run")
    # the walls moved: the key of the forces' walls is where they are now
    key = (pair.tobytes(), wall.tobytes(), g.tobytes(), wa.tobytes())
    for name, arr in (("positions", "pos"), ("images", "images"), ("velocities", "vel"),
                      ("omegas", "omega")):
        getattr(out, name)[ids] = ga[arr]
    out.forces = np.empty((out.n, 3))
    out.torques = np.empty((out.n, 3))
    out.forces[ids] = ga["f"]
    out.torques[ids] = ga["tq"]
    e.update(start=start, nbr=nbr, code=code, hist=hist, touch=touch, key=key, perm=ids)
    out.walls = tuple(Wall.from_row(r) for r in wa[(0 if floor is None else 1):])
    out._engine = e
    out.last_pair_forces = None
    if record:
        pairs, sel, sign = out._pairs(_kg.TOUCHING)
        fw = np.empty_like(wrec)
        fw[ids] = wrec
        out.last_pair_forces = (pairs, rec[sel] * sign[:, None], fw)
    out.step = state.step + n_steps
    out.list_builds = state.list_builds + int(builds)
    if not (np.all(np.isfinite(out.positions)) and np.all(np.isfinite(out.velocities))):
        raise_for_status(1, "granular run")
    return out


def contact_forces(state: GranularState, model: HookeHistory, dt: float = 1e-3,
                   gravity=(0.0, 0.0, 0.0), floor: float | None = None, walls=()):
    """Forces and torques (N, 3) of the state's contacts with their current history (not
    advanced: LAMMPS's setup pass), gravity and the floor. ``dt`` only enters the time step
    check."""
    dt, _, g, h, masses, pair, wall, floor, _, wa = _prepare(state, model, dt, 0.3, floor,
                                                             gravity, walls)
    zlo, zhi = _zlimits(state, floor)
    if state._engine is not None:
        e = state._engine
        perm = _perm(e, state.n)
        start, nbr, code = e["start"], np.ascontiguousarray(e["nbr"], np.int32), e["code"]
        hist, touch = e["hist"].copy(), e["touch"].copy()
        whist, wtouch = e["whist"].copy(), e["wtouch"].copy()
        if whist.shape[0] != state.n * wa.shape[0]:
            whist = np.zeros((state.n * wa.shape[0], _kg.NHIST))
            wtouch = np.zeros(state.n * wa.shape[0], np.int8)
    else:
        perm = np.arange(state.n)
        pos = state.positions.copy()
        if not _kg.z_range_ok(_wrapped(pos, state.images.copy(), h), zlo, zhi):
            _raise(_kg.STATUS_LEFT_BOX, "contact_forces")
        start, nbr, code, status = build_list(pos, state.diameters, h, _list_factor(pair), 0.0,
                                              True)
        _raise(status, "contact_forces")
        nbr = nbr.astype(np.int32)
        hist = np.zeros((nbr.shape[0], _kg.NHIST))
        touch = np.zeros(nbr.shape[0], np.int8)
        whist = np.zeros((state.n * wa.shape[0], _kg.NHIST))
        wtouch = np.zeros(state.n * wa.shape[0], np.int8)
    ga = _engine_arrays(state, masses, perm)
    if state._engine is None:
        ga["pos"] = pos
    f = np.empty((state.n, 3))
    tq = np.empty((state.n, 3))
    _kg.all_forces(ga["pos"], ga["vel"], ga["omega"], ga["radius"], ga["mass"], ga["species"],
                   len(state.types), pair, wall, wa, g, start, nbr, code, shift_table(h), hist,
                   touch, whist, wtouch, dt, False, f, tq, np.empty((0, 3)),
                   np.empty((0, 3)), model.bond_lifetime is not None, 0.0, 0, state.step, 0.0,
                   *_buffers(state.n), pair_rows(start), np.empty(nbr.shape[0], np.int64),
                   ga["ids"])
    fu = np.empty_like(f)
    tu = np.empty_like(tq)
    fu[perm] = f
    tu[perm] = tq
    return fu, tu


def _buffers(n):
    """The pair loop's per-chunk force and torque buffers (C, N, 3), zero, and their row
    marks and lists (C, N) (C = 1: none)."""
    c = force_chunks(n)
    if c <= 1:
        return (np.empty((1, 0, 3)), np.empty((1, 0, 3)), np.zeros((1, 0), np.int8),
                np.empty((1, 0), np.int32))
    return (np.zeros((c, n, 3)), np.zeros((c, n, 3)), np.zeros((c, n), np.int8),
            np.empty((c, n), np.int32))


def _wrapped(pos, img, h):
    _kbox.wrap_positions_serial(pos, img, h)
    return pos


def kinetic_energy(state: GranularState) -> tuple[float, float]:
    """Translational and rotational kinetic energy [energy]."""
    m = state.masses
    et = 0.5 * float(np.sum(m * np.sum(state.velocities**2, axis=1)))
    er = 0.5 * float(np.sum(state.inertia * np.sum(state.omegas**2, axis=1)))
    return et, er


def potential_energy(state: GranularState, model: HookeHistory, gravity=(0.0, 0.0, 0.0),
                     floor: float | None = None, walls=()) -> float:
    """Elastic energy of the contacts (k_n delta^2 / 2 normal, k_t |xi|^2 / 2, k_roll
    |xi_r|^2 / 2 and k_twist theta^2 / 2 (sds) of the stored history, pairs and floor) plus
    the gravitational -m g . r (r unwrapped) [energy]."""
    _, _, g, h, masses, pair, wall, floor, _, wa = _prepare(state, model, 1e-12, 0.3, floor,
                                                            gravity, walls)
    if state._engine is not None:
        # the run's list (positions moved less than its skin since it was built)
        en = state._engine
        perm = _perm(en, state.n)
        pos, start, code = state.positions, en["start"], en["code"]
        nbr = perm[en["nbr"]]
    else:
        perm = np.arange(state.n)
        pos = state.positions.copy()
        _wrapped(pos, state.images.copy(), h)
        start, nbr, code, status = build_list(pos, state.diameters, h, _list_factor(pair), 0.0,
                                              True)
        _raise(status, "potential_energy")
    rows = perm[np.repeat(np.arange(state.n), np.diff(start))]
    t = shift_table(h)
    d = pos[nbr] + t[code] - pos[rows]
    r = np.linalg.norm(d, axis=1)
    s = 0.5 * (state.diameters[rows] + state.diameters[nbr])
    q = state.typeid[rows] * len(state.types) + state.typeid[nbr]
    inside = r < s
    e = 0.5 * float(np.sum(pair[q[inside], _kg.KN] * (s - r)[inside] ** 2))
    # the well, as the engine's pair formula (not shifted: u = k_att/2 (r - s)^2 inside it)
    well = ~inside & (r < pair[q, _kg.RC] * s)
    if model.bond_lifetime is not None:
        if state._engine is None:
            well[:] = False
        else:
            well &= (state._engine["touch"] & _kg.BONDED) != 0
    e += 0.5 * float(np.sum(pair[q[well], _kg.KA] * (r - s)[well] ** 2))
    for w in wa:
        dist = np.abs((pos - w[:3]) @ w[3:6])
        delta = np.maximum(0.5 * state.diameters - dist, 0.0)
        e += 0.5 * float(np.sum(wall[state.typeid, _kg.KN] * delta**2))
    if state._engine is not None:
        en = state._engine
        qe = state.typeid[rows] * len(state.types) + state.typeid[nbr]
        # a pair's history holds while it touches (the rows of others are stale)
        on = (en["touch"] & _kg.TOUCHING) != 0
        for col, kcol in ((slice(0, 3), _kg.KT), (slice(3, 6), _kg.KR), (slice(6, 7), _kg.KTW)):
            e += 0.5 * float(np.sum(pair[qe[on], kcol]
                                    * np.sum(en["hist"][on][:, col] ** 2, axis=1)))
            nw = en["whist"].shape[0] // max(state.n, 1)
            e += 0.5 * float(np.sum(wall[np.repeat(state.typeid[perm], nw), kcol]
                                    * np.sum(en["whist"][:, col] ** 2, axis=1)))
    e -= float(np.sum(masses * (state.unwrapped_positions() @ g)))
    return e


def bond_well_pairs(state: GranularState, model: HookeHistory) -> GranularState:
    """A copy of ``state`` in which every listed pair with a well (k_att > 0) within its reach
    r < r_c s is bonded: with ``model.bond_lifetime`` these are the bonds the lifetime then
    breaks (a sample prepared under the paper's rule, attraction wherever s <= r < r_c s, keeps
    its network when a lifetime is switched on). ``state`` must have run (it holds the list)."""
    if state._engine is None:
        raise ValueError("state: no list yet; expected a state that has run")
    out = state.copy()
    e = out._engine
    pair, _ = model.tables(state.types, state.type_masses())
    # the list is in the engine's (cell) order: its grain k is grain perm[k] of the state
    perm = _perm(e, state.n)
    rows = perm[np.repeat(np.arange(state.n), np.diff(e["start"]))]
    nbr = perm[np.asarray(e["nbr"])]
    t = shift_table(state.box.to_matrix())
    d = out.positions[nbr] + t[e["code"]] - out.positions[rows]
    r = np.linalg.norm(d, axis=1)
    s = 0.5 * (state.diameters[rows] + state.diameters[nbr])
    q = state.typeid[rows] * len(state.types) + state.typeid[nbr]
    sel = (pair[q, _kg.KA] > 0) & (r < pair[q, _kg.RC] * s)
    e["touch"][sel] |= _kg.BONDED
    return out


def angular_momentum(state: GranularState, origin=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Total angular momentum sum m (r - origin) x v + I w [mass length^2 / time] (r
    unwrapped)."""
    r = state.unwrapped_positions() - np.asarray(origin, float)
    m = state.masses
    return (np.sum(m[:, None] * np.cross(r, state.velocities), axis=0)
            + np.sum(state.inertia[:, None] * state.omegas, axis=0))


__all__ = ["DEFAULT_GAMMA_ROLL", "DEFAULT_K_ROLL", "DEFAULT_MU", "DEFAULT_MU_ROLL", "FLOOR_MU",
           "FLOOR_MU_ROLL", "GranularState", "HookeHistory", "TimeStepError", "Wall",
           "angular_momentum", "bond_well_pairs", "contact_forces", "contact_time",
           "gamma_from_restitution", "hertz_contact_time", "kinetic_energy", "potential_energy",
           "run"]
