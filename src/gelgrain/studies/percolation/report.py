"""``report.md`` of the percolation study: parameters, the paper against this run, the
sensitivity to r_c, the primary table, the mixture's thresholds and the figures."""

from __future__ import annotations

from ..._version import __version__
from ...mixture import Mixture
from ..paper_values import PAPER
from ..report import fmt, value_at, write_markdown
from ..thresholds import BETA_C_LEVEL, BETA_R_LEVEL, crossing
from .params import DEFAULT_N, StudyParams
from .tables import rc_tag, table_columns


def mixture_sections(params: StudyParams, mix: Mixture, meta: dict) -> list[str]:
    """Report lines outside the legacy study: the mixture, the fraction basis, and the
    thresholds in mass fraction beside the paper's experimental ones and the equal-size
    model's."""
    L = ["## Mixture and fraction\n", mix.describe(), ""]
    how = ("species drawn before packing (one packing per alpha, configuration and draw; the "
           "coated count is round(x N) with x the number fraction of the target alpha)"
           if params.drawn else "coated grains replace grains of a packed configuration")
    L.append(f"alpha is the coated **{params.fraction} fraction** (column `alpha`; the column "
             "`fraction` says which). Placement: " + how + ". `alpha_number_mean`, "
             "`alpha_volume_mean`, `alpha_mass_mean`: mean realised fractions of the samples "
             "(number: coated count / N; volume: sum d^3; mass: sum rho d^3). The 'paper vs "
             "this run' table below reads its alpha in this basis too.\n")
    th = meta["thresholds"]
    eq = meta.get("equal_model", {}).get("thresholds", {})
    L.append("## Thresholds in coated mass fraction\n")
    L.append(f"Connectivity jump: alpha where beta_c crosses {BETA_C_LEVEL}; rigid onsets: "
             f"where beta_r (proxy, >= {params.threshold} coated contacts) or the pebble game's "
             f"largest rigid cluster / N_c crosses {BETA_R_LEVEL}; linear interpolation on the "
             f"alpha grid, r_c = {params.rcs[0]}. Equal-size model: the paper's simulation "
             "(one Gaussian, equal densities, so its number fraction is its mass fraction), "
             "same N, configurations, draws and seed (`equal_model.csv`).\n")
    L.append(f"| threshold | this mixture ({mix.name}), mass fraction | same, number fraction "
             "| equal-size model | paper experiment (mass fraction) |")
    L.append("|---|---|---|---|---|")
    paper = {"connectivity": "shape kept from 0.3-0.5",
             "rigid_proxy": "Young's modulus jump between 0.5 and 0.6"}
    for key in th:
        e = eq.get(key, {}).get("number") if eq else None
        L.append(f"| {key} | {fmt(th[key]['mass'])} | {fmt(th[key]['number'])} | "
                 f"{fmt(e) if eq else 'n/a'} | "
                 f"{paper.get(key, paper['rigid_proxy'] if key.startswith('pebble') else '')} |")
    L.append("")
    return L



def _packings_sentence(params: StudyParams, meta: dict) -> str:
    """What made the packings: the paper's protocol of this run, or the files given."""
    if meta.get("packings_given"):
        files = meta.get("packing_files", [])
        protocols = sorted(set(meta.get("packing_protocols", [])))
        return (f"Packings: the {len(files)} given file(s) " + ", ".join(f"`{f}`" for f in files)
                + f" (made by: {', '.join(protocols) or 'unknown'}), not by this run's "
                "protocol; their phi and Z are below.")
    return ("Packings: the paper's protocol ("
            + (f"diameters of the mixture {params.mixture!r}, see below"
               if params.mixture != "equal" else
               f"Gaussian diameters, polydispersity {params.polydispersity}")
            + f", overpacked at phi = {params.phi0}, shrunk until E < {params.energy_tol}).")


