"""The three figures of ``gelgrain experiment`` (Agg figures, no pyplot state).

Inputs are plain rows (as in the CSV tables) and snapshots; every figure carries a caption
line with the sample size, seeds, mixture and gelgrain version, and :func:`save` writes the
parameters into the PNG's text chunks as well.
"""

from __future__ import annotations

import json
import math
import textwrap
from collections import defaultdict

import numpy as np

from ..._version import __version__
from .thresholds import KEEP

__all__ = ["figure1", "figure2", "figure3", "save", "side_view"]

SAND = "#d9b77a"
COATED = "#c0392b"
ALPHA_LABEL = "coated mass fraction alpha"


def _figure(nrows, ncols, size):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    return fig, np.atleast_2d(fig.subplots(nrows, ncols, squeeze=False))


def save(fig, path, meta: dict, dpi: int = 120) -> None:
    """Write ``fig`` as PNG atomically, with ``meta`` (parameters, seeds) and the gelgrain
    version in its text chunks."""
    from ...io.atomic import atomic_write

    info = {"Software": f"gelgrain {__version__}",
            "Description": json.dumps(meta, default=str, sort_keys=True)}
    with atomic_write(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", metadata=info)


def _caption(fig, meta):
    fig.suptitle(f"N = {meta['n']}, seeds {meta['seeds']}, mixture {meta['mixture']} "
                 f"(mass fractions), gelgrain {__version__}", fontsize=8)


def side_view(ax, packing, title: str = "", slab: float = 2.0):
    """Grains of the slab |y - y_c| < ``slab`` as discs in the (x, z) plane, coated ones
    coloured, drawn back to front."""
    from matplotlib.collections import EllipseCollection

    x = packing.unwrapped_positions
    d = packing.diameters
    c = np.asarray(packing.coated, bool)
    yc = float(np.mean(x[:, 1]))
    xc = float(np.mean(x[:, 0]))
    sel = np.abs(x[:, 1] - yc) < slab
    order = np.argsort(-(x[sel, 1] - yc))
    xs, zs, ds, cs = (x[sel, 0] - xc)[order], x[sel, 2][order], d[sel][order], c[sel][order]
    ax.add_collection(EllipseCollection(ds, ds, 0.0, units="xy", offsets=np.c_[xs, zs],
                                        offset_transform=ax.transData,
                                        facecolors=np.where(cs, COATED, SAND),
                                        edgecolors="0.3", linewidths=0.2))
    ax.set_aspect("equal")
    ax.set_xlim(xs.min() - 1.5 if xs.size else -1, xs.max() + 1.5 if xs.size else 1)
    ax.set_ylim(0.0, (zs.max() + 1.5) if zs.size else 1.0)
    ax.set_title(title, fontsize=8)
    ax.tick_params(labelsize=6)
    return ax


def _by_alpha(rows, key):
    g = defaultdict(list)
    for r in rows:
        v = r.get(key)
        if v is not None and isinstance(v, (int, float)) and math.isfinite(v):
            g[r["alpha"]].append(float(v))
    a = sorted(g)
    return (np.array(a), np.array([np.mean(g[k]) for k in a]),
            np.array([np.std(g[k], ddof=1) if len(g[k]) > 1 else 0.0 for k in a]))


def figure1(views, slump_rows, thresholds, meta, paper):
    """Figure 1: side views at release and at the end (columns: the view alphas), H/H0 and
    the verdict per alpha, the heap angle of the collapsed samples.

    Args:
        views (list): ``(alpha, release Packing, final Packing, ratio, verdict)``.
        slump_rows (list of dict): the slump rows (all seeds).
        thresholds (dict): the experimental thresholds (``heap_angle`` ...).
        meta (dict): ``n``, ``seeds``, ``mixture``.
        paper (dict): the paper's numbers (``heap_angle_deg`` range).
    """
    ncol = max(len(views), 2)
    fig, ax = _figure(3, ncol, (3.2 * ncol, 8.5))
    for k, (a, rel, fin, ratio, verdict) in enumerate(views):
        side_view(ax[0, k], rel, f"alpha = {a:g}: released")
        side_view(ax[1, k], fin, f"alpha = {a:g}: end, H/H0 = {ratio:.2f} ({verdict})")
    for k in range(len(views), ncol):
        ax[0, k].set_visible(False)
        ax[1, k].set_visible(False)
    for a_ in ax[2, 2:]:
        a_.set_visible(False)
    h = ax[2, 0]
    colours = {"keeps shape": "tab:green", "partial": "tab:orange", "collapsed": "tab:red"}
    for r in slump_rows:
        h.plot(r["alpha"], r["ratio"], "o", ms=4, color=colours.get(r["verdict"], "k"),
               alpha=0.7)
    a, m, s = _by_alpha(slump_rows, "ratio")
    h.errorbar(a, m, s, color="k", lw=1, capsize=2)
    h.axhline(KEEP, ls=":", c="tab:green")
    levels = [r["collapse_level"] for r in slump_rows if "collapse_level" in r]
    if levels:  # the height of the sample as a heap at the repose angle
        h.axhline(float(np.mean(levels)), ls=":", c="tab:red")
    for nm, c in (("slump_partial_from", "tab:orange"), ("slump_kept_from", "tab:green")):
        t = thresholds.get(nm, {})
        if math.isfinite(t.get("mean", math.nan)):
            h.axvline(t["mean"], c=c, lw=0.8)
    h.set_xlim(-0.05, 1.05)
    h.set_xlim(-0.05, 1.05)
    h.set_xlabel(ALPHA_LABEL)
    h.set_ylabel("final H / H0 (dots: seeds, coloured by verdict)")
    g = ax[2, 1]
    col = [r for r in slump_rows if r["verdict"] == "collapsed"]
    a, m, s = _by_alpha(col, "heap_angle_deg")
    if a.size:
        g.errorbar(a, m, s, fmt="o", capsize=2, label="collapsed samples")
    lo, hi = paper["heap_angle_deg"]
    g.axhspan(lo, hi, color="0.85", label="paper")
    g.set_xlabel(ALPHA_LABEL)
    g.set_ylabel("heap angle [deg]")
    g.set_xlim(-0.05, 1.05)
    g.legend(fontsize=7)
    _caption(fig, meta)
    return fig


def figure2(curves, e_alpha, branch_rows, fits, branches_E, thresholds, meta):
    """Figure 2: sigma-epsilon at the stress alphas (slowest speed, first seed), E(alpha)
    with the spread over seeds (collapsed samples flagged), E1 and E2; E1, E2 against v with
    and without the bond lifetime, the v_t fit and tau_fit against the tau put in."""
    fig, ax = _figure(2, 2, (10, 8))
    s = ax[0, 0]
    for a, c in sorted(curves.items()):
        s.plot(c["strain"], c["stress"], lw=1, label=f"alpha = {a:g}")
    s.set_xlabel("strain")
    s.set_ylabel("stress [k/<d>]")
    s.set_title(f"compression at v = {meta['v_slow']:g} (seed {meta['seeds'][0]})", fontsize=9)
    s.legend(fontsize=7)
    e = ax[0, 1]
    a = np.array([r["alpha"] for r in e_alpha])
    E = np.array([r["E"] for r in e_alpha], float)
    err = np.array([r["E_err"] for r in e_alpha], float)
    e.errorbar(a, E, np.nan_to_num(err), fmt="o-", capsize=2, label="E (mean, sd over seeds)")
    flag = [r["alpha"] for r in e_alpha if r["n_collapsed"] > 0]
    if flag:
        base = np.nanmin(E[np.isfinite(E)]) if np.isfinite(E).any() else 1.0
        e.plot(flag, [0.5 * base] * len(flag), "x", color="tab:red", ms=8,
               label="collapsed under load (some seeds)")
    for nm, (lo, hi), c in (("E1", (0.4, 0.5), "tab:blue"), ("E2", (0.6, 1.0), "tab:green")):
        v = branches_E.get(nm, math.nan)
        if math.isfinite(v):
            e.hlines(v, lo, hi, colors=c, lw=2, label=f"{nm} = {v:.3g}")
    t = thresholds.get("E_jump", {})
    if math.isfinite(t.get("mean", math.nan)):
        e.axvline(t["mean"], ls=":", c="k", label=f"largest jump at {t['mean']:.2f}")
    e.set_yscale("log")
    e.set_xlim(-0.05, 1.05)
    e.set_xlabel(ALPHA_LABEL)
    e.set_ylabel("E [k/<d>]")
    e.legend(fontsize=7)
    r = ax[1, 0]
    by = defaultdict(list)
    for b in branch_rows:
        by[b["tau"]].append(b)
    fit_by = {f["tau"]: f for f in fits}
    for lab, br in by.items():
        br = sorted(br, key=lambda b: b["v"])
        ls = "-" if lab == "inf" else "--"
        name = "no lifetime" if lab == "inf" else f"tau = {lab}"
        for nm, m in (("E1", "o"), ("E2", "s")):
            r.plot([b["v"] for b in br], [b[nm] for b in br], m + ls, ms=4,
                   label=f"{nm}, {name}")
        f = fit_by.get(lab)
        if f and f["ok"] and lab != "inf" and math.isfinite(f["v_t"]):
            vs = np.logspace(math.log10(br[0]["v"]), math.log10(br[-1]["v"]), 100)
            x = (np.log10(vs) - f["log10_v_t"]) / f["width"]
            for nm in ("E1", "E2"):
                lo, hi = f.get(f"{nm}_lo", math.nan), f.get(f"{nm}_hi", math.nan)
                if math.isfinite(lo) and math.isfinite(hi):
                    r.plot(vs, lo + (hi - lo) / (1.0 + np.exp(-x)), ":", c="0.4", lw=1)
            r.axvline(f["v_t"], c="0.5", lw=0.8)
            r.text(f["v_t"], r.get_ylim()[1], f" v_t = {f['v_t']:.2g}", fontsize=7,
                   va="top")
    r.set_xscale("log")
    r.set_yscale("log")
    r.set_xlabel("plate speed v [<d>/t]")
    r.set_ylabel("E1, E2 [k/<d>]")
    r.set_title("dotted: the sigmoid fit (lifetime); grey line: v_t", fontsize=8)
    r.legend(fontsize=6)
    q = ax[1, 1]
    lab = [f for f in fits if f["tau"] != "inf"]
    for k, f in enumerate(lab):
        q.errorbar([k], [f["tau_fit"]], [np.nan_to_num(f["tau_fit_err"])], fmt="o",
                   capsize=3, label="tau_fit = <d>/v_t" if k == 0 else None)
        q.plot([k], [f["tau_in"]], "s", mfc="none", mec="k", ms=9,
               label="tau put in" if k == 0 else None)
    q.set_title("\n".join(textwrap.wrap("fit: " + "; ".join(f["message"] for f in lab), 70)),
                fontsize=7)
    q.set_xticks(range(len(lab)), [f"tau = {f['tau']}" for f in lab])
    q.set_yscale("log")
    q.set_ylabel("bond lifetime [t]")
    q.legend(fontsize=7)
    _caption(fig, meta)
    return fig


def figure3(compress_curves, compress_rows, shear_rows, meta):
    """Figure 3: compression and shear to the final strain: stress-strain, bonds lost, the
    largest coated cluster (one piece or not), and the creep speed after the loading stops
    over the loading speed."""
    fig, ax = _figure(2, 2, (10, 8))
    s = ax[0, 0]
    for a, c in sorted(compress_curves.items()):
        s.plot(c["strain"], c["stress"], lw=1, label=f"alpha = {a:g}")
    s.set_xlabel("compressive strain")
    s.set_ylabel("stress [k/<d>]")
    s.set_title(f"compression to {meta['max_strain']:g} (seed {meta['seeds'][0]}); the "
                "shear test records no stress", fontsize=8)
    s.legend(fontsize=6)
    b = ax[0, 1]
    for rows, nm, m in ((compress_rows, "compression", "o-"), (shear_rows, "shear", "s--")):
        a, mu, sd = _by_alpha(rows, "bonds_lost")
        b.errorbar(a, mu, sd, fmt=m, capsize=2, label=nm)
    b.set_xlim(-0.05, 1.05)
    b.set_xlabel(ALPHA_LABEL)
    b.set_ylabel("fraction of coated bonds lost")
    b.legend(fontsize=7)
    c = ax[1, 0]
    for rows, nm, m in ((compress_rows, "compression", "o-"), (shear_rows, "shear", "s--")):
        rr = [{**r, "keep": r["largest_final"] / r["largest_initial"]}
              for r in rows if r.get("largest_initial")]
        a, mu, sd = _by_alpha(rr, "keep")
        c.errorbar(a, mu, sd, fmt=m, capsize=2, label=nm)
    c.axhline(0.5, ls=":", c="tab:red", label="one-piece level")
    c.set_xlim(-0.05, 1.05)
    c.set_xlabel(ALPHA_LABEL)
    c.set_ylabel("largest coated cluster, final / initial")
    c.legend(fontsize=7)
    h = ax[1, 1]
    for rows, nm, m in ((compress_rows, "compression", "o-"), (shear_rows, "shear", "s--")):
        a, mu, sd = _by_alpha(rows, "creep_over_load")
        h.errorbar(a, mu, sd, fmt=m, capsize=2, label=nm)
    h.axhline(meta["still_ratio"], ls=":", c="k", label="stands still below")
    h.set_yscale("log")
    h.set_xlim(-0.05, 1.05)
    h.set_xlabel(ALPHA_LABEL)
    h.set_ylabel(f"creep speed / loading speed (hold {meta['hold_time']:g})")
    h.legend(fontsize=7)
    _caption(fig, meta)
    return fig
