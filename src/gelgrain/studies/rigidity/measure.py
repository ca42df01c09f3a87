"""The rigidity study of ``gelgrain reproduce``: rigorous rigidity criteria and elastic moduli
against the coated fraction, beside the paper's ">= 6 coated contacts" proxy.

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
:data:`MODULUS_LEVEL`).
"""

from __future__ import annotations

import math
import time

import numpy as np

from ._version import __version__

#: columns of one rigidity sample (``rigidity_samples.csv``)
SAMPLE_COLUMNS = ("rc", "config", "replacement", "alpha", "n", "n_coated", "beta_proxy",
                  "beta_central", "beta_frictional", "wrap_central", "wrap_frictional",
                  "floppy_central", "G_network", "E_network", "Ez_network", "K_network",
                  "n_network", "G_relaxed", "E_relaxed", "Ez_relaxed", "K_relaxed",
                  "pressure_relaxed", "n_relaxed", "fire_steps", "fire_converged", "fire_fmax",
                  "cg_residual_network", "cg_residual_relaxed", "time_s")
#: quantities aggregated into mean and standard deviation (``rigidity.csv``)
QUANTITIES = ("beta_proxy", "beta_central", "beta_frictional", "G_network", "E_network",
              "Ez_network", "G_relaxed", "E_relaxed", "Ez_relaxed", "pressure_relaxed")
TABLE_COLUMNS = ("fraction", "rc", "alpha", "n_samples",
                 *(f"{q}_{s}" for q in QUANTITIES for s in ("mean", "std")),
                 "wrap_central_fraction", "wrap_frictional_fraction", "fire_converged_fraction")
CRITERIA = ("beta_proxy", "beta_central", "beta_frictional")
MODULI = ("G_network", "E_network", "G_relaxed", "E_relaxed")
#: a modulus "departs from ~0" where it has risen by this fraction of its range on the grid
MODULUS_LEVEL = 0.05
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

    from .analysis.elasticity import Elasticity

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
    from .analysis.proxy import RigidClusters
    from .analysis.rigidity import PebbleGame
    from .minimize import fire
    from .mixture import coat
    from .neighbors import pairs
    from .potentials import Harmonic, pressure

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
        except IndexError:  # see reproduce._sample_rows: a game whose largest cluster holds
            # no bond; the sample is left out of that criterion's mean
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
                  mix) -> list[dict]:
    """Rigidity rows of one draw at ``alphas`` (basis ``params.fraction``), tagged
    ``"table": "rigidity"``."""
    out = []
    for a in alphas:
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


def _stats(v):
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def aggregate_rigidity(rows, params) -> list[dict]:
    """Mean and standard deviation (ddof = 1, NaN samples left out) per alpha of the rigidity
    rows (columns :data:`TABLE_COLUMNS`)."""
    out = []
    alphas = sorted({float(r["alpha"]) for r in rows})
    for a in alphas:
        sel = [r for r in rows if math.isclose(r["alpha"], a)]
        t = {"fraction": params.fraction, "rc": params.rcs[0], "alpha": a,
             "n_samples": len(sel)}
        for q in QUANTITIES:
            t[f"{q}_mean"], t[f"{q}_std"] = _stats([r[q] for r in sel])
        for k in ("wrap_central", "wrap_frictional", "fire_converged"):
            t[f"{k}_fraction"] = float(np.mean([bool(r[k]) for r in sel]))
        out.append(t)
    return out


def modulus_onset(alphas, values, level: float = MODULUS_LEVEL):
    """Alpha where a modulus departs from its low-alpha value (~0 for the coated network):
    where (M - M_0) / (M_max - M_0) first reaches ``level``, M_0 the value at the smallest
    alpha with one and M_max the largest (linear interpolation between neighbouring grid
    points). NaN (a state without moduli, e.g. an unconverged relaxation) is a hole, not a 0:
    None if the crossing falls next to a hole (it cannot be located), or if M_max - M_0 < 1e-8
    (a modulus that does not rise on the grid)."""
    from .reproduce import crossing

    v = np.asarray(values, float)
    ok = np.isfinite(v)
    if not ok.any():
        return None
    base, top = float(v[ok][0]), float(v[ok].max())
    if top - base < 1e-8:
        return None
    return crossing(alphas, (v - base) / (top - base), level)