def write_report(path, tables, params: StudyParams, seed: int, meta: dict, snapshots) -> None:
    """``report.md``: parameters, the primary table, paper comparison, sensitivity, figures."""
    rc0 = params.rcs[0]
    t0 = tables[rc0]
    L = []
    L.append("# Percolation of coated grains: figures 4 and 5 of Fujio et al.\n")
    L.append(f"gelgrain {__version__}; command `{meta.get('command', 'gelgrain reproduce')}`; "
             f"seed {seed}; wall time {meta['wall_time_s']:.1f} s "
             f"(packings {meta['packing_time_s']:.1f} s, {meta['packings_reused']} of "
             f"{params.n_configs} reused from disk).\n")
    L.append(f"N = {params.n} grains per packing (the default N = {DEFAULT_N} is chosen so "
             "that the whole study runs in minutes on 2 cores; the paper does not state its N), "
             f"{params.n_configs} packings x {params.n_replacements} replacement draws = "
             f"{params.n_configs * params.n_replacements} samples per alpha (the paper: 3 "
             "configurations x 5 replacements). " + _packings_sentence(params, meta)
             + " Contacts: "
             f"r < r_c (d_i + d_j)/2, primary r_c = {rc0}; rigid grain: >= {params.threshold} "
             "coated contacts. Error bars and ± are sample standard deviations (ddof = 1). "
             "Every alpha of one draw comes from one Newman-Ziff pass (nested coated sets).\n")
    phis = meta.get("packing_phi", [])
    if phis:
        L.append("Packings: phi = " + ", ".join(f"{x:.4f}" for x in phis) + "; mean contact "
                 "number (overlaps) Z = " + ", ".join(f"{x:.3f}" for x in meta["packing_z"])
                 + ".\n")
    L.extend(meta.get("extra_sections", []))
    L.append("## Paper vs this run\n")
    L.append(f"| quantity | paper | this run (r_c = {rc0:.2f}) |")
    L.append("|---|---|---|")
    L.append(f"| beta_c at alpha 0.2 | small (scattered clusters) | "
             f"{fmt(value_at(t0, 0.2, 'beta_c'))} |")
    L.append(f"| beta_c at alpha 0.3 | jump (one percolating cluster) | "
             f"{fmt(value_at(t0, 0.3, 'beta_c'))} |")
    L.append(f"| beta_c at alpha 0.4 | near 1 | {fmt(value_at(t0, 0.4, 'beta_c'))} |")
    L.append(f"| alpha where beta_c crosses 0.5 | ~0.3 | "
             f"{fmt(crossing([r['alpha'] for r in t0], [r['beta_c_mean'] for r in t0], 0.5))} |")
    L.append(f"| Z of the largest cluster at 0.3 | {PAPER['z_cluster_at_0.3']} | "
             f"{fmt(value_at(t0, 0.3, 'z_cluster'))} |")
    L.append(f"| beta_r at alpha 0.5 | ~0 | {fmt(value_at(t0, 0.5, 'beta_r'))} |")
    L.append(f"| beta_r at alpha 0.6 | ~0.3 | {fmt(value_at(t0, 0.6, 'beta_r'))} |")
    L.append("")
    if len(params.rcs) > 1:
        L.append("## Sensitivity to r_c\n")
        L.append("| r_c | beta_c(0.3) | alpha at beta_c = 0.5 | Z(0.3) | beta_r(0.5) | "
                 "beta_r(0.6) | alpha at beta_r = 0.15 |")
        L.append("|---|---|---|---|---|---|---|")
        for rc in params.rcs:
            t = tables[rc]
            a = [r["alpha"] for r in t]
            L.append(f"| {rc:.2f} | {fmt(value_at(t, 0.3, 'beta_c'))} | "
                     f"{fmt(crossing(a, [r['beta_c_mean'] for r in t], 0.5))} | "
                     f"{fmt(value_at(t, 0.3, 'z_cluster'))} | "
                     f"{fmt(value_at(t, 0.5, 'beta_r'))} | "
                     f"{fmt(value_at(t, 0.6, 'beta_r'))} | "
                     f"{fmt(crossing(a, [r['beta_r_mean'] for r in t], 0.15))} |")
        L.append("")
        L.append("Tables per r_c: " + ", ".join(f"`percolation_rc{rc_tag(rc)}.csv`"
                                                for rc in params.rcs) + ".\n")
    cols = table_columns(params)
    L.append(f"## percolation.csv (r_c = {rc0})\n")
    L.append("| " + " | ".join(cols) + " |")
    L.append("|" + "---|" * len(cols))
    for r in t0:
        L.append("| " + " | ".join(
            f"{r[c]:.4g}" if isinstance(r[c], float) else str(r[c]) for c in cols) + " |")
    L.append("")
    L.append("wrap_c_fraction / wrap_r_fraction: fraction of samples whose largest (rigid) "
             "cluster wraps around the periodic box (exact, from union-find image offsets).\n")
    L.append("## Figures\n")
    L.append("![beta_c](beta_c.png)\n")
    L.append("![beta_r](beta_r.png)\n")
    if params.pebble:
        L.append("![beta_p](beta_p.png)\n")
    for s in snapshots:
        for f in s["figures"]:
            L.append(f"![{f}]({f})")
        L.append(f"alpha = {s['alpha']:.2f} (configuration 0, draw 0): beta_c = "
                 f"{s['beta_c']:.3f}, Z = {s['z_cluster']:.3f}, wrap rank {s['dimension_c']}; "
                 f"beta_r = {s['beta_r']:.3f}, wrap rank {s['dimension_r']}; "
                 f"snapshot `{s['gsd']}` (per-particle coated, cluster_id, rigid, "
                 "rigid_cluster_id for OVITO).\n")
    write_markdown(path, L)
