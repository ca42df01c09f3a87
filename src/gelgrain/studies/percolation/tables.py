"""The tables of the percolation study: columns, aggregation per alpha (mean and standard
deviation over samples) and the thresholds of an aggregated table."""

from __future__ import annotations

import math

import numpy as np

from ...mixture import FRACTIONS, Mixture
from ..thresholds import BETA_C_LEVEL, BETA_R_LEVEL, crossing
from .params import StudyParams, study_mixture

CSV_COLUMNS = ("alpha", "n_samples", "beta_c_mean", "beta_c_std", "z_cluster_mean",
               "z_cluster_std", "beta_r_mean", "beta_r_std", "wrap_c_fraction", "wrap_r_fraction")


SAMPLE_COLUMNS = ("rc", "config", "replacement", "alpha", "n", "n_coated", "beta_c", "z_cluster",
                  "dimension_c", "wrap_c", "num_clusters", "beta_r", "dimension_r", "wrap_r",
                  "num_rigid", "num_rigid_clusters")


#: extra sample columns outside the legacy study: the fraction basis of ``alpha`` and the
#: realised coated fractions of the sample in all three bases
FRACTION_SAMPLE_COLUMNS = ("fraction", "alpha_number", "alpha_volume", "alpha_mass")


def sample_columns(params: StudyParams) -> tuple:
    """Columns of ``samples.csv``: :data:`SAMPLE_COLUMNS`, plus the fraction columns and the
    pebble-game order parameters outside the legacy study."""
    if params.legacy:
        return SAMPLE_COLUMNS
    return (*SAMPLE_COLUMNS, *FRACTION_SAMPLE_COLUMNS,
            *(f"beta_p_{k}" for k in params.pebble))


def table_columns(params: StudyParams) -> tuple:
    """Columns of ``percolation.csv``: exactly :data:`CSV_COLUMNS` for the legacy study;
    otherwise ``fraction`` (the basis of ``alpha``), :data:`CSV_COLUMNS`, the mean realised
    fractions ``alpha_number_mean``, ``alpha_volume_mean``, ``alpha_mass_mean`` and, per
    pebble game, ``beta_p_<kind>_mean`` / ``_std``."""
    if params.legacy:
        return CSV_COLUMNS
    cols = ["fraction", *CSV_COLUMNS, *(f"alpha_{k}_mean" for k in FRACTIONS)]
    for k in params.pebble:
        cols += [f"beta_p_{k}_mean", f"beta_p_{k}_std"]
    return tuple(cols)


def _std(v):
    v = np.asarray(v, dtype=float)
    return float(v.std(ddof=1)) if v.size > 1 else 0.0


def aggregate(rows, rc: float, alphas) -> list[dict]:
    """Mean and standard deviation (ddof = 1) over samples, one dict per alpha (CSV_COLUMNS)."""
    out = []
    for a in alphas:
        sel = [r for r in rows if math.isclose(r["rc"], rc) and math.isclose(r["alpha"], a)]
        if not sel:
            continue
        bc = [r["beta_c"] for r in sel]
        z = [r["z_cluster"] for r in sel]
        br = [r["beta_r"] for r in sel]
        out.append({
            "alpha": a, "n_samples": len(sel),
            "beta_c_mean": float(np.mean(bc)), "beta_c_std": _std(bc),
            "z_cluster_mean": float(np.mean(z)), "z_cluster_std": _std(z),
            "beta_r_mean": float(np.mean(br)), "beta_r_std": _std(br),
            "wrap_c_fraction": float(np.mean([r["wrap_c"] for r in sel])),
            "wrap_r_fraction": float(np.mean([r["wrap_r"] for r in sel])),
        })
    return out


def aggregate_study(rows, rc: float, params: StudyParams) -> list[dict]:
    """:func:`aggregate` plus, outside the legacy study, the fraction basis, the mean realised
    fractions and the pebble-game order parameters (columns :func:`table_columns`)."""
    out = aggregate(rows, rc, params.alphas)
    if params.legacy:
        return out
    for t in out:
        sel = [r for r in rows if math.isclose(r["rc"], rc) and math.isclose(r["alpha"],
                                                                          t["alpha"])]
        t["fraction"] = params.fraction
        for k in FRACTIONS:
            t[f"alpha_{k}_mean"] = float(np.mean([r[f"alpha_{k}"] for r in sel]))
        for k in params.pebble:
            v = np.array([r[f"beta_p_{k}"] for r in sel], float)
            v = v[np.isfinite(v)]
            t[f"beta_p_{k}_mean"] = float(v.mean()) if v.size else float("nan")
            t[f"beta_p_{k}_std"] = _std(v) if v.size else float("nan")
            t[f"beta_p_{k}_n"] = int(v.size)
    return out


def thresholds(table, params: StudyParams, mix: Mixture | None = None) -> dict:
    """Thresholds of one aggregated table, in the table's basis and in mass fraction.

    connectivity: alpha where beta_c crosses :data:`BETA_C_LEVEL`; rigid_proxy (and
    pebble_<kind>): where beta_r (beta_p) crosses :data:`BETA_R_LEVEL` (linear interpolation,
    None if never). Mass fractions use the study's mixture.
    """
    mix = study_mixture(params) if mix is None else mix
    a = [r["alpha"] for r in table]
    found = {"connectivity": crossing(a, [r["beta_c_mean"] for r in table], BETA_C_LEVEL),
             "rigid_proxy": crossing(a, [r["beta_r_mean"] for r in table], BETA_R_LEVEL)}
    for k in params.pebble:
        key = f"beta_p_{k}_mean"
        if table and key in table[0]:
            ok = [(r["alpha"], r[key]) for r in table if np.isfinite(r[key])]
            found[f"pebble_{k}"] = crossing([u for u, _ in ok], [v for _, v in ok],
                                            BETA_R_LEVEL) if ok else None
    out = {}
    for name, v in found.items():
        out[name] = {params.fraction: v, "mass": None if v is None else
                     mix.convert(v, params.fraction, "mass"),
                     "number": None if v is None else mix.convert(v, params.fraction, "number")}
    return out


def rc_tag(rc: float) -> str:
    """The r_c of a file name, e.g. ``percolation_rc1.05.csv``."""
    return f"{rc:.2f}"
