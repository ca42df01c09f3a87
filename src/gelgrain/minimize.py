"""Energy minimisation with FIRE; the whole loop (and neighbour-list rebuilds) runs in numba.

References: Bitzek et al., PRL 97, 170201 (2006), doi:10.1103/PhysRevLett.97.170201 (FIRE);
Guenole et al., Comput. Mater. Sci. 175, 109584 (2020), doi:10.1016/j.commatsci.2020.109584
(FIRE 2.0). Time is in units of sqrt(m / k) with m = 1.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from ._config import force_chunks, get_num_threads, team_threads, wave_mode
from ._kernels import fire as _kfire
from ._validate import check_int, check_real, convert_array
from .errors import raise_for_status
from .packing import Packing, from_system
from .potentials import Harmonic

REASONS = {_kfire.REASON_FORCE: "force", _kfire.REASON_ENERGY: "energy",
           _kfire.REASON_MAX_STEPS: "max_steps"}
VARIANTS = {"fire": 0, "fire2": 1}

#: default skin of FIRE's inner neighbour list [length] (see :func:`fire`)
INNER_SKIN = 0.05


@dataclass(frozen=True)
class FireParams:
    """FIRE parameters (Bitzek 2006 / Guenole 2020 defaults).

    Args:
        dt (float): initial time step [time].
        dt_max (float): largest time step [time].
        dt_min (float): smallest time step (FIRE 2.0) [time].
        n_min (int): steps with P > 0 before dt grows (N_delay in FIRE 2.0).
        f_inc, f_dec (float): time-step growth and cut factors.
        alpha (float): initial mixing parameter (0.1 FIRE, 0.25 FIRE 2.0 recommended).
        f_alpha (float): mixing decay factor.
        mass (float): particle mass [mass].
    """

    dt: float = 0.1
    dt_max: float = 0.4
    dt_min: float = 0.002
    n_min: int = 5
    f_inc: float = 1.1
    f_dec: float = 0.5
    alpha: float = 0.1
    f_alpha: float = 0.99
    mass: float = 1.0

    def to_array(self) -> np.ndarray:
        for name in ("dt", "dt_max", "dt_min", "f_inc", "mass"):
            check_real(getattr(self, name), name, low=0.0, low_open=True)
        check_real(self.f_dec, "f_dec", low=0.0, high=1.0, low_open=True, high_open=True)
        check_real(self.alpha, "alpha", low=0.0, high=1.0)
        check_real(self.f_alpha, "f_alpha", low=0.0, high=1.0, low_open=True)
        check_int(self.n_min, "n_min", low=0)
        if self.dt_max < self.dt:
            raise ValueError(f"dt_max: got {self.dt_max}; expected dt_max >= dt = {self.dt}")
        return np.array([self.dt, self.dt_max, self.dt_min, self.n_min, self.f_inc, self.f_dec,
                         self.alpha, self.f_alpha, self.mass], dtype=np.float64)


@dataclass
class FireState:
    """The FIRE state between two calls (JAX MD's split of state and step): particle velocities
    and the integrator's scalars, so a long minimisation can stop, checkpoint and continue.

    Attributes:
        velocities: (N, 3) float64 [length/time], in the packing's particle order.
        scalars: (7,) float64: dt [time], alpha, N_P>0 count, pending mixing a, b, reset flag,
            steps done so far.
    """

    velocities: np.ndarray
    scalars: np.ndarray

    @classmethod
    def fresh(cls, n: int) -> FireState:
        """A state that starts a new minimisation (zero velocities, initial dt and alpha)."""
        return cls(np.zeros((n, 3)), np.zeros(_kfire.N_STATE))

    @property
    def steps(self) -> int:
        """FIRE steps done so far with this state."""
        return int(self.scalars[_kfire.S_STEPS])

    def to_dict(self) -> dict:
        """Arrays for :class:`gelgrain.io.checkpoint.Checkpoint` state dicts."""
        return {"fire_velocities": self.velocities, "fire_scalars": self.scalars}

    @classmethod
    def from_dict(cls, d: dict) -> FireState:
        return cls(np.array(d["fire_velocities"], dtype=np.float64),
                   np.array(d["fire_scalars"], dtype=np.float64))


@dataclass(frozen=True)
class MinimizeResult:
    """Outcome of a minimisation.

    Attributes:
        converged (bool): True when the stop was on the force or energy criterion, never on the
            step cap.
        reason (str): ``"force"`` (max |F_i| < ftol), ``"energy"`` (E < etol) or ``"max_steps"``.
        steps (int): FIRE iterations.
        energy (float): final total energy [energy].
        fmax (float): final max |F_i| [energy/length].
        rebuilds (int): neighbour-list builds from the cells.
        filters (int): filterings of the inner list from the cell-built one (0 with one list).
        state (FireState): the FIRE state at the end (pass it to :func:`fire` to continue).
        escaped (int): fast movers handled apart from the two-level list, each counted once
            per list build (:mod:`gelgrain._kernels.escape`).
    """

    converged: bool
    reason: str
    steps: int
    energy: float
    fmax: float
    rebuilds: int
    filters: int = 0
    state: FireState | None = field(default=None, repr=False, compare=False)
    escaped: int = 0

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("state", None)
        return d


def fire(system, potential: Harmonic | None = None, *, ftol: float = 1e-10,
         etol: float = -np.inf, max_steps: int = 1_000_000, variant: str = "fire",
         params: FireParams | None = None, skin: float = 0.3,
         inner_skin: float = INNER_SKIN,
         state: FireState | None = None) -> tuple[Packing, MinimizeResult]:
    """Minimise the energy of a packing with FIRE at fixed box and diameters.

    Args:
        system: the starting configuration (not modified).
        potential (Harmonic): the interaction (default :class:`Harmonic()`).
        ftol (float): stop when max_i |F_i| < ftol [energy/length].
        etol (float): stop when the total energy < etol [energy] (the paper's protocol uses 1e-3).
        max_steps (int): iteration cap; reaching it gives ``converged=False``.
        variant (str): ``"fire"`` (Bitzek 2006, default: fewest steps on these packings, see
            ``benchmarks/``) or ``"fire2"`` (FIRE 2.0).
        params (FireParams): FIRE constants; FIRE 2.0 defaults use alpha = 0.25 and n_min = 20
            unless given.
        skin (float): Verlet skin [length]: pairs closer than their cutoff + skin are listed,
            and the list is rebuilt from the cells when the two largest displacements since
            its build add up to more than ``skin``.
        inner_skin (float): skin of a second, shorter list [length] that the force loop runs
            over: the listed pairs closer than their cutoff + inner_skin, filtered again from
            the first list whenever the particles moved by as much (two largest displacements
            added up), or by what the first list has left of its skin if that is less; a
            cheap pass over the list instead of a cell search. Under fast motion (filterings
            fewer than 4 steps apart) the first list is used alone. Both lists are
            exact (no pair within its cutoff is left out); the results differ from a single
            list at rounding level only (force sums in another order). Default 0.05: 31% fewer
            pairs at phi = 0.66, 8-17% faster steps (``benchmarks/``). 0, or >= skin: one list.
            With both lists, the few fastest grains (at most max(8, N/512) per list build)
            leave them at a filtering and have their pairs searched apart, so the others'
            lists last as long as their own motion allows (``result.escaped``).
        state (FireState): continue a minimisation from this state (``result.state`` of an
            earlier call on the same particles); None starts afresh. Splitting a minimisation
            into continued calls of fixed length gives the same result every time (the split
            points, where the neighbour list is rebuilt, are part of the protocol).

    Returns:
        (packing, result): a new packing and a :class:`MinimizeResult`.
    """
    p = from_system(system).copy()
    potential = potential or Harmonic()
    ftol = check_real(ftol, "ftol", low=0.0)
    if not (isinstance(etol, int | float) and not np.isnan(etol)):
        raise ValueError(f"etol: got {etol!r}; expected a number (or -inf to disable)")
    max_steps = check_int(max_steps, "max_steps", low=0)
    skin = check_real(skin, "skin", low=0.0)
    inner_skin = check_real(inner_skin, "inner_skin", low=0.0)
    if variant not in VARIANTS:
        raise ValueError(f"variant: got {variant!r}; expected one of {sorted(VARIANTS)}")
    if params is None:
        params = FireParams(alpha=0.25, n_min=20) if variant == "fire2" else FireParams()
    kmat, kamat, rcmat = potential.matrices(p.types)
    factor = potential.cutoff_factor(p)
    if state is None:
        st = FireState.fresh(p.n)
    else:
        st = FireState(convert_array(state.velocities, "state.velocities", (p.n, 3)).copy(),
                       convert_array(state.scalars, "state.scalars", (_kfire.N_STATE,)).copy())
    out = _kfire.fire_minimize(
        p.positions, p.images, p.diameters, p.typeid, kmat, kamat, rcmat, potential.shift_well,
        p.box.to_matrix(), factor, skin, inner_skin, ftol, float(etol), max_steps,
        params.to_array(), VARIANTS[variant], st.velocities, st.scalars, force_chunks(p.n),
        get_num_threads() == 1, team_threads(), wave_mode(p.n))
    steps, reason, e, fmax, rebuilds, filters, status, escaped = out[:8]
    raise_for_status(status, "fire")
    res = MinimizeResult(reason != _kfire.REASON_MAX_STEPS, REASONS[int(reason)], int(steps),
                         float(e), float(fmax), int(rebuilds), int(filters), st,
                         int(escaped))
    p.metadata["energy"] = res.energy
    return p, res
