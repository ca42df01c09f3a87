"""``rigidity.png``: the rigidity criteria and the moduli against alpha, with their
thresholds (:func:`gelgrain.plot.rigidity_summary`)."""

from __future__ import annotations

from ..paper_values import PAPER_EXPERIMENT
from ..thresholds import BETA_R_LEVEL
from .table import CRITERIA, MODULI


def rigidity_figure(table, thresholds: dict, params, axes=None):
    """Draw the rigidity table (``rigidity.csv`` rows) and its thresholds on ``axes`` (two
    Axes; default: a new figure) and return them."""
    from ... import plot

    a = [r["alpha"] for r in table]
    names = {"beta_proxy": f"proxy (>= {params.threshold} coated contacts)",
             "beta_central": "central-force pebble game",
             "beta_frictional": "frictional pebble game",
             "G_network": "G, coated network", "E_network": "E, coated network",
             "G_relaxed": "G, relaxed with attraction", "E_relaxed": "E, relaxed with attraction"}
    crit = {names[q]: ([r[f"{q}_mean"] for r in table], [r[f"{q}_std"] for r in table],
                       thresholds[q]) for q in CRITERIA}
    relaxed = [r["fire_converged_fraction"] == 1.0 for r in table]
    mod = {names[q]: ([r[f"{q}_mean"] for r in table], [r[f"{q}_std"] for r in table],
                      thresholds[q], relaxed if "relaxed" in q else None) for q in MODULI}
    return plot.rigidity_summary(a, crit, mod, level=BETA_R_LEVEL,
                                 paper_alpha=PAPER_EXPERIMENT["youngs_modulus_jump"], axes=axes,
                                 xlabel=("coated number fraction $\\alpha$" if params.legacy
                                         else f"coated {params.fraction} fraction $\\alpha$"),
                                 title=f"N = {params.n}, r_c = {params.rcs[0]:.2f}, "
                                       f"{table[0]['n_samples'] if table else 0} sample(s) "
                                       "per alpha")
