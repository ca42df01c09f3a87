"""Figures of the simulated laboratory tests.

Every function takes ``ax=None`` (or ``axes=None`` for a figure of several panels: a new
figure is made, no pyplot state, no backend chosen) and returns what it drew on; save with
:func:`gelgrain.plot.save`. The inputs are plain tables (lists of dicts as written to the CSV
files); every alpha axis names its fraction basis (``xlabel``, e.g.
``"alpha (mass fraction)"``).
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

__all__ = ["compress_figure", "rate_figure", "shear_figure", "slump_figure"]


def _axes(axes, ncols: int, figsize):
    """``axes`` if given, else ``ncols`` Axes of a new Agg figure (one Axes when ncols == 1)."""
    if axes is not None:
        return axes
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    ax = fig.subplots(1, ncols)
    return ax


def _by(rows, key):
    out = defaultdict(list)
    for r in rows:
        out[r[key]].append(r)
    return out


def slump_figure(rows, curves, akey: str, xlabel: str, keep: float = 0.9, axes=None):
    """``shape_retention.png``: H/H0 over time per alpha, and the final H/H0 against alpha.

    Args:
        rows (list of dict): one per alpha with ``akey``, ``ratio`` and ``collapse_level``
            (drawn: the height of the sample as a heap at the angle of repose).
        curves (list of dict): ``akey``, ``time``, ``height`` records.
        akey (str): the alpha column (e.g. ``"alpha_mass"``).
        xlabel (str): label of the alpha axis (names the fraction basis).
        axes: two Axes (default: a new figure).

    Returns:
        the two Axes.
    """
    ax = _axes(axes, 2, (10, 4))
    for a, cs in _by(curves, akey).items():
        h0 = cs[0]["height"]
        ax[0].plot([c["time"] for c in cs], [c["height"] / h0 for c in cs],
                   label=f"{akey}={a:g}")
    ax[0].set_xlabel("time [sqrt(rho <d>^3 / k)]")
    ax[0].set_ylabel("H / H0")
    ax[0].legend(fontsize=7)
    ax[1].plot([r[akey] for r in rows], [r["ratio"] for r in rows], "o-")
    ax[1].axhline(keep, ls=":", c="g")
    levels = [r["collapse_level"] for r in rows if "collapse_level" in r]
    if levels:
        ax[1].axhline(float(np.mean(levels)), ls=":", c="r", label="heap at the repose angle")
    ax[1].set_xlabel(xlabel)
    ax[1].set_ylabel("final H / H0")
    return ax


def compress_figure(rows, curves, bulges, akey: str, xlabel: str, axes=None):
    """``compress.png``: stress-strain curves, E against alpha, bulging against strain
    (three Axes, returned)."""
    ax = _axes(axes, 3, (14, 4))
    for a, cs in _by(curves, akey).items():
        ax[0].plot([c["strain"] for c in cs], [c["stress"] for c in cs], label=f"{akey}={a:g}")
    for a, bs in _by(bulges, akey).items():
        ax[2].plot([b["strain"] for b in bs], [b["bulge"] for b in bs], label=f"{akey}={a:g}")
    ax[0].set_xlabel("strain")
    ax[0].set_ylabel("stress F/A0 [k/<d>]")
    ax[0].legend(fontsize=7)
    ax[1].errorbar([r[akey] for r in rows], [r["E"] for r in rows],
                   [r["E_err"] for r in rows], fmt="o-")
    ax[1].set_xlabel(xlabel)
    ax[1].set_ylabel("E [k/<d>]")
    ax[2].set_xlabel("strain")
    ax[2].set_ylabel("R_mid / R_base")
    return ax


def shear_figure(curves, akey: str, ax=None):
    """``shear.png``: largest coated cluster / initial against shear strain, per alpha."""
    ax = _axes(ax, 1, (5, 4))
    for a, cs in _by(curves, akey).items():
        l0 = max(cs[0]["largest"], 1)
        ax.plot([c["strain"] for c in cs], [c["largest"] / l0 for c in cs],
                label=f"{akey}={a:g}")
    ax.set_xlabel("shear strain")
    ax.set_ylabel("largest coated cluster / initial")
    ax.legend(fontsize=7)
    return ax


def rate_figure(branch_rows, fraction: str, ax=None):
    """``rate.png``: E1 and E2 against plate speed, one line per bond lifetime."""
    ax = _axes(ax, 1, (5.5, 4))
    for lab, br in _by(branch_rows, "tau").items():
        for nm, m in (("E1", "o"), ("E2", "s")):
            ax.plot([b["v"] for b in br], [b[nm] for b in br], m + "-",
                    label=f"{nm} tau={lab}")
    ax.set_xscale("log")
    ax.set_xlabel("v [<d> / time]")
    ax.set_ylabel("E [k/<d>]")
    ax.set_title(f"E1, E2: means over alpha ({fraction} fraction)", fontsize=9)
    ax.legend(fontsize=7)
    return ax
