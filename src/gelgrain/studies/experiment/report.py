"""``report.md`` of ``gelgrain experiment``: the paper against gelgrain, threshold by
threshold, beside the rigidity criteria, and the physics that decides them (units,
dimensionless groups, quasi-static and finite-size checks). Every number is read from the
runs (:mod:`.study`)."""

from __future__ import annotations

import itertools
import math
import re
from collections import Counter

from ..._version import __version__
from ..paper_values import PAPER_LAB
from ..report import write_markdown
from . import thresholds as th

__all__ = ["write_report"]

#: the experimental thresholds that are mass fractions (compared with the rigidity criteria)
FRACTION_THRESHOLDS = ("slump_partial_from", "slump_kept_from", "compress_stands_from",
                       "E_jump", "one_piece_compress_from", "one_piece_shear_from")


def _g(v, p=3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.{p}g}"


def _pm(m, s, p=3) -> str:
    if m is None or not math.isfinite(m):
        return "n/a"
    if s is not None and math.isfinite(s) and abs(s) <= 1e-9 * max(abs(m), 1e-300):
        s = 0.0  # equal values over seeds, up to rounding
    return f"{m:.{p}g} ± {s:.{p - 1}g}" if s is not None and math.isfinite(s) else f"{m:.{p}g}"


def _spacing(alphas, x) -> float:
    """The grid spacing around ``x``."""
    a = sorted(alphas)
    gaps = [b - c for c, b in itertools.pairwise(a)]
    if not math.isfinite(x):
        return max(gaps)
    for lo, hi, gp in zip(a[:-1], a[1:], gaps, strict=True):
        if lo <= x <= hi:
            return gp
    return max(gaps)


def _inside(paper, m) -> str:
    if paper is None or not math.isfinite(m):
        return ""
    if isinstance(paper, tuple):
        lo, hi = paper
        ok = (lo is None or m >= lo - 1e-9) and (hi is None or m <= hi + 1e-9)
        return "yes" if ok else "no"
    return ""


