"""Unconfined compression test, the paper's figure 2: a horizontal plate at constant speed.

The sample (relaxed with attraction on, then settled under gravity when G > 0, both with the
preparation drag) is compressed by a frictional top plate (a moving
:class:`gelgrain.granular.Wall`) starting at the top of its highest grain and moving down at
speed v. Recorded: plate force F (the sum of the plate's contact forces on the grains, at the
last step of each record) and floor force; nominal stress
sigma = F / A0 and strain epsilon = dh / H0 with H0 the initial plate height. The curve goes
through the laboratory pipeline (:func:`gelgrain.analysis.stress_strain.stress_strain_curve`:
contact point and baseline, then :func:`~gelgrain.analysis.stress_strain.fit_modulus`: the
longest linear window), so simulated and measured moduli are fitted the same way.

Bulging: at every chunk the outer radius of the grains in a band at mid-height (|z - z_p/2| <
``band``) and at the base (z < 2 ``band``), from sqrt(2 <x^2 + y^2>) (uniform disc; for a block
the half-widths sqrt(3 <x^2>), sqrt(3 <y^2>), averaged); ``bulge = R_mid / R_base``.

Quasi-static check: the inertial number of the loading I = (v / H0) <d> sqrt(rho / P) with P
the weight per area at mid-height, W / (2 A0) (without gravity: the largest stress reached),
is reported in ``params["inertial_number"]``; the loading is quasi-static for I < 1e-3.

E1 and E2 (means over alpha in [0.4, 0.5] and [0.6, 1.0]) use
:func:`gelgrain.analysis.loading_rate.branch_moduli`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validate import check_int, check_real
from ..analysis.loading_rate import branch_moduli as _branch_moduli
from ..analysis.stress_strain import ModulusFit, fit_modulus, stress_strain_curve
from .hold import hold
from .samples import MIN_GRAINS, Sample, central_height
from .simulation import (
    MechanicsParams,
    Simulation,
    frames_from_state,
    frames_to_state,
    inertial_number,
    open_checkpoint,
)
from .walls import plate

__all__ = ["CompressResult", "branch_moduli", "compress", "radius_profile"]


def radius_profile(pos, sample: Sample, z_lo: float, z_hi: float) -> float:
    """Outer radius [length] of the grains with z_lo <= z < z_hi (NaN if fewer than 5)."""
    sel = (pos[:, 2] >= z_lo) & (pos[:, 2] < z_hi)
    if np.count_nonzero(sel) < 5:
        return math.nan
    x = pos[sel, 0] - pos[sel, 0].mean()
    y = pos[sel, 1] - pos[sel, 1].mean()
    if sample.shape == "block":
        return float(0.5 * (np.sqrt(3 * np.mean(x * x)) + np.sqrt(3 * np.mean(y * y))))
    return float(np.sqrt(2.0 * np.mean(x * x + y * y)))


@dataclass
class CompressResult:
    """Result of :func:`compress`.

    Attributes:
        strain, stress ((T,) float): raw records eps = (z_p0 - z_p)/H0 [-] and F/A0 [stress].
        plate_force, floor_force ((T,) float): wall forces [force].
        curve: the :class:`~gelgrain.analysis.stress_strain.StressStrainCurve` after contact
            detection.
        fit (ModulusFit or None): Young's modulus fit (None: no linear window / collapsed).
        E (float): Young's modulus [stress = k_n / <d>] (NaN without a fit).
        H0, A0 (float): initial plate height [length] and nominal area [length^2].
        settle_ratio (float): sample height after settling / before (1 without gravity).
        creep_speed (float): sinking speed of the central height over the last settling chunk
            [length/time] (0 without gravity); compare it with v.
        bulge_strain, bulge ((B,) float): strain and R_mid / R_base at the chunk ends.
        weight (float): total weight of the sample [force].
        frames (list of Packing): snapshots.
        params (dict): parameters, ``dt``, ``steps``, ``inertial_number`` and the
            ``pressure`` it is taken at.
        inertial_number (float): I of the loading (see the module doc).
        hold (dict): the creep once the plate stops (:func:`gelgrain.mechanics.hold.hold`;
            NaN values without ``hold_time``).
    """

    strain: np.ndarray
    stress: np.ndarray
    plate_force: np.ndarray
    floor_force: np.ndarray
    curve: object
    fit: ModulusFit | None
    E: float
    H0: float
    A0: float
    settle_ratio: float
    bulge_strain: np.ndarray
    bulge: np.ndarray
    weight: float
    frames: list = field(default_factory=list)
    params: dict = field(default_factory=dict)
    message: str = ""
    creep_speed: float = 0.0
    inertial_number: float = math.nan
    hold: dict = field(default_factory=dict)


def compress(sample: Sample, params: MechanicsParams | None = None, *, v: float = 2e-4,
             max_strain: float = 0.2, settle_steps: int = 50000, settle_chunk: int = 2500,
             creep_tol: float = 0.05, relax_steps: int = 5000, relax_ftol: float = 1e-5,
             n_records: int = 400, n_chunks: int = 20, n_frames: int = 10, band: float = 1.0,
             rtol: float = 1e-2, start_max: float = 0.4, progress=None,
             checkpoint=None, checkpoint_every: int = 10000,
             age_before_loading: bool = False, hold_time: float = 0.0,
             hold_records: int = 10) -> CompressResult:
    """Compress ``sample`` with a horizontal plate at speed ``v`` up to ``max_strain``.

    Args:
        sample (Sample): free-standing sample, >= 100 grains.
        params (MechanicsParams): model (gravity, tau, dt...).
        v (float): plate speed [<d> / time], > 0.
        max_strain (float): final strain dh/H0 [dimensionless], in (0, 1).
        settle_steps (int): most steps under gravity before the plate starts (when G > 0).
        settle_chunk (int): settling runs in chunks of this many steps and stops once the
            central height sinks slower than ``creep_tol * v`` over a chunk (a sample still
            creeping under its weight faster than the plate moves would never be loaded).
        creep_tol (float): see ``settle_chunk`` [dimensionless], >= 0 (0: run all
            ``settle_steps``).
        relax_steps, relax_ftol: relaxation with attraction on and no gravity first, with
            the drag ``params.relax_drag`` (as the settling) [-, force].
        n_records (int): force records along the loading (>= 20).
        n_chunks (int): Python-level chunks (progress, bulging, snapshots).
        n_frames (int): snapshots kept.
        band (float): half-thickness of the bulging bands [length].
        rtol, start_max: passed to :func:`fit_modulus` (a simulated curve has little noise,
            so the relative tolerance floor sets the linearity test) [dimensionless].
        progress: optional callable(done_chunks, n_chunks).
        checkpoint: path of a GSD checkpoint (:class:`gelgrain.io.checkpoint.Checkpoint`):
            the loading is saved at the first chunk end after every ``checkpoint_every``
            steps (and once when it starts); a run given an existing checkpoint of the same
            test resumes from it and gives the bit-identical result. The file is removed when
            the test finishes.
        checkpoint_every (int): steps between checkpoints, >= 1.
        age_before_loading (bool): with a bond lifetime (``params.tau``), let bonds break
            during the relaxation and settling too. Default False: the sample is prepared
            with permanent bonds and the lifetime acts from the start of the loading (every
            coated pair in the well is bonded then), as a freshly prepared laboratory sample
            holds its bonds; otherwise a lifetime shorter than the preparation (relax_steps +
            settling, in time units) dissolves the network before the test at every speed.
        hold_time (float): after the loading, hold the plate still this long [time], >= 0,
            and record the grains' creep (``result.hold``).
        hold_records (int): records over the hold, >= 2.

    Returns:
        CompressResult
    """
    params = params or MechanicsParams()
    if sample.n < MIN_GRAINS:
        raise ValueError(f"sample: {sample.n} grains; expected at least {MIN_GRAINS}")
    v = check_real(v, "v", low=0.0, low_open=True)
    max_strain = check_real(max_strain, "max_strain", low=0.0, high=1.0, low_open=True,
                            high_open=True)
    n_records = check_int(n_records, "n_records", low=20)
    n_chunks = check_int(n_chunks, "n_chunks", low=1)
    settle_steps = check_int(settle_steps, "settle_steps", low=0)
    settle_chunk = check_int(settle_chunk, "settle_chunk", low=1)
    creep_tol = check_real(creep_tol, "creep_tol", low=0.0)
    hold_time = check_real(hold_time, "hold_time", low=0.0)
    hold_records = check_int(hold_records, "hold_records", low=2)
    g = params.gravity
    tau = params.tau
    prep_tau = tau if age_before_loading else None
    sim = Simulation(sample.packing, MechanicsParams(**{**params.__dict__, "gravity": 0.0,
                                                        "tau": prep_tau}))
    ckpt, restart = open_checkpoint(checkpoint, checkpoint_every, "compress")

    def top():
        x = sim.positions()
        return float(np.max(x[:, 2] + 0.5 * sim.diam))

    def central():
        return central_height(sim.positions(), sim.diam, sample)

    if restart is None:
        if relax_steps > 0:
            sim.relax(relax_ftol, relax_steps)
        h_before = top()
        settle_ratio, creep, settled = 1.0, 0.0, 0
        if g > 0:
            sim.set_gravity(g)
            hc = central()
            creep = math.inf
            while settled < settle_steps:
                m = min(settle_chunk, settle_steps - settled)
                sim.run(m, drag=params.relax_drag)
                settled += m
                h = central()
                creep = (hc - h) / (m * sim.dt)
                hc = h
                if creep < creep_tol * v:
                    break
            settle_ratio = top() / h_before
        if tau is not None and not age_before_loading:
            sim.start_bond_lifetime(tau)
        H0 = top()
        zp0 = H0
        step_start = sim.step
        c0 = 0
        rows, bs, bl = [], [], []
        frames = [sim.packing(test="compress", strain=0.0)]
    else:
        st = restart.state
        sim.restore_exact(st)
        H0, zp0, step_start = float(st["H0"]), float(st["zp0"]), int(st["step_start"])
        settle_ratio, creep, settled = (float(st["settle_ratio"]), float(st["creep"]),
                                        int(st["settled"]))
        c0 = int(st["chunk"])
        rows = [np.asarray(st["rec"]).reshape(-1, 6)] if c0 else []
        bs, bl = list(map(float, st["bs"])), list(map(float, st["bl"]))
        frames = frames_from_state(sim, st)
    A0 = sample.area
    n_total = max(math.ceil(max_strain * H0 / (v * sim.dt)), n_records)
    rec_every = max(n_total // n_records, 1)
    n_chunks = min(n_chunks, n_total // rec_every)
    recs_per_chunk = (n_total // rec_every) // n_chunks
    frame_every = max(n_chunks // n_frames, 1)

    def save(c):
        st = sim.exact_state()
        st.update({"test": "compress", "H0": H0, "zp0": zp0, "step_start": step_start,
                   "settle_ratio": settle_ratio, "creep": creep, "settled": settled, "chunk": c,
                   "rec": np.concatenate(rows) if rows else np.zeros((0, 6)),
                   "bs": np.asarray(bs, float), "bl": np.asarray(bl, float)})
        st.update(frames_to_state(frames))
        ckpt.save(sim.step, sim.packing(test="compress", checkpoint=True), st)

    if restart is None:
        sim.walls = (plate(zp0, v),)
    if ckpt is not None and restart is None:
        save(0)
    last_save = sim.step
    for c in range(c0, n_chunks):
        recs = np.empty((recs_per_chunk, 6))
        for k in range(recs_per_chunk):
            wf = sim.run(rec_every, record=True)
            p = sim.walls[0]
            recs[k] = (sim.step, p.point[2], -sim.wall_force(wf, p), sim.wall_force(wf, None),
                       (zp0 - p.point[2]) / H0, sim.fmax)
        rows.append(recs)
        zp_now = sim.walls[0].point[2]
        x = sim.positions()
        rb = radius_profile(x, sample, -1.0, 2 * band)
        rm = radius_profile(x, sample, 0.5 * zp_now - band, 0.5 * zp_now + band)
        bs.append((zp0 - zp_now) / H0)
        bl.append(rm / rb if rb > 0 else math.nan)
        if (c + 1) % frame_every == 0 or c == n_chunks - 1:
            frames.append(sim.packing(test="compress", strain=bs[-1]))
        if ckpt is not None and c < n_chunks - 1 and sim.step - last_save >= ckpt.every:
            save(c + 1)
            last_save = sim.step
        if progress is not None:
            progress(c + 1, n_chunks)
    held = hold(sim, hold_time, hold_records,
                force=lambda s, wf: -s.wall_force(wf, s.walls[0]))
    rec = np.concatenate(rows)
    strain = (zp0 - rec[:, 1]) / H0
    stress = rec[:, 2] / A0
    curve = stress_strain_curve(zp0 - rec[:, 1], rec[:, 2], A0, H0, resolution=0.0)
    fit = None
    msg = ""
    if g > 0 and creep_tol > 0 and creep >= creep_tol * v:
        msg = (f"still creeping under gravity at {creep / v:.3g} v after {settled} settling "
               "steps (raise settle_steps or lower the speed): the curve mixes creep and "
               "loading; ")
    weight = float(np.sum(sim.weight))
    rate = v / H0
    pressure = weight / (2.0 * A0) if weight > 0 else float(np.max(stress, initial=0.0))
    inertial = inertial_number(rate, pressure, float(np.mean(sim.state.density)))
    if inertial > 1e-3:
        msg += (f"not quasi-static: inertial number I = {inertial:.3g} > 1e-3 (lower the "
                "speed); ")
    if curve.collapsed:
        msg += "collapsed: the plate force never rose above the noise"
    else:
        try:
            fit = fit_modulus(curve.strain, curve.stress, noise=curve.noise, rtol=rtol,
                              start_max=start_max)
        except ValueError as exc:
            msg += f"no modulus: {exc}"
    info = {"params": params.as_dict(), "v": v, "max_strain": max_strain,
            "age_before_loading": age_before_loading,
            "settle_steps": settle_steps, "settled_steps": settled, "creep_speed": creep,
            "creep_tol": creep_tol, "relax_steps": relax_steps, "rtol": rtol,
            "n": sample.n, "sample": sample.info, "steps": n_total, "dt": sim.dt,
            "t_contact": sim.t_contact, "g": sim.g, "strain_rate": rate,
            "pressure": pressure, "inertial_number": inertial, "hold_time": hold_time}
    result = CompressResult(strain=strain, stress=stress, plate_force=rec[:, 2],
                            floor_force=rec[:, 3], curve=curve, fit=fit,
                            E=fit.E if fit is not None else math.nan, H0=H0, A0=A0,
                            settle_ratio=settle_ratio, bulge_strain=np.asarray(bs),
                            bulge=np.asarray(bl), weight=weight, frames=frames, params=info,
                            message=msg, creep_speed=creep, inertial_number=inertial,
                            hold=held)
    if ckpt is not None:
        ckpt.clear()
    return result


def branch_moduli(alphas, E, v: float = 1.0, E_err=None, e1_range=(0.4, 0.5),
                  e2_range=(0.6, 1.0)) -> dict:
    """E1 and E2 of simulated moduli ``E`` at coated fractions ``alphas`` (one speed).

    Wraps :func:`gelgrain.analysis.loading_rate.branch_moduli` (same ranges and averaging as
    the laboratory analysis); several moduli at one alpha are averaged first.

    Returns:
        dict with ``v``, ``E1``, ``E1_err``, ``E2``, ``E2_err`` ... (NaN where empty).
    """
    alphas = np.asarray(alphas, float)
    E = np.asarray(E, float)
    err = np.full(E.shape, math.nan) if E_err is None else np.asarray(E_err, float)
    rows = []
    for a in np.unique(alphas):
        sel = (alphas == a) & np.isfinite(E)
        k = int(sel.sum())
        m = float(E[sel].mean()) if k else math.nan
        sem = float(E[sel].std(ddof=1) / math.sqrt(k)) if k > 1 else \
            (float(err[sel][0]) if k else math.nan)
        rows.append({"alpha": float(a), "v": v, "n_fitted": k, "E_mean": m, "E_sem": sem})
    return _branch_moduli(rows, e1_range, e2_range)[0]
