"""Figures of the simulated laboratory tests (matplotlib, Agg backend, written atomically).

The CLI modules never import matplotlib; they call these functions with plain tables (lists of
dicts as written to the CSV files). Every figure's alpha axis names its fraction basis
(``xlabel``, e.g. ``"alpha (mass fraction)"``).
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

__all__ = ["compress_figure", "rate_figure", "shear_figure", "slump_figure"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path) -> Path:
    from ..io.atomic import atomic_write

    plt = _plt()
    path = Path(path)
    fig.tight_layout()
    with atomic_write(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
    return path


def _by(rows, key):
    out = defaultdict(list)
    for r in rows:
        out[r[key]].append(r)
    return out


def slump_figure(path, rows, curves, akey: str, xlabel: str, keep: float = 0.9,
                 collapse: float = 0.5) -> Path:
    """``shape_retention.png``: H/H0 over time per alpha, and the final H/H0 against alpha.

    Args:
        rows (list of dict): one per alpha with ``akey`` and ``ratio``.
        curves (list of dict): ``akey``, ``time``, ``height`` records.
        akey (str): the alpha column (e.g. ``"alpha_mass"``).
        xlabel (str): label of the alpha axis (names the fraction basis).
    """
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for a, cs in _by(curves, akey).items():
        h0 = cs[0]["height"]
        ax[0].plot([c["time"] for c in cs], [c["height"] / h0 for c in cs],
                   label=f"{akey}={a:g}")
    ax[0].set_xlabel("time [gamma/k]")
    ax[0].set_ylabel("H / H0")
    ax[0].legend(fontsize=7)
    ax[1].plot([r[akey] for r in rows], [r["ratio"] for r in rows], "o-")
    ax[1].axhline(keep, ls=":", c="g")
    ax[1].axhline(collapse, ls=":", c="r")
    ax[1].set_xlabel(xlabel)
    ax[1].set_ylabel("final H / H0")
    return _save(fig, path)


def compress_figure(path, rows, curves, bulges, akey: str, xlabel: str) -> Path:
    """``compress.png``: stress-strain curves, E against alpha, bulging against strain."""
    plt = _plt()
    fig, ax = plt.subplots(1, 3, figsize=(14, 4))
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
    return _save(fig, path)


def shear_figure(path, curves, akey: str) -> Path:
    """``shear.png``: largest coated cluster / initial against shear strain, per alpha."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5, 4))
    for a, cs in _by(curves, akey).items():
        l0 = max(cs[0]["largest"], 1)
        ax.plot([c["strain"] for c in cs], [c["largest"] / l0 for c in cs],
                label=f"{akey}={a:g}")
    ax.set_xlabel("shear strain")
    ax.set_ylabel("largest coated cluster / initial")
    ax.legend(fontsize=7)
    return _save(fig, path)


def rate_figure(path, branch_rows, fraction: str) -> Path:
    """``rate.png``: E1 and E2 against plate speed, one line per bond lifetime."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for lab, br in _by(branch_rows, "tau").items():
        for nm, m in (("E1", "o"), ("E2", "s")):
            ax.plot([b["v"] for b in br], [b[nm] for b in br], m + "-",
                    label=f"{nm} tau={lab}")
    ax.set_xscale("log")
    ax.set_xlabel("v [<d> k / gamma]")
    ax.set_ylabel("E [k/<d>]")
    ax.set_title(f"E1, E2: means over alpha ({fraction} fraction)", fontsize=9)
    ax.legend(fontsize=7)
    return _save(fig, path)