def write_report(path, cfg, res, mix, command=None, workers=0) -> None:
    """Write the report (see the module docstring)."""
    e = cfg["experiment"]
    parts = res["parts"]
    L = ["# The experiment in the computer: the paper's laboratory tests on its two-sand "
         "mixture\n",
         f"gelgrain {__version__}; command: `{command or 'gelgrain experiment'}`; the options "
         "are in `config.toml` (read back with `--config`).\n",
         f"Samples: {e['shape']}s of about {e['n']} grains of the `{mix.name}` mixture "
         f"(species drawn before packing, one bulk packing per mass fraction and seed), "
         f"seeds {e['seeds']}, coated mass fractions {e['alphas']}. Slump over "
         f"{e['slump_duration']:g} gravity times; compression and shear to strain "
         f"{e['max_strain']:g}, compressions at the slowest plate speed v = "
         f"{e['speeds'][0]:g} without a bond lifetime; rate test at v = {e['speeds']} "
         f"with no lifetime and with tau = {e['bond_tau']:g} on mass fractions "
         f"{e['rate_alphas']} (first {e['rate_seeds']} seed(s)); the plates are held "
         f"still for {e['hold_time']:g} after the loading. {res['n_tasks']} tasks.\n"]
    # ------------------------------------------------------------------ thresholds
    L.append("## Thresholds: the paper against gelgrain\n")
    L.append("Each threshold is computed seed by seed from the runs on the mass-fraction grid "
             "(crossings of `gelgrain.studies.thresholds`, linear between grid points), then "
             "the mean ± standard deviation over the seeds that cross (n/a: one seed, or "
             "none). The number fraction is the mass fraction converted with the mixture's "
             "sizes and densities (`Mixture.convert`). Paper: Fujio et al., laboratory "
             "results (`gelgrain.studies.paper_values.PAPER_LAB`); an interval a-b means the "
             "threshold lies between the two measured fractions.\n")
    L.append("| threshold | paper | gelgrain | number fraction | inside the paper's "
             "interval | seeds crossing / runs |")
    L.append("|---|---|---|---|---|---|")
    for r in res["threshold_rows"]:
        if r["kind"] == "rigidity":
            continue
        paper = PAPER_LAB.get(r["threshold"]) if r["threshold"] != "heap_angle" else \
            PAPER_LAB["heap_angle_deg"]
        num = _pm(r["number_mean"], r["number_std"]) if r["unit"] == "mass fraction" else "-"
        L.append(f"| {r['label']} | {r['paper'] or 'n/a'} | "
                 f"{_pm(r['gelgrain_mean'], r['gelgrain_std'])} | {num} | "
                 f"{_inside(paper, r['gelgrain_mean'])} | {r['n_seeds']} / {r['n_runs']} |")
    L.append("")
    # ------------------------------------------------------------------ rigidity
    rig = res["rigidity"]
    L.append("## Rigidity criteria on the same packings\n")
    if rig:
        L.append("Measured inside the experiment on the bulk packings the samples are carved "
                 "from (one per mass fraction and seed, periodic, the model's bond range "
                 "r_c): connectivity clusters of coated grains, the paper's proxy (grains "
                 "with >= 6 coated contacts), the (3,6) central-force and the frictional "
                 "body-bar pebble games of the coated bond network; thresholds where beta "
                 "first crosses the level of `gelgrain reproduce`, in mass fraction (the "
                 "packings are made at these mass fractions; no conversion).\n")
        L.append("| criterion | mass fraction | number fraction | seeds crossing / runs |")
        L.append("|---|---|---|---|")
        for r in res["threshold_rows"]:
            if r["kind"] == "rigidity":
                L.append(f"| {r['label']} | {_pm(r['gelgrain_mean'], r['gelgrain_std'])} | "
                         f"{_pm(r['number_mean'], r['number_std'])} | {r['n_seeds']} / "
                         f"{r['n_runs']} |")
        L.append("")
        L.append("Which criterion each experimental threshold follows (the nearest criterion; "
                 "'follows' when the difference is within the combined spread over seeds, at "
                 "least half the local grid spacing):\n")
        labels = {r["threshold"]: r["label"] for r in res["threshold_rows"]}
        for k in FRACTION_THRESHOLDS:
            t = res["thresholds"].get(k)
            if t is None:
                continue
            sp = _spacing(e["alphas"], t["mean"])
            L.append("- " + th.criterion_sentence(k, labels.get(k, k), t, rig, sp))
        L.append("")
    else:
        L.append("Not measured (`rigidity = false`).\n")
    # ------------------------------------------------------------------ rate
    L.append("## Loading rate: E1, E2 and the bond lifetime\n")
    L.append("E1: mean modulus over mass fractions 0.4-0.5, E2 over 0.6-1.0 "
             "(`analysis.loading_rate.branch_moduli`); v_t from the sigmoid fit of E1 and E2 "
             "against log v (`fit_transition`), tau_fit = <d>/v_t (reduced units, <d> = 1).\n")
    L.append("| lifetime | v_t [<d>/t] | v_t inside the speeds | tau_fit | tau put in | "
             "tau_fit / tau | E1 rise | E2 rise | fit |")
    L.append("|---|---|---|---|---|---|---|---|---|")
    for f in res["fits"]:
        L.append(f"| {f['tau']} | {_pm(f['v_t'], f['v_t_err'])} | {f['v_t_in_range']} | "
                 f"{_pm(f['tau_fit'], f['tau_fit_err'])} | {_g(f['tau_in'])} | "
                 f"{_g(f['tau_fit_over_tau'])} | {_pm(f['rise_E1'], f['rise_E1_err'])} | "
                 f"{_pm(f['rise_E2'], f['rise_E2_err'])} | {f['message']} |")
    L.append("")
    b = res["branches_E"]
    if b:
        L.append(f"At the slowest speed over all seeds: E1 = {_pm(b['E1'], b['E1_err'])}, "
                 f"E2 = {_pm(b['E2'], b['E2_err'])} [k/<d>]; E2/E1 = "
                 f"{_g(b['E2'] / b['E1']) if b['E1'] else 'n/a'}.\n")
    # ------------------------------------------------------------------ deformation
    L.append("## Deformation to the final strain, and the hold\n")
    L.append(f"After the loading the plates are held still for {e['hold_time']:g} time units "
             f"({e['hold_time'] * res['units']['time_s']:.3g} s in the unit map below; the "
             f"paper's samples stand for {PAPER_LAB['stands_s']:g} s). A held sample stands "
             f"still when its creep speed (the grains' rms drift over the second half "
             f"of the hold, over its duration) is below {e['still_ratio']:g} of the "
             "loading speed. One piece: the largest coated cluster keeps at least half its "
             "grains.\n")
    L.append("| test | alpha | one piece (seeds) | bonds lost | creep / loading speed | "
             "stands still (seeds) |")
    L.append("|---|---|---|---|---|---|")
    for name, rows in (("compression", parts["compress"]), ("shear", parts["shear"])):
        for a in e["alphas"]:
            rs = [r for r in rows if math.isclose(r["alpha"], a)]
            if not rs:
                continue
            one = sum(bool(r.get("one_piece")) for r in rs)
            lost = [r["bonds_lost"] for r in rs if math.isfinite(r.get("bonds_lost", math.nan))]
            cr = [r["creep_over_load"] for r in rs
                  if math.isfinite(r.get("creep_over_load", math.nan))]
            still = sum(c < e["still_ratio"] for c in cr)
            L.append(f"| {name} | {a:g} | {one}/{len(rs)} | "
                     f"{_g(sum(lost) / len(lost)) if lost else 'n/a'} | "
                     f"{_g(sum(cr) / len(cr)) if cr else 'n/a'} | {still}/{len(rs)} |")
    L.append("")
    msgs = Counter(re.sub(r"\d[\d.e+-]*", "#", r["message"]).strip(" ;")
                   for r in parts["compress"] if r.get("message"))
    if msgs:
        L.append("Compression notes (from the test, count over runs): "
                 + "; ".join(f"{m} ({k})" for m, k in msgs.items())
                 + " (# stands for the numbers, which vary).\n")
    # ------------------------------------------------------------------ physics
    u = res["units"]
    L.append("## Physics\n")
    L.append("### Reduced-to-laboratory units\n")
    L.append("Length: the mean diameter <d> of the mixture at mass fraction "
             f"{u['alpha_ref_mass']:g} (number fraction {u['alpha_ref_number']:.3f}); force: "
             "a grain of diameter <d> weighs the model's reduced weight (G x the well's "
             "largest force); time: that grain falls with the reduced gravity "
             f"{u['reduced_gravity']:.3g} <d>/t^2, which is {u['gravity_m_s2']:g} m/s^2. "
             f"The bond lifetime put in, {e['bond_tau']:g}, is then {u['bond_tau_s']:.3g} s "
             "(the paper reads tau ~ 1 s off its v_t).\n")
    L.append("| quantity | reduced | laboratory |")
    L.append("|---|---|---|")
    L.append(f"| grain size <d> | 1 | {u['d_mm']:.4g} mm (uncoated {u['d_uncoated_mm']:.3g}, "
             f"coated {u['d_coated_mm']:.3g}) |")
    L.append(f"| grain density | - | {u['density_g_cm3']:.4g} g/cm^3 |")
    L.append(f"| gravity | G = {cfg['model']['gravity']:g} (weight {u['reduced_weight']:.3g}"
             f" k<d>) | {u['gravity_m_s2']:g} m/s^2, grain weight {u['grain_weight_N']:.3g} N |")
    L.append(f"| time unit sqrt(m/k) | 1 | {u['time_s']:.3g} s |")
    L.append(f"| force unit k<d> | 1 | {u['force_N']:.3g} N |")
    L.append(f"| stress unit k/<d> | 1 | {u['stress_Pa']:.3g} Pa |")
    L.append(f"| bond lifetime | {e['bond_tau']:g} | {u['bond_tau_s']:.3g} s |")
    v0 = e["speeds"][0]
    L.append(f"| plate speed (slowest) | {v0:g} | {v0 * u['speed_mm_s']:.3g} mm/s |")
    L.append(f"| plate speeds | {e['speeds'][0]:g}-{e['speeds'][-1]:g} | "
             f"{e['speeds'][0] * u['speed_mm_s']:.3g}-{e['speeds'][-1] * u['speed_mm_s']:.3g}"
             " mm/s |")
    if res["e_alpha"]:
        es = [r["E"] for r in res["e_alpha"] if math.isfinite(r["E"]) and r["E"] > 0]
        if es:
            L.append(f"| Young's modulus (positive ones, range over alpha) | "
                     f"{min(es):.3g}-{max(es):.3g} | "
                     f"{min(es) * u['stress_Pa']:.3g}-{max(es) * u['stress_Pa']:.3g} Pa |")
    L.append("")
    gr = res["groups"]
    inert = res["inertia"]
    L.append("### Dimensionless groups\n")
    L.append(f"- cohesion over weight (largest attractive pair force / weight of a grain): "
             f"{_g(gr['cohesion_over_weight'])}")
    L.append(f"- contact stiffness over weight (k <d> / m g): {_g(gr['stiffness_over_weight'])}")
    ok = inert["I_tests"] < 1e-3
    L.append(f"- inertial number of the loading at the slowest speed, (v/H0) <d> sqrt(rho/P): "
             f"{_g(inert['I_tests'])} at most over the compressions with P their weight per "
             f"area at mid-height "
             f"({'< 1e-3: quasi-static' if ok else '>= 1e-3: NOT quasi-static'}); "
             f"{_g(inert['I_model'])} with P the mean peak stress {_g(inert['stress_Pa'])} Pa "
             f"(in laboratory units {_g(inert['I_lab'])}, the same number)")
    qs = res["quasi_static"]
    if qs["changes"]:
        ok = qs["max_change"] < 0.1
        L.append(f"- quasi-static check (permanent bonds): E changes by at most "
                 f"{100 * qs['max_change']:.1f}% between v = {qs['v_lo']:g} and "
                 f"{qs['v_hi']:g} ({'< 10%: passes' if ok else '>= 10%: FAILS'}; per "
                 "quantity: " + ", ".join(f"{k} {100 * v:.1f}%"
                                          for k, v in qs["changes"].items()) + ")")
    else:
        L.append("- quasi-static check: n/a (no moduli at two speeds without a lifetime)")
    L.append("")
    L.append("### Finite size\n")
    if res["sizes"]:
        keys = sorted({k for d in res["sizes"].values() for k in d})
        L.append("| size | " + " | ".join(keys) + " |")
        L.append("|---|" + "---|" * len(keys))
        for size, d in sorted(res["sizes"].items()):
            L.append(f"| {size} | " + " | ".join(_pm(d[k]["mean"], d[k]["std"])
                                                 if k in d else "n/a" for k in keys) + " |")
        L.append("")
    else:
        L.append("Not run (`sizes = []`, the default: each extra size repeats the slump and "
                 "compression grids). Give `--sizes N1,N2` for the thresholds at three "
                 "sizes.\n")
    # ------------------------------------------------------------------ timing
    L.append("## Run time\n")
    L.append("| tasks | size | count | wall, mean [s] | wall, total [s] | CPU, mean [s] | "
             "CPU, total [s] |")
    L.append("|---|---|---|---|---|---|---|")
    for r in res["timings"]:
        L.append(f"| {r['kind']} | {r['size']} | {r['tasks']} | {r['mean_s']:.3g} | "
                 f"{r['total_s']:.4g} | {r['cpu_mean_s']:.3g} | {r['cpu_total_s']:.4g} |")
    L.append("")
    cpu = res["timings"][-1]["cpu_total_s"]
    L.append(f"Sums over the tasks as recorded when each ran: wall {res['task_time_s']:.4g} s, "
             f"CPU {cpu:.4g} s (the CPU time is the cost on one core whatever else the "
             f"machine ran; the samples are small enough to run on one thread each). On 2 "
             f"free cores with 2 workers the tasks take about {cpu / 2:.4g} s, plus numba's "
             f"first compilation (1-3 minutes, once per machine). This call: "
             f"{res['wall_time_s']:.4g} s (`--workers {workers}`).\n")
    L.append("## Files\n")
    L.append("config.toml, slump.csv, slump_curves.csv, compress.csv, compress_curves.csv, "
             "e_alpha.csv (the E(alpha) table for `gelgrain labdata --simulation`), "
             "shear.csv, shear_curves.csv, rate.csv, rate_branches.csv, rate_fit.csv, "
             "rigidity.csv, thresholds.csv, finite_size.csv (with sizes), timings.csv, "
             "figure1_slump.png, figure2_compression.png, figure3_deformation.png, "
             "slump_views.gsd, runs/n<size>_seed<seed>/*.gsd (trajectories, bulk packings), "
             "store/experiment (the resumable task store).\n")
    write_markdown(path, L)
