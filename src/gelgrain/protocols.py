"""Packing generation: size distributions and random-close-packing protocols.

* :func:`paper_protocol` (default): the protocol of Fujio et al. (after Xi 2005 / Clarke & Wiley
  1987): random positions at phi0 = 0.645, FIRE minimisation; while the minimised total energy is
  >= ``energy_tol`` (1e-3), shrink every diameter by the factor (1 - ``shrink``) (default
  ``shrink = 1e-3``, i.e. phi drops by about 0.3 % per step) and minimise again. A minimisation
  stops early as soon as the total energy drops below ``energy_tol``: that state is the result.
* :func:`bisection_protocol`: O'Hern et al. (PRE 68, 011306, 2003) compress/decompress bisection
  to the jamming point phi_J, where the energy per particle lies in [1e-16, 2e-16].

Lengths are in units of the mean diameter: every distribution is rescaled to mean exactly 1.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ._validate import check_int, check_real
from ._version import __version__
from .box import Box
from .errors import ConvergenceError
from .minimize import FireParams, FireState, MinimizeResult, fire
from .mixture.sizes import truncated_normal
from .packing import Packing
from .potentials import Harmonic

DISTRIBUTIONS = ("gaussian", "mono", "bidisperse")
GAUSSIAN_TRUNCATION = 2.5  # in standard deviations


def diameters(n: int, distribution: str = "gaussian", polydispersity: float = 0.2, seed=0,
              size_ratio: float = 1.4) -> np.ndarray:
    """Draw ``n`` diameters with mean exactly 1 [length].

    Args:
        n (int): number of grains, >= 2.
        distribution (str): ``"gaussian"`` (normal with CV ``polydispersity``, values outside
            mean +- 2.5 standard deviations redrawn, then rescaled to mean 1; the realised CV is
            slightly below the nominal one, about 0.96 p), ``"mono"`` or ``"bidisperse"`` (50:50
            mixture with diameter ratio ``size_ratio``).
        polydispersity (float): p = std / mean for the Gaussian [dimensionless], in [0, 0.4).
        seed: seed for ``numpy.random.default_rng``.
        size_ratio (float): large/small diameter ratio for the bidisperse mixture.
    """
    n = check_int(n, "n", low=2)
    if distribution not in DISTRIBUTIONS:
        raise ValueError(f"distribution: got {distribution!r}; expected one of {DISTRIBUTIONS}")
    p = check_real(polydispersity, "polydispersity", low=0.0, high=0.4, high_open=True)
    rng = np.random.default_rng(seed)
    if distribution == "mono":
        return np.ones(n)
    if distribution == "bidisperse":
        r = check_real(size_ratio, "size_ratio", low=1.0)
        d = np.where(np.arange(n) < n // 2, 1.0, r)
        rng.shuffle(d)
        return d / d.mean()
    d = truncated_normal(n, 1.0, p, GAUSSIAN_TRUNCATION, rng)
    return d / d.mean()


def size_stats(d) -> dict:
    """Realised mean, CV (std/mean) and skewness of a diameter array."""
    d = np.asarray(d, dtype=np.float64)
    m = float(d.mean())
    sd = float(d.std())
    skew = float(np.mean((d - m) ** 3) / sd**3) if sd > 0 else 0.0
    return {"mean": m, "cv": sd / m, "skewness": skew, "min": float(d.min()), "max": float(d.max())}


def _seed_sequence(seed) -> np.random.SeedSequence:
    return seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)


def random_packing(d, phi: float, seed=0, types=("uncoated", "coated"), typeid=None) -> Packing:
    """Uniformly random positions of spheres with diameters ``d`` in a cube at packing fraction phi.

    Args:
        d: (N,) diameters [length].
        phi (float): packing fraction in (0, 1).
        seed: RNG seed or ``numpy.random.SeedSequence`` (positions use a stream independent of
            the diameters').
        types (tuple): type names.
        typeid: (N,) type indices (default all 0).
    """
    d = np.asarray(d, dtype=np.float64)
    phi = check_real(phi, "phi", low=0.0, high=1.0, low_open=True, high_open=True)
    vol = np.pi / 6.0 * np.sum(d**3)
    L = (vol / phi) ** (1.0 / 3.0)
    rng = np.random.default_rng(_seed_sequence(seed).spawn(2)[1])
    pos = (rng.random((len(d), 3)) - 0.5) * L
    return Packing(Box.cube(L), pos, d, typeid=typeid, types=types)


def _scale_to_phi(p: Packing, phi: float) -> Packing:
    """Rescale diameters (box fixed) so the packing fraction is ``phi``."""
    f = (phi / p.phi) ** (1.0 / 3.0)
    q = p.copy()
    q.diameters = q.diameters * f
    return q


def paper_protocol(n: int = 10000, *, distribution: str = "gaussian", polydispersity: float = 0.2,
                   phi0: float = 0.645, energy_tol: float = 1e-3, shrink: float = 1e-3,
                   ftol: float = 1e-8, max_steps_per_stage: int = 50000, max_stages: int = 500,
                   seed=0, variant: str = "fire", fire_params: FireParams | None = None,
                   progress=None, diameters_in=None, typeid=None,
                   types=("uncoated", "coated"), checkpoint=None,
                   checkpoint_every: int | None = None) -> Packing:
    """The paper's random-close-packing protocol (see the module docstring).

    Args:
        n (int): number of grains, >= 2.
        distribution, polydispersity: see :func:`diameters`.
        phi0 (float): initial (over)packing fraction, in (0, 1).
        energy_tol (float): target total energy [energy]; the result has E < energy_tol.
        shrink (float): relative diameter decrement per stage, in (0, 0.1].
        ftol (float): force tolerance of each stage [energy/length]: a stage that converges with
            E >= energy_tol is jammed and triggers a shrink.
        max_steps_per_stage (int): FIRE step cap per stage (a capped stage also shrinks).
        max_stages (int): give up (ConvergenceError) after this many stages.
        seed: RNG seed.
        variant (str): FIRE variant.
        progress: optional callable(stage, phi, energy) called after each stage.
        diameters_in: optional (N,) diameters [length] to pack instead of drawing them (e.g.
            per-species distributions drawn before packing); ``n``, ``distribution`` and
            ``polydispersity`` are then ignored.
        typeid: optional (N,) type indices carried through the protocol (species drawn before
            packing); the protocol itself is purely repulsive.
        types (tuple): type names for ``typeid``.
        checkpoint: path of a GSD checkpoint file (:class:`gelgrain.io.checkpoint.
            Checkpoint`). Each stage runs in continued FIRE calls of ``checkpoint_every`` steps
            and the state (packing, stage, FIRE velocities and scalars) is saved after each; a
            call with an existing checkpoint of the same parameters resumes from it and gives
            the packing an uninterrupted run with the same ``checkpoint_every`` gives. The file
            is removed when the protocol ends.
        checkpoint_every (int): FIRE steps between checkpoints (default 5000 with a
            checkpoint; part of the protocol's parameters, since the calls' boundaries rebuild
            the neighbour list).

    Returns:
        Packing: with metadata protocol, parameters, seed, version, phi, energy, pressure, Z,
        stages, steps and wall time.
    """
    t0 = time.perf_counter()
    n = check_int(n, "n", low=2)
    phi0 = check_real(phi0, "phi0", low=0.0, high=1.0, low_open=True, high_open=True)
    energy_tol = check_real(energy_tol, "energy_tol", low=0.0, low_open=True)
    shrink = check_real(shrink, "shrink", low=0.0, high=0.1, low_open=True)
    max_stages = check_int(max_stages, "max_stages", low=1)
    if diameters_in is None:
        d = diameters(n, distribution, polydispersity, seed)
    else:
        d = np.array(diameters_in, dtype=np.float64)
        if d.ndim != 1 or d.size < 2 or not np.all(np.isfinite(d)) or np.any(d <= 0):
            raise ValueError("diameters_in: expected a 1D array of >= 2 positive finite diameters")
        n = d.size
        distribution = "given"
    p = random_packing(d, phi0, seed, types=types, typeid=typeid)
    _check_box_fits(p, n, phi0)
    pot = Harmonic(k_att=0.0)
    chunk = max_steps_per_stage
    ckpt = None
    ck_params = None
    if checkpoint is not None:
        from .io.checkpoint import Checkpoint

        chunk = check_int(5000 if checkpoint_every is None else checkpoint_every,
                          "checkpoint_every", low=1)
        ckpt = Checkpoint(checkpoint, every=1)
        ck_params = {"n": int(n), "distribution": distribution, "polydispersity": polydispersity,
                     "phi0": phi0, "energy_tol": energy_tol, "shrink": shrink, "ftol": ftol,
                     "max_steps_per_stage": max_steps_per_stage, "variant": variant,
                     "seed": _seed_repr(seed), "checkpoint_every": chunk}
    total_steps = 0
    first_stage = 0
    stage_steps = 0
    fstate = None
    if ckpt is not None:
        restart = ckpt.load()
        if restart is not None:
            st = restart.state
            if st.get("params") != ck_params:
                raise ValueError(f"checkpoint {checkpoint}: it belongs to other parameters "
                                 f"({st.get('params')}); remove it or use another path")
            p = restart.packing
            first_stage, stage_steps, total_steps = st["stage"], st["stage_steps"], st["steps"]
            fstate = FireState.from_dict(st) if st["has_fire"] else None
    res: MinimizeResult | None = None
    stage = first_stage
    for stage in range(first_stage, max_stages):
        while True:
            p, res = fire(p, pot, ftol=ftol, etol=energy_tol,
                          max_steps=min(chunk, max_steps_per_stage - stage_steps),
                          variant=variant, params=fire_params, state=fstate)
            total_steps += res.steps
            stage_steps += res.steps
            fstate = res.state
            if res.reason != "max_steps" or stage_steps >= max_steps_per_stage:
                break
            if ckpt is not None:
                ckpt.save(total_steps, p, {"params": ck_params, "stage": stage,
                                           "stage_steps": stage_steps, "steps": total_steps,
                                           "has_fire": True, **fstate.to_dict()})
        if progress is not None:
            progress(stage, p.phi, res.energy)
        if res.energy < energy_tol:
            break
        p = p.replace(diameters=p.diameters * (1.0 - shrink))
        fstate = None
        stage_steps = 0
        if ckpt is not None:
            ckpt.save(total_steps, p, {"params": ck_params, "stage": stage + 1, "stage_steps": 0,
                                       "steps": total_steps, "has_fire": False})
    else:
        raise ConvergenceError(
            f"paper_protocol: energy still {res.energy:.3e} >= energy_tol = {energy_tol} after "
            f"{max_stages} stages (phi = {p.phi:.4f}); raise max_stages or shrink")
    if ckpt is not None:
        ckpt.clear()
    params = {"n": n, "distribution": distribution, "polydispersity": polydispersity,
              "phi0": phi0, "energy_tol": energy_tol, "shrink": shrink, "ftol": ftol,
              "max_steps_per_stage": max_steps_per_stage, "variant": variant}
    if ckpt is not None:
        params["checkpoint_every"] = chunk
    return _finish(p, "paper", params, seed, t0, stages=stage + 1, steps=total_steps,
                   d_stats=size_stats(d))


def _check_box_fits(p: Packing, n: int, phi0: float, skin: float = 0.3) -> None:
    """Refuse, before any step, a box too small for FIRE's neighbour list: the reach of a pair
    (largest diameter + skin) must stay below half the box width (the box keeps its size while
    the grains shrink, so the first stage is the tightest)."""
    w = float(np.min(p.box.perpendicular_widths))
    reach = float(np.max(p.diameters)) + skin
    if reach >= 0.5 * w:
        n_min = math.ceil(n * (2.0 * reach / w) ** 3 * 1.05)
        raise ValueError(f"n: got {n} grains, a box {w:.3g} wide at phi0 = {phi0}; the pair "
                         f"reach (largest diameter {reach - skin:.3g} + skin {skin}) must stay "
                         f"below half of it: expected more grains (about {n_min} or more for "
                         "these diameters)")


def _finish(p: Packing, protocol: str, params: dict, seed, t0: float, **extra) -> Packing:
    from . import potentials
    from .analysis.contacts import backbone

    pot = Harmonic(k_att=0.0)
    e = potentials.energy(p, pot)
    bb = backbone(p)
    p.metadata.update({
        "protocol": protocol, "parameters": params, "seed": _seed_repr(seed),
        "gelgrain_version": __version__, "phi": p.phi, "energy": e,
        "pressure": potentials.pressure(p, pot), "z_mean": bb["z_all"],
        "z_backbone": bb["z_backbone"], "rattler_fraction": bb["rattler_fraction"],
        "wall_time_s": time.perf_counter() - t0,
    })
    p.metadata.update(extra)
    return p


def _seed_repr(seed):
    if isinstance(seed, np.random.SeedSequence):
        return {"entropy": str(seed.entropy), "spawn_key": list(seed.spawn_key)}
    return seed


def bisection_protocol(n: int = 1000, *, distribution: str = "mono", polydispersity: float = 0.2,
                       phi_start: float = 0.60, dphi: float = 2e-3, e_low: float = 1e-16,
                       e_high: float = 2e-16, ftol: float = 1e-13, max_steps: int = 200000,
                       max_minimizations: int = 200, seed=0, variant: str = "fire",
                       progress=None) -> Packing:
    """Compress/decompress bisection to the jamming point (O'Hern et al. 2003).

    From random positions at ``phi_start`` the diameters grow by steps of ``dphi``; after each
    FIRE minimisation the state is jammed if the energy per particle U/N > ``e_high`` and unjammed
    if U/N < ``e_low`` (a minimisation stops early below ``e_low``). A jammed state is discarded
    and the last unjammed one compressed again by half the step. The search ends when
    e_low <= U/N <= e_high; the packing returned is that jammed state, with ``phi_J`` in its
    metadata.

    Args:
        n (int): grains.
        distribution, polydispersity: see :func:`diameters`.
        phi_start (float): initial packing fraction.
        dphi (float): initial packing-fraction step.
        e_low, e_high (float): window of energy per particle [energy].
        ftol (float): force tolerance of each minimisation [energy/length].
        max_steps (int): FIRE cap per minimisation.
        max_minimizations (int): give up after this many (ConvergenceError).
        seed: RNG seed.
    """
    t0 = time.perf_counter()
    n = check_int(n, "n", low=2)
    phi_start = check_real(phi_start, "phi_start", low=0.0, high=1.0, low_open=True, high_open=True)
    dphi = check_real(dphi, "dphi", low=0.0, high=0.1, low_open=True)
    if not 0 < e_low < e_high:
        raise ValueError(f"e_low, e_high: got {e_low}, {e_high}; expected 0 < e_low < e_high")
    d = diameters(n, distribution, polydispersity, seed)
    pot = Harmonic(k_att=0.0)
    p = random_packing(d, phi_start, seed)
    p, res = fire(p, pot, ftol=ftol, etol=e_low * n, max_steps=max_steps, variant=variant)
    last_unjammed = p
    total = res.steps
    step = dphi
    found = None
    for it in range(max_minimizations):
        trial = _scale_to_phi(last_unjammed, last_unjammed.phi + step)
        trial, res = fire(trial, pot, ftol=ftol, etol=e_low * n, max_steps=max_steps,
                          variant=variant)
        total += res.steps
        epp = res.energy / n
        if progress is not None:
            progress(it, trial.phi, epp)
        if epp < e_low:
            last_unjammed = trial
        elif epp > e_high:
            step *= 0.5
        else:
            found = trial
            break
        if step < 1e-14:
            found = trial
            break
    if found is None:
        raise ConvergenceError(
            f"bisection_protocol: no state with {e_low} <= U/N <= {e_high} after "
            f"{max_minimizations} minimisations (last phi = {last_unjammed.phi:.8f})")
    params = {"n": n, "distribution": distribution, "polydispersity": polydispersity,
              "phi_start": phi_start, "dphi": dphi, "e_low": e_low, "e_high": e_high,
              "ftol": ftol, "max_steps": max_steps, "variant": variant}
    return _finish(found, "bisection", params, seed, t0, phi_J=found.phi, minimizations=it + 2,
                   steps=total, d_stats=size_stats(d))


PROTOCOLS = {"paper": paper_protocol, "bisection": bisection_protocol}
