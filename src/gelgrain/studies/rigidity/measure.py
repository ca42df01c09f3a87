"""The measurements of the rigidity study of ``gelgrain reproduce``: rigorous rigidity criteria
and elastic moduli against the coated fraction, beside the paper's ">= 6 coated contacts"
proxy.

For every sample of the rigidity subset (the first ``rigidity_draws`` replacement draws of every
packing, at the alphas ``rigidity_alphas``, primary contact factor r_c) :func:`rigidity_sample`
measures, on the same coated configuration:

* ``beta_proxy``: the paper's proxy, largest cluster of grains with >= ``threshold`` coated
  contacts / N alpha (:class:`gelgrain.analysis.proxy.RigidClusters`);
* ``beta_central``, ``beta_frictional``: largest rigid cluster / N alpha of the coated bond
  network by the (3,6) central-force pebble game and by the frictional body-bar game
  (:class:`gelgrain.analysis.rigidity.PebbleGame`);
* ``G_network``, ``E_network``, ``Ez_network``: shear modulus, isotropic Young's modulus and
  E_z = 1/S_33 of the coated network as springs of stiffness k at rest length (no prestress;
  :class:`gelgrain.analysis.elasticity.Elasticity` in ``"network"`` mode). These are the
  mechanical test of central-force rigidity: they are > 0 exactly when a rigid coated network
  spans the box;
* ``G_relaxed``, ``E_relaxed``, ``Ez_relaxed``: the same moduli of the packing after a FIRE
  relaxation at fixed box with the coated attraction switched on
  (:class:`gelgrain.potentials.Harmonic` with well stiffness ``rigidity_k_att`` and range r_c),
  from the Lutsko formula with prestress (``"interactions"`` mode). The paper-protocol packings
  are at or below jamming, so their repulsive-only moduli are ~0; the relaxed state with
  attraction is the physically meaningful one.

Everything is deterministic given the packing and the draw (FIRE and the solvers are bitwise
reproducible), so the rows are the same in process and through :mod:`gelgrain.sweep`. The rows
carry ``"table": "rigidity"`` so that they travel with the percolation rows of one
configuration task and are split off by :func:`split_rows`.

Numerical choices (documented limits): the relaxation stops at max |F| < ``rigidity_ftol`` or
after ``rigidity_max_steps`` FIRE steps (``fire_converged`` records which), and an unconverged
relaxation, not being an equilibrium, gets no relaxed moduli (NaN); the moduli use
block-Jacobi conjugate gradients, redone with the sparse direct solver where CG misses its
tolerance by more than 10x, with grains with fewer than 4 interacting pairs removed
iteratively (``rattlers="remove"``) and a tether mu = t x (mean diagonal of H): t = 1e-9 for the
coated network (relative residual 1e-8, at most 3000 iterations) and t = 1e-6 for the relaxed
packing (residual 1e-6, at most 1000 iterations; ``cg_residual_*`` record the residual of the
solve kept). The tether leaves a
spurious modulus of order t k/d on floppy networks (what "~0" means; thresholds are relative,
:data:`gelgrain.studies.thresholds.MODULUS_LEVEL`).
"""

from __future__ import annotations

import time

import numpy as np

#: columns of one rigidity sample (``rigidity_samples.csv``)
SAMPLE_COLUMNS = ("rc", "config", "replacement", "alpha", "n", "n_coated", "beta_proxy",
                  "beta_central", "beta_frictional", "wrap_central", "wrap_frictional",
                  "floppy_central", "G_network", "E_network", "Ez_network", "K_network",
                  "n_network", "G_relaxed", "E_relaxed", "Ez_relaxed", "K_relaxed",
                  "pressure_relaxed", "n_relaxed", "fire_steps", "fire_converged", "fire_fmax",
                  "cg_residual_network", "cg_residual_relaxed", "time_s")


TAG = "rigidity"


#: CG settings per state: (tether, relative residual, iteration cap). The network after
#: rattler removal is either rigid (well conditioned) or small, so it affords a small tether;
#: the relaxed packing near unjamming is floppy and ill conditioned, so its solve is capped
#: (``cg_residual_relaxed`` records how far it got).
_SOLVE = {"network": (1e-9, 1e-8, 3000), "interactions": (1e-6, 1e-6, 1000)}


def _elasticity(mode, pot, system):
    """Moduli of one state (``mode``: ``"network"`` or ``"interactions"``): block-PCG first;
    where it misses its tolerance by more than 10x (near the rigidity threshold the network is
    ill conditioned and an unconverged solve can give a negative modulus), the sparse direct
    solver instead. Returns the Elasticity, the grains kept and the final relative residual."""
    import warnings

    from ...analysis.elasticity import Elasticity

    tether, tol, maxiter = _SOLVE[mode]
    el = None
    for solver in ("cg", "direct"):
        el = Elasticity(mode, pot, bonds="coated", rattlers="remove", tether=tether, tol=tol,
                        maxiter=maxiter, solver=solver)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            el.compute(system)
        res = el.info.get("residuals") or [0.0]
        if max(res) <= 10 * tol:
            break
    n_alive = int((~el.rattler_mask).sum())
    return el, n_alive, float(max(res))