def modulus_jump(alphas, values):
    """Midpoint of the grid interval with the largest rise of log10 of a modulus (values
    floored at 1e-8 x the largest); None with fewer than two values, a modulus ~0 everywhere,
    or when the largest rise spans a hole (NaN) of the grid."""
    a, v = np.asarray(alphas, float), np.asarray(values, float)
    ok = np.isfinite(v)
    if a.size < 2 or not ok.any() or v[ok].max() < 1e-8:
        return None
    f = np.flatnonzero(ok)
    if f.size < 2:
        return None
    lv = np.log10(np.maximum(v[f], 1e-8 * v[f].max()))
    k = int(np.argmax(np.diff(lv)))
    if f[k + 1] - f[k] > 1:  # the largest rise spans a hole: not located
        return None
    return float(0.5 * (a[f[k]] + a[f[k + 1]]))


def rigidity_thresholds(table) -> dict:
    """Thresholds of the rigidity table: for each criterion the alpha where its mean crosses
    :data:`gelgrain.reproduce.BETA_R_LEVEL` (the level of the report's rigid thresholds); for
    each modulus its onset (:func:`modulus_onset`) and largest jump (:func:`modulus_jump`)."""
    from .reproduce import BETA_R_LEVEL, crossing

    a = [r["alpha"] for r in table]
    out = {}
    for q in CRITERIA:
        ok = [(r["alpha"], r[f"{q}_mean"]) for r in table if np.isfinite(r[f"{q}_mean"])]
        out[q] = crossing([u for u, _ in ok], [v for _, v in ok], BETA_R_LEVEL) if ok else None
    for q in MODULI:
        v = [r[f"{q}_mean"] for r in table]
        out[q] = modulus_onset(a, v)
        out[f"{q}_jump"] = modulus_jump(a, v)
    return out


