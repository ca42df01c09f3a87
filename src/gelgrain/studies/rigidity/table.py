"""The tables of the rigidity study: mean and standard deviation per alpha
(``rigidity.csv``) and the thresholds of each criterion and modulus."""

from __future__ import annotations

import math

import numpy as np

from ..thresholds import BETA_R_LEVEL, MODULUS_LEVEL, crossing, modulus_jump, modulus_onset

#: quantities aggregated into mean and standard deviation (``rigidity.csv``)
QUANTITIES = ("beta_proxy", "beta_central", "beta_frictional", "G_network", "E_network",
              "Ez_network", "G_relaxed", "E_relaxed", "Ez_relaxed", "pressure_relaxed")


TABLE_COLUMNS = ("fraction", "rc", "alpha", "n_samples",
                 *(f"{q}_{s}" for q in QUANTITIES for s in ("mean", "std")),
                 "wrap_central_fraction", "wrap_frictional_fraction", "fire_converged_fraction")


CRITERIA = ("beta_proxy", "beta_central", "beta_frictional")


MODULI = ("G_network", "E_network", "G_relaxed", "E_relaxed")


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


def rigidity_thresholds(table) -> dict:
    """Thresholds of the rigidity table: for each criterion the alpha where its mean crosses
    :data:`gelgrain.studies.thresholds.BETA_R_LEVEL` (the level of the report's rigid
    thresholds); for each modulus its onset (:func:`modulus_onset`) and largest jump
    (:func:`modulus_jump`)."""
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


__all__ = ["CRITERIA", "MODULI", "MODULUS_LEVEL", "QUANTITIES", "TABLE_COLUMNS",
           "aggregate_rigidity", "rigidity_thresholds"]