def rigidity_sample(packing, order, x_number: float, params) -> dict:
    """All rigidity measures of one coated configuration.

    Args:
        packing (Packing): the packing (types are replaced: the first round(x N) grains of
            ``order`` are coated).
        order: (N,) replacement order of the draw.
        x_number (float): coated number fraction [dimensionless].
        params (StudyParams): the study (``rcs[0]``, ``threshold``, ``rigidity_k_att``,
            ``rigidity_ftol``, ``rigidity_max_steps``).

    Returns:
        dict with the keys of :data:`SAMPLE_COLUMNS` except the identifiers (rc, config,
        replacement, alpha), which the caller adds.
    """
    from ...analysis.proxy import RigidClusters
    from ...analysis.rigidity import PebbleGame
    from ...minimize import fire
    from ...mixture import coat
    from ...neighbors import pairs
    from ...potentials import Harmonic, pressure

    t0 = time.perf_counter()
    rc = params.rcs[0]
    mixed = coat(packing, x_number, order=order)
    mask = mixed.coated
    row = {"n": int(packing.n), "n_coated": int(mask.sum())}
    pr = pairs(mixed, factor=rc)
    row["beta_proxy"] = float(RigidClusters(rc, params.threshold).compute(mixed, mask,
                                                                          pr).beta_r)
    for kind in ("central", "frictional"):
        try:
            g = PebbleGame(kind, rc).compute(mixed)
            row[f"beta_{kind}"] = float(g.beta_r)
            row[f"wrap_{kind}"] = bool(g.percolates)
            if kind == "central":
                row["floppy_central"] = int(g.num_floppy_modes)
        except IndexError:  # see percolation.measure._sample_rows: a game whose largest
            # cluster holds no bond; the sample is left out of that criterion's mean
            row[f"beta_{kind}"] = float("nan")
            row[f"wrap_{kind}"] = False
            if kind == "central":
                row["floppy_central"] = -1
    pot = Harmonic(k=1.0, k_att=params.rigidity_k_att, rc=rc)
    el, nn, cg = _elasticity("network", pot, mixed)
    row.update({"G_network": el.shear_modulus, "E_network": el.youngs_modulus,
                "Ez_network": el.youngs_modulus_z, "K_network": el.bulk_modulus,
                "n_network": nn, "cg_residual_network": cg})
    relaxed, res = fire(mixed, pot, ftol=params.rigidity_ftol,
                        max_steps=params.rigidity_max_steps)
    row.update({"pressure_relaxed": pressure(relaxed, pot), "fire_steps": int(res.steps),
                "fire_converged": bool(res.converged), "fire_fmax": float(res.fmax)})
    if res.converged:
        el, nr, cg = _elasticity("interactions", pot, relaxed)
        row.update({"G_relaxed": el.shear_modulus, "E_relaxed": el.youngs_modulus,
                    "Ez_relaxed": el.youngs_modulus_z, "K_relaxed": el.bulk_modulus,
                    "n_relaxed": nr, "cg_residual_relaxed": cg})
    else:  # not a mechanical equilibrium: the Lutsko formula does not apply, no moduli
        row.update({k: float("nan") for k in ("G_relaxed", "E_relaxed", "Ez_relaxed",
                                              "K_relaxed", "cg_residual_relaxed")})
        row["n_relaxed"] = -1
    row = {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in row.items()}
    row["time_s"] = time.perf_counter() - t0
    return row


def rigidity_rows(packing, order, config_index: int, replacement: int, alphas, params,
                  mix, progress=None) -> list[dict]:
    """Rigidity rows of one draw at ``alphas`` (basis ``params.fraction``), tagged
    ``"table": "rigidity"``. ``progress(text)``, if given, is called before each sample (each
    takes seconds to a minute: FIRE with the attraction on, pebble games, moduli)."""
    out = []
    for k, a in enumerate(alphas):
        if progress is not None:
            progress(f"rigidity: draw {replacement}, alpha {float(a):.2f} ({k + 1}/{len(alphas)})")
        x = float(mix.convert(float(a), params.fraction, "number"))
        row = {"table": TAG, "rc": params.rcs[0], "config": int(config_index),
               "replacement": int(replacement), "alpha": float(a)}
        row.update(rigidity_sample(packing, order, x, params))
        out.append(row)
    return out


def split_rows(rows) -> tuple[list[dict], list[dict]]:
    """(percolation sample rows, rigidity rows) of a mixed list (sweep store keys such as
    ``task_id`` and ``seed`` are dropped from the rigidity rows)."""
    samples, rig = [], []
    for r in rows:
        if r.get("table") == TAG:
            rig.append({k: r[k] for k in SAMPLE_COLUMNS if k in r})
        else:
            samples.append(r)
    return samples, rig