def report_lines(table, thresholds: dict, params, meta: dict) -> list[str]:
    """The ``report.md`` section of the rigidity study."""
    from .reproduce import BETA_R_LEVEL, PAPER_EXPERIMENT, _fmt

    def f(v, p=3):
        return "n/a" if v is None or not np.isfinite(v) else f"{v:.{p}g}"

    rc = params.rcs[0]
    n_s = table[0]["n_samples"] if table else 0
    L = ["## Rigidity: proxy, pebble games and elastic moduli (`rigidity.csv`)\n"]
    L.append(f"Samples: the first {params.rigidity_draws} replacement draw(s) of each of the "
             f"first {params.rigidity_config_count()} of the {params.n_configs} packing(s), "
             f"{n_s} sample(s) per alpha, at alpha = "
             + ", ".join(f"{r['alpha']:g}" for r in table)
             + f"; r_c = {rc}. Proxy: grains with >= {params.threshold} coated contacts (the "
             "paper's criterion); central: (3,6) bar-joint pebble game on the coated bonds; "
             "frictional: body-bar game, 3 bars per coated contact. beta = largest rigid "
             "cluster / N alpha. Network moduli: coated bonds as unit springs at rest length "
             "(no prestress). Relaxed moduli: FIRE at fixed box with the coated well on "
             f"(k_att = {params.rigidity_k_att}, range r_c; max |F| < {params.rigidity_ftol:g} or "
             f"{params.rigidity_max_steps} steps), then the Lutsko moduli with prestress. "
             f"Units: k / d (k = 1). Wall time of the rigidity study: "
             f"{meta.get('rigidity_time_s', float('nan')):.1f} s (sum over samples, all "
             "workers).\n")
    L.append("| alpha | beta proxy | beta central | beta frictional | G network | E network | "
             "G relaxed | E relaxed | E_z relaxed | p relaxed | FIRE converged |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in table:
        L.append(f"| {r['alpha']:.2f} | "
                 + " | ".join(_fmt((r[f'{q}_mean'], r[f'{q}_std'])) if np.isfinite(
                     r[f'{q}_mean']) else "n/a" for q in CRITERIA) + " | "
                 + " | ".join(f(r[f"{q}_mean"]) for q in ("G_network", "E_network",
                                                          "G_relaxed", "E_relaxed",
                                                          "Ez_relaxed", "pressure_relaxed"))
                 + f" | {r['fire_converged_fraction']:.2f} |")
    L.append("")
    capped = [r["alpha"] for r in table if r["fire_converged_fraction"] < 1.0]
    if capped:
        L.append("FIRE reached its step cap before max |F| < "
                 f"{params.rigidity_ftol:g} at alpha = " + ", ".join(f"{a:g}" for a in capped)
                 + " (some or all samples): such a packing is not in mechanical equilibrium, so "
                 "it gets no relaxed moduli (n/a; the mean is over the converged samples, open "
                 "markers in rigidity.png where some did not converge); raise "
                 "`--rigidity-max-steps` for them at the cost of run time.\n")
    lo, hi = PAPER_EXPERIMENT["youngs_modulus_jump"]
    th = thresholds
    L.append(f"Thresholds (alpha, basis {params.fraction}): criteria where beta crosses "
             f"{BETA_R_LEVEL}; moduli where the mean first rises by {MODULUS_LEVEL:g} of its "
             "range above its value at the smallest alpha (onset) and the middle of the grid "
             "interval with the largest rise of log(modulus) (jump).\n")
    L.append("| criterion | threshold | paper |")
    L.append("|---|---|---|")
    paper_r = "rigid-cluster percolation ~0.6 (beta_r 0 at 0.5, 0.3 at 0.6)"
    paper_e = f"Young's modulus jump {lo}-{hi} (experiment, mass fraction)"
    L.append(f"| proxy (>= {params.threshold} coated contacts) | {_fmt(th['beta_proxy'])} | "
             f"{paper_r} |")
    L.append(f"| central-force pebble game | {_fmt(th['beta_central'])} | {paper_r} |")
    L.append(f"| frictional pebble game | {_fmt(th['beta_frictional'])} | {paper_r} |")
    for q, name in (("G_network", "G of the coated network"),
                    ("E_network", "E of the coated network"),
                    ("G_relaxed", "G relaxed with attraction"),
                    ("E_relaxed", "E relaxed with attraction")):
        L.append(f"| {name}: onset / jump | {_fmt(th[q])} / {_fmt(th[q + '_jump'])} | "
                 f"{paper_e} |")
    L.append("")
    L.extend(_discussion(th, params))
    L.append("![rigidity](rigidity.png)\n")
    L.append(f"gelgrain {__version__}.\n")
    return L


def _discussion(th, params) -> list[str]:
    """A few sentences comparing the proxy with the rigorous criteria (from the numbers)."""
    def d(a, b):
        return None if a is None or b is None else a - b

    L = []
    p, c, fr = th["beta_proxy"], th["beta_central"], th["beta_frictional"]
    gn = th["G_network"]
    if p is None:
        L.append("The proxy never reaches the level on this grid.")
    else:
        dc, df = d(p, c), d(p, fr)
        if dc is not None:
            L.append(f"The proxy's threshold ({p:.3f}) is {abs(dc):.3f} "
                     f"{'above' if dc > 0 else 'below'} the central-force game's ({c:.3f}): "
                     + ("they agree within one grid step. " if abs(dc) <= 0.05 else
                        "counting >= 6 contacts per grain is "
                        + ("stricter than" if dc > 0 else "more permissive than")
                        + " Laman counting on the coated network. "))
        if df is not None:
            L.append(f"Frictional rigidity (z >= 4 suffices) sets in at {fr:.3f}, "
                     f"{abs(df):.3f} {'below' if df > 0 else 'above'} the proxy.")
    if gn is not None and c is not None:
        L.append(f" The coated network's shear modulus departs from 0 at {gn:.3f}, "
                 + ("consistent with" if abs(gn - c) <= 0.1 else "away from")
                 + f" the central-force percolation ({c:.3f}): the spring network is the "
                 "mechanical test of central-force rigidity.")
    elif c is not None:
        L.append(" The coated network's shear modulus stays ~0 on this grid.")
    gr = th["G_relaxed"]
    if gr is not None:
        L.append(f" With the attraction on and the packing relaxed, G departs from ~0 at "
                 f"{gr:.3f} (largest rise at {_f(th['G_relaxed_jump'])}): repulsive contacts "
                 "with uncoated grains add constraints, so the relaxed packing can be rigid "
                 "before the coated network alone is. At low alpha the relaxed packing sits at "
                 "the jamming point of the protocol: a finite sample is jammed or not, and a "
                 "negative G is a prestressed packing unstable to a box shear at fixed volume "
                 "(Dagois-Bohy et al. 2012), so the low-alpha relaxed moduli are noisy and their "
                 "onset is indicative only; the coated-network moduli have no such ambiguity.")
    L.append("\n")
    return [" ".join(s.strip() for s in L).strip() + "\n"]


def _f(v):
    return "n/a" if v is None else f"{v:.3f}"
