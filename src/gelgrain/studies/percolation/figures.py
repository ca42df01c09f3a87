"""Figures of the percolation study: beta_c and beta_r against alpha for every r_c
(``beta_c.png``, ``beta_r.png``) and the pebble-game order parameter (``beta_p.png``).

Every function takes ``ax=None`` (a new figure, no pyplot state) and returns the Axes it drew
on; :func:`gelgrain.plot.save` writes it. matplotlib is imported when a figure is drawn, not
with the study (its tasks run on workers that draw nothing).
"""

from __future__ import annotations

from ..paper_values import PAPER, PAPER_EXPERIMENT
from .params import StudyParams

#: y label and the paper's reference points of each order parameter figure
ORDER_PARAMETERS = {
    "beta_c": (r"$\beta_c = N_c^{max} / N\alpha$", None),
    "beta_r": (r"$\beta_r = N_r^{max} / N\alpha$",
               [(0.5, PAPER["beta_r_at_0.5"], "paper ~0"), (0.6, PAPER["beta_r_at_0.6"],
                                                             "paper 0.3")]),
}


def order_parameter_figure(tables: dict, params: StudyParams, key: str, ax=None):
    """``key`` (``"beta_c"`` or ``"beta_r"``) against alpha, one series per r_c of ``tables``
    (``{rc: aggregated table}``), with the paper's values."""
    from ... import plot

    ylabel, paper = ORDER_PARAMETERS[key]
    for j, rc in enumerate(params.rcs):
        t = tables[rc]
        kw = {} if j == 0 else {"alpha": 0.6, "ms": 3, "lw": 0.8}
        ax = plot.order_parameter([r["alpha"] for r in t], [r[f"{key}_mean"] for r in t],
                                  [r[f"{key}_std"] for r in t], ax=ax,
                                  label=f"r_c = {rc:.2f}", ylabel=ylabel,
                                  paper=paper if j == len(params.rcs) - 1 else None, **kw)
    if key == "beta_c":
        ax.axvline(PAPER["beta_c_jump_alpha"], color="k", ls=":", lw=0.8)
        ax.annotate("paper: jump at 0.3", (PAPER["beta_c_jump_alpha"], 0.05), fontsize=7,
                    xytext=(4, 0), textcoords="offset points")
    if not params.legacy:
        fraction_axis(ax, params)
    n_s = params.n_configs * params.n_replacements
    ax.set_title(f"N = {params.n}, {params.n_configs} packings x {params.n_replacements} "
                 f"draws ({n_s} samples)", fontsize=8)
    return ax


def fraction_axis(ax, params: StudyParams):
    """Label the x axis with the fraction basis; in mass fraction shade the paper's
    experimental windows (shape kept from 0.3-0.5, Young's modulus jump 0.5-0.6)."""
    sym = {"number": "n", "volume": "v", "mass": "m"}[params.fraction]
    ax.set_xlabel(f"coated {params.fraction} fraction $\\alpha_{sym}$ (mixture "
                  f"{params.mixture})")
    if params.fraction == "mass":
        lo, hi = PAPER_EXPERIMENT["shape_kept_from"]
        ax.axvspan(lo, hi, color="tab:green", alpha=0.08, label="exp.: shape kept from")
        lo, hi = PAPER_EXPERIMENT["youngs_modulus_jump"]
        ax.axvspan(lo, hi, color="tab:red", alpha=0.08, label="exp.: E jump")
        ax.legend(fontsize=7, loc="lower right")
    return ax


def pebble_figure(tables: dict, params: StudyParams, ax=None):
    """The pebble games' largest rigid cluster / N_c against alpha at the primary r_c."""
    from ... import plot

    t = tables[params.rcs[0]]
    for k in params.pebble:
        ax = plot.order_parameter([r["alpha"] for r in t], [r[f"beta_p_{k}_mean"] for r in t],
                                  [r[f"beta_p_{k}_std"] for r in t], ax=ax,
                                  label=f"{k} pebble game", ylabel=r"$\beta_p$ (largest rigid "
                                  r"cluster / $N_c$)")
    fraction_axis(ax, params)
    ax.set_title(f"pebble-game rigidity, r_c = {params.rcs[0]:.2f}, N = {params.n}",
                 fontsize=8)
    return ax
