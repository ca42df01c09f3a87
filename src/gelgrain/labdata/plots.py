"""Figures like the paper's figure 2 (b: sigma-epsilon, c: E vs alpha, d: E1, E2 vs v).

Every function takes ``ax=None`` (a new Agg-backed figure is made, no pyplot state) and returns
the Axes. Stresses and moduli are drawn in kPa.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "plot_lab_vs_simulation",
    "plot_moduli_vs_speed",
    "plot_modulus_vs_alpha",
    "plot_stress_strain",
]


def _axes(ax, size=(5.0, 3.8)):
    if ax is not None:
        return ax
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig.add_subplot()


def plot_stress_strain(files, ax=None, v=None, alphas=None, basis: str = "mass",
                       max_curves_per_alpha: int = 1):
    """sigma-epsilon curves with the fitted linear window drawn (paper's figure 2b).

    Args:
        files (list of FileResult): analysed recordings.
        ax: matplotlib Axes or None.
        v (float or None): speed to show [mm/s] (default: the slowest with fitted curves).
        alphas (sequence or None): alphas to show (default: all fitted ones at that speed).
        basis (str): ``"mass"`` or ``"number"``: the fraction used for labels.
        max_curves_per_alpha (int): trials drawn per alpha.

    Returns:
        Axes
    """
    ax = _axes(ax)
    fitted = [fr for fr in files if fr.fit is not None and fr.curve is not None]
    if not fitted:
        ax.text(0.5, 0.5, "no fitted curve", ha="center", transform=ax.transAxes)
        return ax
    if v is None:
        v = min(fr.entry.v for fr in fitted)
    sel = [fr for fr in fitted if np.isclose(fr.entry.v, v)]
    by_alpha = {}
    for fr in sorted(sel, key=lambda f: (f.alpha_on(basis), f.entry.trial)):
        a = round(fr.alpha_on(basis), 6)
        if alphas is not None and not np.any(np.isclose(a, alphas)):
            continue
        by_alpha.setdefault(a, []).append(fr)
    colors = [f"C{i % 10}" for i in range(len(by_alpha))]
    for color, (a, frs) in zip(colors, by_alpha.items(), strict=True):
        for k, fr in enumerate(frs[:max_curves_per_alpha]):
            c, fit = fr.curve, fr.fit
            ax.plot(c.strain, c.stress * 1e-3, color=color, lw=1.0,
                    label=rf"$\alpha$ = {a:g}" if k == 0 else None)
            xw = np.array([0.0, fit.strain_end * 1.3])
            ax.plot(xw, fit.line(xw) * 1e-3, color=color, ls="--", lw=0.8)
            xe = np.array([fit.strain_start, fit.strain_end])
            ax.plot(xe, fit.line(xe) * 1e-3, ls="none", marker="|", ms=10, color=color)
    ax.set_xlabel(r"strain $\varepsilon$")
    ax.set_ylabel(r"stress $\sigma$ [kPa]")
    ax.set_title(f"v = {v:g} mm/s (dashed: fit, bars: window ends)", fontsize=9)
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8)
    return ax


def plot_modulus_vs_alpha(summary, ax=None, branches=None, e1_range=(0.4, 0.5),
                          e2_range=(0.6, 1.0)):
    """E against alpha for each speed, min/max error bars (paper's figure 2c).

    Args:
        summary (list of dict): :func:`gelgrain.labdata.analysis.aggregate` rows.
        ax: Axes or None.
        branches (list of dict or None): :func:`branch_moduli` rows; E1 and E2 drawn as
            horizontal segments over their alpha ranges.

    Returns:
        Axes
    """
    ax = _axes(ax)
    speeds = sorted({r["v"] for r in summary})
    for i, v in enumerate(speeds):
        rows = [r for r in summary if r["v"] == v and r["n_fitted"] > 0]
        if not rows:
            continue
        a = np.array([r["alpha"] for r in rows])
        m = np.array([r["E_mean"] for r in rows]) * 1e-3
        lo = m - np.array([r["E_min"] for r in rows]) * 1e-3
        hi = np.array([r["E_max"] for r in rows]) * 1e-3 - m
        ax.errorbar(a, m, yerr=[lo, hi], marker="o", ms=4, capsize=2, lw=1, color=f"C{i % 10}",
                    label=f"v = {v:g} mm/s")
        if branches is not None:
            b = [r for r in branches if r["v"] == v]
            if b:
                for nm, (x0, x1) in (("E1", e1_range), ("E2", e2_range)):
                    if np.isfinite(b[0][nm]):
                        ax.hlines(b[0][nm] * 1e-3, x0, x1, color=f"C{i % 10}", lw=0.8, ls=":")
    ax.set_xlabel(r"coated fraction $\alpha$")
    ax.set_ylabel("Young's modulus E [kPa]")
    ax.set_yscale("log")
    ax.legend(fontsize=7, ncol=2)
    return ax


def plot_moduli_vs_speed(branches, transition=None, ax=None):
    """E1 and E2 against v with the sigmoid fit (paper's figure 2d).

    Args:
        branches (list of dict): :func:`branch_moduli` rows.
        transition (TransitionFit or None): drawn when ``ok``, with v_t marked.
        ax: Axes or None.

    Returns:
        Axes
    """
    ax = _axes(ax)
    v = np.array([r["v"] for r in branches])
    for i, nm in enumerate(("E1", "E2")):
        y = np.array([r[nm] for r in branches]) * 1e-3
        ok = np.isfinite(y)
        if not np.any(ok):
            continue
        err = np.array([r[f"{nm}_err"] for r in branches]) * 1e-3
        ax.errorbar(v[ok], y[ok], yerr=np.nan_to_num(err[ok]), marker="os"[i], ls="none",
                    capsize=2, color=f"C{i}", label=f"$E_{nm[1]}$")
        if transition is not None and transition.ok and nm in transition.branches:
            vv = np.geomspace(v.min(), v.max(), 200)
            ax.plot(vv, transition.predict(vv, nm) * 1e-3, color=f"C{i}", lw=1)
    if transition is not None and transition.ok:
        ax.axvline(transition.v_t, color="0.4", ls="--", lw=0.8,
                   label=f"$v_t$ = {transition.v_t:.3g} ± {transition.v_t_err:.2g} mm/s")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("compression speed v [mm/s]")
    ax.set_ylabel("Young's modulus [kPa]")
    ax.legend(fontsize=8)
    return ax


def plot_lab_vs_simulation(lab_alpha, lab_E, sim_alpha, sim_E, ax=None, lab_err=None,
                           sim_err=None, normalize: bool = True, lab_label="experiment",
                           sim_label="simulation"):
    """Overlay E(alpha) of the laboratory and of the simulation.

    The units differ (Pa against reduced units), so by default each series is divided by its
    own largest value; ``normalize=False`` draws the simulation on a twin y axis.

    Args:
        lab_alpha, lab_E ((N,) float): laboratory fractions [dimensionless] and moduli [Pa].
        sim_alpha, sim_E ((M,) float): simulated fractions and moduli [reduced units].
        lab_err, sim_err ((N,), (M,) float or None): symmetric error bars, same units.
        normalize (bool): divide each series by its maximum.

    Returns:
        Axes (the main one)
    """
    ax = _axes(ax)
    la, lE = np.asarray(lab_alpha, float), np.asarray(lab_E, float)
    sa, sE = np.asarray(sim_alpha, float), np.asarray(sim_E, float)
    le = None if lab_err is None else np.asarray(lab_err, float)
    se = None if sim_err is None else np.asarray(sim_err, float)
    if normalize:
        fl, fs = np.nanmax(lE), np.nanmax(sE)
        ax.errorbar(la, lE / fl, yerr=None if le is None else le / fl, marker="o", capsize=2,
                    label=lab_label)
        ax.errorbar(sa, sE / fs, yerr=None if se is None else se / fs, marker="s", capsize=2,
                    label=sim_label)
        ax.set_ylabel(r"$E / E_{max}$")
        ax.legend(fontsize=8)
    else:
        ax.errorbar(la, lE * 1e-3, yerr=None if le is None else le * 1e-3, marker="o",
                    capsize=2, color="C0", label=lab_label)
        ax.set_ylabel("E (experiment) [kPa]", color="C0")
        ax2 = ax.twinx()
        ax2.errorbar(sa, sE, yerr=se, marker="s", capsize=2, color="C1", label=sim_label)
        ax2.set_ylabel("E (simulation) [reduced]", color="C1")
    ax.set_xlabel(r"coated fraction $\alpha$")
    return ax
