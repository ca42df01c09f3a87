"""The ``report.md`` section of the rigidity study."""

from __future__ import annotations

import numpy as np

from ..._version import __version__
from ..paper_values import PAPER_EXPERIMENT
from ..report import fmt
from ..thresholds import BETA_R_LEVEL, MODULUS_LEVEL
from .table import CRITERIA


def report_lines(table, thresholds: dict, params, meta: dict) -> list[str]:
    """The ``report.md`` section of the rigidity study."""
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
                 + " | ".join(fmt((r[f'{q}_mean'], r[f'{q}_std'])) if np.isfinite(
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
    L.append(f"| proxy (>= {params.threshold} coated contacts) | {fmt(th['beta_proxy'])} | "
             f"{paper_r} |")
    L.append(f"| central-force pebble game | {fmt(th['beta_central'])} | {paper_r} |")
    L.append(f"| frictional pebble game | {fmt(th['beta_frictional'])} | {paper_r} |")
    for q, name in (("G_network", "G of the coated network"),
                    ("E_network", "E of the coated network"),
                    ("G_relaxed", "G relaxed with attraction"),
                    ("E_relaxed", "E relaxed with attraction")):
        L.append(f"| {name}: onset / jump | {fmt(th[q])} / {fmt(th[q + '_jump'])} | "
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
