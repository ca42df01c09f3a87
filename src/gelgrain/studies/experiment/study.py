"""``gelgrain experiment``: the paper's laboratory tests on its two-sand mixture, run, tabled,
drawn and reported (:func:`run_experiment`).

Files written under the output folder (every table and figure records the configuration, the
seeds and the gelgrain version; GSD frames carry them in their metadata):

* ``config.toml`` (the options, read back with ``--config``);
* ``slump.csv``, ``slump_curves.csv``, ``compress.csv``, ``compress_curves.csv``,
  ``e_alpha.csv`` (E(alpha) over seeds: the table ``gelgrain labdata --simulation`` reads),
  ``shear.csv``, ``shear_curves.csv``, ``rate.csv``, ``rate_branches.csv``, ``rate_fit.csv``,
  ``rigidity.csv``, ``thresholds.csv``, ``finite_size.csv`` (with sizes), ``timings.csv``;
* ``figure1_slump.png``, ``figure2_compression.png``, ``figure3_deformation.png``;
* ``slump_views.gsd`` (the samples of figure 1 at release and at the end) and the tests'
  trajectories under ``runs/n<size>_seed<seed>/``;
* ``report.md``; the resumable task store ``store/experiment``.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from ..._version import __version__
from ...io.tables import write_csv
from ..paper_values import PAPER_LAB
from . import figures as fg
from . import thresholds as th
from . import units as un
from .config import write_config
from .report import write_report
from .tasks import base_options, run_dir, run_experiment_tasks

__all__ = ["OUTPUTS", "run_experiment"]

#: the files every run writes (besides the store and the trajectories)
OUTPUTS = ("config.toml", "slump.csv", "slump_curves.csv", "compress.csv",
           "compress_curves.csv", "e_alpha.csv", "shear.csv", "shear_curves.csv", "rate.csv",
           "rate_branches.csv", "rate_fit.csv", "thresholds.csv", "timings.csv",
           "figure1_slump.png", "figure2_compression.png", "figure3_deformation.png",
           "slump_views.gsd", "report.md")

AKEY = "alpha_mass"


def _close(a, b) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def _summary(rows, drop=()):
    return [{k: v for k, v in r.items() if not isinstance(v, list) and k not in drop}
            for r in rows]


def _long(rows, cols, keep=("run_seed", "alpha", AKEY, "alpha_number")):
    out = []
    for r in rows:
        base = {k: r[k] for k in keep if k in r}
        for vals in zip(*(r[c] for c in cols), strict=True):
            out.append({**base, **dict(zip(cols, vals, strict=True))})
    return out


def _split(rows, e):
    n = e["n"]
    vmin = e["speeds"][0]
    seeds_rate = set(e["seeds"][:e["rate_seeds"]])
    out = {"slump": [], "compress": [], "shear": [], "rate": [], "rigidity": [], "sizes": {}}
    for r in rows:
        k = r["kind"]
        if r["size"] != n:
            out["sizes"].setdefault(r["size"], []).append(r)
            continue
        if k == "compress":
            if r["hold"]:
                out["compress"].append(r)
            if r["run_seed"] in seeds_rate and any(_close(r["alpha"], a)
                                                   for a in e["rate_alphas"]):
                out["rate"].append(r)
            if r["hold"] and not _close(r["v"], vmin):  # pragma: no cover - by construction
                raise RuntimeError("a held compression at another speed")
        else:
            out[k].append(r)
    return out


def _views(e, out, slump_rows):
    """(alpha, release, final, ratio, verdict) of the first seed at the view alphas, and the
    frames for ``slump_views.gsd``."""
    from ...io.gsd import read_packing
    from ..mechanical_tests.tasks import task_key

    seed = e["seeds"][0]
    views, frames = [], []
    for a in e["view_alphas"]:
        r = next(r for r in slump_rows if r["run_seed"] == seed and _close(r["alpha"], a))
        path = run_dir(out, e["n"], seed) / f"slump_{task_key('slump', r['alpha'])}.gsd"
        rel, fin = read_packing(path, 0), read_packing(path, -1)
        views.append((a, rel, fin, r["ratio"], r["verdict"]))
        for stage, p in (("released", rel), ("end", fin)):
            p.metadata.update({"experiment_view": {"alpha_mass": a, "stage": stage,
                                                   "seed": seed, "ratio": r["ratio"],
                                                   "verdict": r["verdict"]}})
            frames.append(p)
    return views, frames


def _timings(rows, e, workers):
    """Wall and CPU time per task kind and in total (CPU time: the cost on one core,
    whatever else the machine runs; NaN for tasks stored without it)."""
    kinds = {}
    for r in rows:
        k = r["kind"] if r["kind"] != "compress" else (
            "compress (held)" if r["hold"] else "compress (rate)")
        kinds.setdefault((k, r["size"]), []).append(r)

    def stats(rs):
        w = [float(r.get("wall_s", math.nan)) for r in rs]
        c = [float(r.get("cpu_s", math.nan)) for r in rs]
        return {"tasks": len(rs), "mean_s": sum(w) / len(w), "total_s": sum(w),
                "cpu_mean_s": sum(c) / len(c), "cpu_total_s": sum(c)}

    out = [{"kind": k, "size": size, **stats(rs)} for (k, size), rs in sorted(kinds.items())]
    out.append({"kind": "all", "size": e["n"], **stats(rows)})
    return out, out[-1]["total_s"]


def run_experiment(cfg: dict, out, *, workers=0, scheduler=None, progress: bool = False,
                   force: bool = False, command: str | None = None) -> dict:
    """Run every task of the configuration ``cfg`` (checked, :func:`config.resolve`) not yet
    in the store ``out/store/experiment``, then write the tables, figures and report.

    Args:
        cfg (dict): the checked configuration.
        out: the output folder.
        workers (int or None): 0: serially through the store; N: a Dask LocalCluster of N
            workers; None: the default LocalCluster.
        scheduler (str): an existing Dask cluster (address or scheduler file).
        progress (bool): progress bar over the tasks.
        force (bool): recompute the tasks already in the store.
        command (str): the command line, for the tables' headers.

    Returns:
        dict: the thresholds, the unit map, the checks, the timings and the file paths.
    """
    from ...io.gsd import write_trajectory
    from ...mixture import get_mixture

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    e = cfg["experiment"]
    cfg_path = out / "config.toml"
    write_config(cfg_path, cfg)
    base = base_options(cfg, out)
    rows = run_experiment_tasks(base, workers=workers, scheduler=scheduler, progress=progress,
                                force=force)
    mix = get_mixture(e["mixture"])
    parts = _split(rows, e)
    exp = th.experimental_thresholds(parts["slump"], parts["compress"], parts["shear"])
    rig = th.rigidity_thresholds(parts["rigidity"]) if parts["rigidity"] else {}
    rate_table, branches, fits = th.rate_fits(parts["rate"], AKEY)
    units = un.unit_map(mix, cfg["model"], cfg["lab"], e["bond_tau"])
    groups = un.groups(cfg["model"], units)
    standing = [r for r in parts["compress"] if not th.collapsed(r)]
    if standing:
        h0 = sum(r["H0"] for r in standing) / len(standing)
        p = sum(max(r["stress"]) for r in standing) / len(standing)
    else:
        h0, p = math.nan, math.nan
    inertia = un.inertial_number(e["speeds"][0], h0, p, units)
    inertia["I_tests"] = max((r["inertial_number"] for r in parts["compress"]
                              if math.isfinite(r.get("inertial_number", math.nan))),
                             default=math.nan)
    inf_rows = [r for r in rate_table if r["tau"] == "inf"]
    qs = un.quasi_static(branches.get("inf", []), inf_rows, AKEY)
    sizes = {}
    for size, rs in sorted(parts["sizes"].items()):
        sizes[size] = th.experimental_thresholds([r for r in rs if r["kind"] == "slump"],
                                                 [r for r in rs if r["kind"] == "compress"], [])
    if parts["sizes"]:
        sizes[e["n"]] = {k: v for k, v in exp.items() if not k.startswith("one_piece")}
    timings, total = _timings(rows, e, workers)

    hdr = {"command": command or "gelgrain experiment", "config": cfg, "seeds": e["seeds"],
           "n": e["n"], "mixture": mix.name, "fraction": "mass",
           "alpha_columns": "alpha = alpha_mass, the coated mass fraction asked for; "
                            "alpha_number: its number fraction (Mixture.convert); "
                            "realised_*: the fractions of the sample's grains"}
    meta = {"n": e["n"], "seeds": e["seeds"], "mixture": mix.name, "v_slow": e["speeds"][0],
            "max_strain": e["max_strain"], "hold_time": e["hold_time"],
            "still_ratio": e["still_ratio"]}
    curves_c = ("strain", "stress", "plate_force", "floor_force", "bulge_strain", "bulge")
    write_csv(out / "slump.csv", _summary(parts["slump"]), header=hdr)
    write_csv(out / "slump_curves.csv",
              _long(parts["slump"], ("time", "height", "com_height")), header=hdr)
    write_csv(out / "compress.csv", _summary(parts["compress"], ("tau",)), header=hdr)
    write_csv(out / "compress_curves.csv",
              _long(parts["compress"], ("strain", "stress", "plate_force", "floor_force")),
              header=hdr)
    e_alpha = th.e_alpha_table(parts["compress"], AKEY)
    br_e = {}
    if e_alpha:
        from ...mechanics.compress import branch_moduli

        b = branch_moduli([r["alpha"] for r in e_alpha], [r["E"] for r in e_alpha],
                          v=e["speeds"][0], E_err=[r["E_sem"] for r in e_alpha])
        br_e = {"E1": b["E1"], "E1_err": b["E1_err"], "E2": b["E2"], "E2_err": b["E2_err"]}
    write_csv(out / "e_alpha.csv", e_alpha,
              header={**hdr, "v": e["speeds"][0], **br_e,
                      "E": "mean over the seeds whose sample stands; E_err: their standard "
                           "deviation (the fit error with one seed)"})
    write_csv(out / "shear.csv", _summary(parts["shear"]), header=hdr)
    write_csv(out / "shear_curves.csv", _long(parts["shear"], ("strain", "largest", "bonds")),
              header=hdr)
    write_csv(out / "rate.csv", _summary(rate_table, curves_c), header=hdr)
    branch_rows = [{"tau": lab, **b} for lab, br in branches.items() for b in br]
    write_csv(out / "rate_branches.csv", branch_rows, header=hdr)
    write_csv(out / "rate_fit.csv", fits,
              header={**hdr, "tau_fit": "<d>/v_t in reduced units (<d> = 1)"})
    if parts["rigidity"]:
        write_csv(out / "rigidity.csv", _summary(parts["rigidity"]), header=hdr)
    trows = th.threshold_table(exp, rig, fits, units, mix, e)
    write_csv(out / "thresholds.csv", trows, header=hdr)
    if sizes:
        fs = [{"size": size, "threshold": k, "mean": v["mean"], "std": v["std"],
               "n_seeds": v["n_seeds"]} for size, d in sorted(sizes.items())
              for k, v in d.items()]
        write_csv(out / "finite_size.csv", fs, header=hdr)
    write_csv(out / "timings.csv", timings, header=hdr)

    views, frames = _views(e, out, parts["slump"])
    for f in frames:
        f.metadata.update({"experiment_config": cfg, "gelgrain_version": __version__})
    write_trajectory(out / "slump_views.gsd", frames)
    fmeta = {"config": cfg, "seeds": e["seeds"]}
    fg.save(fg.figure1(views, parts["slump"], exp, meta, PAPER_LAB), out / "figure1_slump.png",
            fmeta)
    seed0 = e["seeds"][0]
    sc = {r["alpha"]: r for r in parts["compress"] if r["run_seed"] == seed0}
    stress_curves = {a: sc[a] for a in sc if any(_close(a, b) for b in e["stress_alphas"])}
    fg.save(fg.figure2(stress_curves, e_alpha, branch_rows, fits, br_e, exp, meta),
            out / "figure2_compression.png", fmeta)
    fg.save(fg.figure3(sc, parts["compress"], parts["shear"], meta),
            out / "figure3_deformation.png", fmeta)
    result = {"thresholds": exp, "rigidity": rig, "fits": fits, "units": units,
              "groups": groups, "inertia": inertia, "quasi_static": qs, "sizes": sizes,
              "timings": timings, "task_time_s": total, "threshold_rows": trows,
              "e_alpha": e_alpha, "branches_E": br_e, "n_tasks": len(rows),
              "wall_time_s": time.perf_counter() - t0, "parts": parts}
    write_report(out / "report.md", cfg, result, mix, command=command, workers=workers)
    result["files"] = [str(out / f) for f in OUTPUTS]
    return result
