"""The thresholds of ``gelgrain experiment``, computed from the runs' rows, with their spread
over seeds, beside the paper's numbers and the rigidity criteria.

Each experimental threshold is computed seed by seed on the mass-fraction grid with the
crossing helpers of :mod:`gelgrain.studies.thresholds`, then summarised by the mean and the
standard deviation over seeds (ddof = 1; n/a with one seed):

* ``slump_partial_from``: H/H0 (slump) first rises above the verdict's collapse level, the
  height of the sample as a heap at the repose angle (:func:`gelgrain.mechanics.slump.heap_ratio`,
  in each row);
* ``slump_kept_from``: H/H0 first reaches the keep level 0.9;
* ``heap_angle``: the pile's angle, mean over the collapsed samples [degrees];
* ``compress_stands_from``: E (0 where the plate force never rose, a collapse) first departs
  from ~0: rises by ``MODULUS_LEVEL`` (0.05) of its range over the grid
  (:func:`gelgrain.studies.thresholds.modulus_onset`, as the rigidity study's moduli);
* ``E_jump``: middle of the grid interval with the largest rise of log E (over the samples
  that stand);
* ``one_piece_compress_from``, ``one_piece_shear_from``: the largest coated cluster first
  stays one piece to the final strain;
* ``rise_E1``, ``rise_E2``: E_hi / E_lo of the sigmoid fit with the bond lifetime;
* ``v_t``, ``tau_fit``: the transition speed and <d>/v_t (reduced and laboratory units);
* rigidity criteria: ``beta_c`` crosses 0.5 (connectivity), ``beta_proxy``, ``beta_central``,
  ``beta_frictional`` cross 0.15 (the levels of ``gelgrain reproduce``).

:func:`threshold_table` puts them beside the paper's numbers (``thresholds.csv``) and
:func:`criterion_sentence` says which criterion an experimental threshold follows.
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

from ..paper_values import PAPER_LAB
from ..thresholds import (
    BETA_C_LEVEL,
    BETA_R_LEVEL,
    MODULUS_LEVEL,
    crossing,
    modulus_jump,
    modulus_onset,
)

__all__ = ["CRITERIA", "KEEP", "criterion_sentence", "e_alpha_table",
           "experimental_thresholds", "paper_text", "per_seed", "rate_fits",
           "rigidity_thresholds", "summarise", "threshold_table"]

#: the slump verdict's keep level on H/H0 (:func:`gelgrain.mechanics.slump.slump` default)
KEEP = 0.9

#: rigidity criteria: (column, level, label)
CRITERIA = (("beta_c", BETA_C_LEVEL, "connectivity percolation (beta_c = 0.5)"),
            ("beta_proxy", BETA_R_LEVEL, f"the >= 6 coated contacts proxy (beta = "
                                          f"{BETA_R_LEVEL})"),
            ("beta_central", BETA_R_LEVEL, f"the central-force pebble game (beta = "
                                            f"{BETA_R_LEVEL})"),
            ("beta_frictional", BETA_R_LEVEL, f"the frictional pebble game (beta = "
                                               f"{BETA_R_LEVEL})"))


def _f(v) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return math.nan
    return x


def per_seed(rows, key: str = "run_seed") -> dict:
    """``{seed: rows sorted by alpha}``."""
    out = defaultdict(list)
    for r in rows:
        out[r[key]].append(r)
    return {s: sorted(rs, key=lambda r: r["alpha"]) for s, rs in sorted(out.items())}


def summarise(values) -> dict:
    """Mean, standard deviation over seeds (ddof 1; NaN with fewer than 2) and count of the
    finite values (None is a seed without a crossing)."""
    v = np.array([_f(x) for x in values if x is not None], float)
    v = v[np.isfinite(v)]
    return {"mean": float(v.mean()) if v.size else math.nan,
            "std": float(v.std(ddof=1)) if v.size > 1 else math.nan,
            "n_seeds": int(v.size), "n_runs": len(list(values)),
            "values": [float(x) for x in v]}


def collapsed(row) -> bool:
    """A compression whose plate force never rose above the noise, or without a modulus."""
    return not math.isfinite(_f(row.get("E")))


def _crossing(rs, values, level):
    return crossing([r["alpha"] for r in rs], values, level)


def experimental_thresholds(slump, compress, shear) -> dict:
    """The per-seed values and summaries of the experimental thresholds of the mass-fraction
    grid (keys in the module docstring; each ``{"per_seed": {seed: value}, **summarise}``)."""
    per: dict = defaultdict(dict)
    for s, rs in per_seed(slump).items():
        ratio = [_f(r["ratio"]) for r in rs]
        # above the heap's height: the ratio's excess over each sample's collapse level
        per["slump_partial_from"][s] = _crossing(
            rs, [x - _f(r.get("collapse_level", 0.5)) for x, r in zip(ratio, rs, strict=True)],
            0.0)
        per["slump_kept_from"][s] = _crossing(rs, ratio, KEEP)
        ang = [_f(r.get("heap_angle_deg")) for r in rs if r["verdict"] == "collapsed"]
        ang = [a for a in ang if math.isfinite(a)]
        per["heap_angle"][s] = float(np.mean(ang)) if ang else None
    for s, rs in per_seed(compress).items():
        # frictional grains give a plate force even where nothing holds them together: the
        # sample stands where E departs from ~0 (the rigidity study's rule; no modulus = 0)
        per["compress_stands_from"][s] = modulus_onset(
            [r["alpha"] for r in rs], [0.0 if collapsed(r) else max(_f(r["E"]), 0.0)
                                       for r in rs])
        ok = [r for r in rs if not collapsed(r)]
        per["E_jump"][s] = modulus_jump([r["alpha"] for r in ok], [_f(r["E"]) for r in ok])
        if all("one_piece" in r for r in rs):
            per["one_piece_compress_from"][s] = _crossing(rs, [float(bool(r["one_piece"]))
                                                               for r in rs], 0.5)
    for s, rs in per_seed(shear).items():
        per["one_piece_shear_from"][s] = _crossing(rs, [float(bool(r.get(
            "one_piece", r["largest_initial"] > 0 and not r["failed"]))) for r in rs], 0.5)
    return {k: {"per_seed": v, **summarise(v.values())} for k, v in per.items()}


def rigidity_thresholds(rows) -> dict:
    """Per-seed crossings and summaries of the rigidity criteria (:data:`CRITERIA`)."""
    out = {}
    for col, level, _ in CRITERIA:
        v = {s: _crossing(rs, [_f(r[col]) for r in rs], level)
             for s, rs in per_seed(rows).items()}
        out[col] = {"per_seed": v, **summarise(v.values())}
    return out


def e_alpha_table(compress, akey: str = "alpha_mass") -> list[dict]:
    """E(alpha) over seeds: one row per alpha with ``alpha`` (the mass fraction, the column
    ``gelgrain labdata --simulation`` reads), ``alpha_number``, ``E`` (mean over the seeds
    whose sample stands), ``E_err`` (standard deviation over them; the fit error with one
    seed), ``E_sem`` and the collapsed count."""
    groups = defaultdict(list)
    for r in compress:
        groups[r["alpha"]].append(r)
    out = []
    for a in sorted(groups):
        rs = groups[a]
        e = np.array([_f(r["E"]) for r in rs if not collapsed(r)], float)
        n = int(e.size)
        if n > 1:
            err = float(e.std(ddof=1))
        elif n == 1:
            err = _f(next(r["E_err"] for r in rs if not collapsed(r)))
        else:
            err = math.nan
        out.append({"alpha": float(a), akey: float(rs[0][akey]),
                    "alpha_number": float(rs[0]["alpha_number"]),
                    "E": float(e.mean()) if n else math.nan, "E_err": err,
                    "E_sem": err / math.sqrt(n) if n > 1 else err,
                    "n_seeds": len(rs), "n_standing": n, "n_collapsed": len(rs) - n})
    return out


def rate_fits(rate_rows, akey: str = "alpha_mass") -> tuple[list, dict, list]:
    """E1, E2 per speed and lifetime, and the transition fit per lifetime.

    Args:
        rate_rows (list of dict): compressions with ``tau`` (None or the lifetime), ``v``,
            ``akey``, ``E``, ``E_err``.

    Returns:
        (table rows with the lifetime label, branches per label, one summary row per label:
        v_t, its error, tau_fit = <d>/v_t (reduced units, <d> = 1), the rise factors
        E_hi / E_lo of E1 and E2, the fit's message).
    """
    from ...mechanics.rate import rate_analysis, tau_label

    table = [{**r, "tau": tau_label(r["tau"])} for r in rate_rows]
    branches, transitions = rate_analysis(table, akey)
    lo = math.log10(min(r["v"] for r in table))
    hi = math.log10(max(r["v"] for r in table))
    fits = []
    for lab, tr in transitions.items():
        tin = math.inf if lab == "inf" else float(lab)
        row = {"tau": lab, "tau_in": tin, "ok": bool(tr.ok), "v_t": tr.v_t,
               "v_t_err": tr.v_t_err, "log10_v_t": tr.log10_v_t,
               "v_t_in_range": bool(tr.ok and lo <= tr.log10_v_t <= hi), "width": tr.width,
               "tau_fit": tr.tau if tr.ok and tr.tau is not None else math.nan,
               "tau_fit_err": tr.tau_err if tr.ok and tr.tau_err is not None else math.nan,
               "message": tr.message or ("ok" if tr.ok else "failed")}
        for nm in ("E1", "E2"):
            b = tr.branches.get(nm) if tr.ok else None
            rise, err = math.nan, math.nan
            row[f"{nm}_lo"], row[f"{nm}_hi"] = (b[0], b[1]) if b else (math.nan, math.nan)
            if b and b[0] > 0:
                elo, ehi, slo, shi = b
                rise = ehi / elo
                err = abs(rise) * math.hypot(slo / elo, shi / ehi) if ehi else math.nan
            elif b:  # a ratio to a modulus ~0 (the network dissolved at the slow end)
                row["message"] += f"; {nm}: E_lo = {b[0]:.3g} <= 0, no rise factor"
            row[f"rise_{nm}"], row[f"rise_{nm}_err"] = rise, err
        row["tau_fit_over_tau"] = row["tau_fit"] / tin
        fits.append(row)
    return table, branches, fits


def criterion_sentence(name: str, label: str, th: dict, rigidity: dict, spacing: float
                       ) -> str:
    """Which rigidity criterion an experimental threshold follows, from the numbers: the
    criterion nearest to it, and whether the two agree within their combined spread over
    seeds or, with one seed, within half the local grid spacing ``spacing``."""
    m = th.get("mean", math.nan)
    if not math.isfinite(m):
        return f"{label}: not located on the grid (no crossing), so no criterion is compared."
    best = None
    for col, _, clabel in CRITERIA:
        r = rigidity.get(col)
        if r is None or not math.isfinite(r["mean"]):
            continue
        d = abs(r["mean"] - m)
        if best is None or d < best[0]:
            best = (d, clabel, r)
    if best is None:
        return f"{label}: no rigidity criterion crosses its level on the grid."
    d, clabel, r = best
    s = [x for x in (th.get("std"), r.get("std")) if x is not None and math.isfinite(x)]
    tol = math.sqrt(sum(x * x for x in s)) if s else 0.0
    tol = max(tol, 0.5 * spacing)
    verdict = "follows" if d <= tol else "is nearest to, but apart from,"
    return (f"{label} (mass fraction {m:.3f}) {verdict} {clabel} at {r['mean']:.3f}: "
            f"difference {d:.3f}, tolerance {tol:.3f} (combined spread over seeds, at least "
            "half the grid spacing).")


def threshold_table(exp, rig, fits, units, mix, e):
    """One row per threshold (``thresholds.csv``, the report's table): the paper's value,
    gelgrain's mean and standard deviation over seeds, the seeds with a crossing, and for
    mass fractions the number fraction (``mix.convert``; its spread: half the converted
    mean +- sd interval). Rate thresholds come in laboratory units (``units``, :mod:`.units`)
    with the reduced value beside them; rigidity rows follow the experimental ones."""
    labels = {
        "slump_partial_from": "shape partly kept from (H/H0 above the heap at the repose angle)",
        "slump_kept_from": f"shape kept from (H/H0 >= {KEEP:g})",
        "heap_angle": "heap angle of the collapsed samples [deg]",
        "compress_stands_from": f"stands under compression from (E rises by {MODULUS_LEVEL:g} "
                                "of its range)",
        "E_jump": "Young's modulus jump between",
        "one_piece_compress_from": f"one piece to strain {e['max_strain']:g} in compression "
                                   "from",
        "one_piece_shear_from": f"one piece to strain {e['max_strain']:g} in shear from",
    }
    rows = []

    def frac_row(key, label, t, paper, kind="experiment"):
        m, s = t["mean"], t["std"]
        num = float(mix.convert(m, "mass", "number")) if math.isfinite(m) else math.nan
        if math.isfinite(m) and math.isfinite(s):
            lo = float(mix.convert(max(m - s, 0.0), "mass", "number"))
            hi = float(mix.convert(min(m + s, 1.0), "mass", "number"))
            nsd = 0.5 * (hi - lo)
        else:
            nsd = math.nan
        rows.append({"kind": kind, "threshold": key, "label": label, "unit": "mass fraction",
                     "paper": paper_text(paper), "gelgrain_mean": m, "gelgrain_std": s,
                     "n_seeds": t["n_seeds"], "n_runs": t["n_runs"], "number_mean": num,
                     "number_std": nsd, "per_seed": t["per_seed"]})

    for key, label in labels.items():
        if key not in exp:
            continue
        if key == "heap_angle":
            t = exp[key]
            rows.append({"kind": "experiment", "threshold": key, "label": label,
                         "unit": "degrees", "paper": paper_text(PAPER_LAB["heap_angle_deg"]),
                         "gelgrain_mean": t["mean"], "gelgrain_std": t["std"],
                         "n_seeds": t["n_seeds"], "n_runs": t["n_runs"],
                         "number_mean": math.nan, "number_std": math.nan,
                         "per_seed": t["per_seed"]})
            continue
        frac_row(key, label, exp[key], PAPER_LAB.get(key))
    fin = [f for f in fits if f["tau"] != "inf"]
    for f in fin:
        for nm in ("E1", "E2"):
            rows.append({"kind": "rate", "threshold": f"rise_{nm}",
                         "label": f"{nm} rise across v_t (E_hi / E_lo, tau = {f['tau']})",
                         "unit": "ratio", "paper": f"~{PAPER_LAB[f'rise_{nm}']:g}",
                         "gelgrain_mean": f[f"rise_{nm}"], "gelgrain_std": f[f"rise_{nm}_err"],
                         "n_seeds": e["rate_seeds"], "n_runs": 1, "number_mean": math.nan,
                         "number_std": math.nan, "per_seed": {}})
        rows.append({"kind": "rate", "threshold": "v_t",
                     "label": f"transition speed v_t (tau = {f['tau']}) [mm/s]", "unit": "mm/s",
                     "paper": f"~{PAPER_LAB['v_t_mm_s']:g}",
                     "gelgrain_mean": f["v_t"] * units["speed_mm_s"],
                     "gelgrain_std": f["v_t_err"] * units["speed_mm_s"],
                     "n_seeds": e["rate_seeds"], "n_runs": 1, "number_mean": math.nan,
                     "number_std": math.nan, "per_seed": {},
                     "reduced": f["v_t"]})
        rows.append({"kind": "rate", "threshold": "tau_fit",
                     "label": f"tau_fit = <d>/v_t (tau put in: {f['tau']} = "
                              f"{units['time_s'] * f['tau_in']:g} s) [s]", "unit": "s",
                     "paper": f"~{PAPER_LAB['tau_s']:g}",
                     "gelgrain_mean": f["tau_fit"] * units["time_s"],
                     "gelgrain_std": f["tau_fit_err"] * units["time_s"],
                     "n_seeds": e["rate_seeds"], "n_runs": 1, "number_mean": math.nan,
                     "number_std": math.nan, "per_seed": {}, "reduced": f["tau_fit"]})
    for col, _, label in CRITERIA:
        if col in rig:
            frac_row(col, label, rig[col], None, kind="rigidity")
    return rows


def paper_text(p) -> str:
    """A paper value as text: ``lo-hi`` for an interval, ``<= hi`` open below."""
    if p is None:
        return ""
    if isinstance(p, tuple):
        lo, hi = p
        if lo is None:
            return f"<= {hi:g}"
        return f"{lo:g}-{hi:g}"
    return f"{p:g}"
