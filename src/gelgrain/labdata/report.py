"""Write the results of :func:`gelgrain.labdata.analysis.analyze` to a folder.

Files (all written atomically): ``moduli.csv`` (one row per recording), ``summary.csv`` (per
alpha and v), ``speeds.csv`` (E1, E2 per v), ``lab.json`` (parameters, gelgrain version, units
of every column, the v_t fit), the figures ``fig2b_stress_strain.png``,
``fig2c_modulus_alpha.png``, ``fig2d_moduli_speed.png`` and ``report.md``.

Units: v [mm/s], E and stresses [Pa], strains [dimensionless], v_t [mm/s], tau [s]. Blank CSV
cells mean "undefined" (not fitted, a single trial for a std).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from .._version import __version__
from ..io.atomic import atomic_write
from ..io.tables import write_csv
from . import plots

__all__ = ["MODULI_COLUMNS", "SPEEDS_COLUMNS", "SUMMARY_COLUMNS", "write_outputs"]

MODULI_COLUMNS = ["file", "alpha", "alpha_kind", "alpha_mass", "alpha_number", "v", "trial",
                  "geometry", "E", "E_err", "E_se", "E_window", "eps_start", "eps_end",
                  "n_points", "contact_index", "baseline_N", "noise_Pa", "flags"]
SUMMARY_COLUMNS = ["alpha", "alpha_mass", "alpha_number", "v", "n_files", "n_fitted",
                   "n_collapsed", "E_mean", "E_std", "E_min", "E_max", "E_sem", "E_fit_err"]
SPEEDS_COLUMNS = ["v", "E1", "E1_err", "E1_min", "E1_max", "E1_n_alpha", "E2", "E2_err",
                  "E2_min", "E2_max", "E2_n_alpha"]
#: cells of the tables: 6 significant digits, empty where a value is missing or not finite
CELLS = {"float_format": ".6g", "nonfinite": ""}
UNITS = {"v": "mm/s", "E": "Pa", "E_err": "Pa", "E_se": "Pa", "E_window": "Pa",
         "E_mean": "Pa", "E_std": "Pa", "E_min": "Pa", "E_max": "Pa", "E_sem": "Pa",
         "E_fit_err": "Pa", "E1": "Pa", "E2": "Pa", "baseline_N": "N", "noise_Pa": "Pa",
         "eps_start": "1", "eps_end": "1", "alpha": "1", "v_t": "mm/s", "tau": "s"}


def moduli_rows(result) -> list:
    """One dict per recording with the :data:`MODULI_COLUMNS`."""
    rows = []
    for fr in result.files:
        e, fit, c = fr.entry, fr.fit, fr.curve
        row = {"file": e.file, "alpha": e.alpha, "alpha_kind": e.alpha_kind,
               "alpha_mass": e.alpha_mass, "alpha_number": e.alpha_number, "v": e.v,
               "trial": e.trial, "geometry": e.geometry.describe(),
               "flags": ";".join(fr.flags)}
        if c is not None:
            row.update(contact_index=c.contact_index, baseline_N=c.baseline, noise_Pa=c.noise)
        if fit is not None:
            row.update(E=fit.E, E_err=fit.E_err, E_se=fit.E_se, E_window=fit.E_window,
                       eps_start=fit.strain_start, eps_end=fit.strain_end,
                       n_points=fit.n_points)
        rows.append(row)
    return rows


def _fmt(x, unit="", scale=1.0, digits=3):
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{x * scale:.{digits}g}{(' ' + unit) if unit else ''}"


def write_outputs(result, out_dir, *, folder=None, command=None, figures: bool = True) -> dict:
    """Write every output file of a laboratory analysis.

    Args:
        result (LabResult): from :func:`gelgrain.labdata.analysis.analyze`.
        out_dir: output folder (created).
        folder: data folder (recorded).
        command (str or None): command line (recorded).
        figures (bool): also draw the PNG figures.

    Returns:
        dict: name -> path of every file written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"moduli": out / "moduli.csv", "summary": out / "summary.csv",
             "speeds": out / "speeds.csv", "json": out / "lab.json", "report": out / "report.md"}
    write_csv(paths["moduli"], moduli_rows(result), MODULI_COLUMNS, **CELLS)
    write_csv(paths["summary"], result.summary, SUMMARY_COLUMNS, **CELLS)
    write_csv(paths["speeds"], result.branches, SPEEDS_COLUMNS, **CELLS)
    tr = result.transition
    p = result.params
    if figures:
        figs = {"fig2b": out / "fig2b_stress_strain.png",
                "fig2c": out / "fig2c_modulus_alpha.png",
                "fig2d": out / "fig2d_moduli_speed.png"}
        axes = {"fig2b": plots.plot_stress_strain(result.files, basis=p.alpha_basis),
                "fig2c": plots.plot_modulus_vs_alpha(result.summary, branches=result.branches,
                                                     e1_range=p.e1_range, e2_range=p.e2_range),
                "fig2d": plots.plot_moduli_vs_speed(result.branches, tr)}
        for name, ax in axes.items():
            with atomic_write(figs[name]) as tmp:
                ax.figure.savefig(tmp, dpi=150, format="png")
        paths.update(figs)
    m = result.manifest
    meta = {
        "gelgrain_version": __version__,
        "command": command,
        "data_folder": None if folder is None else str(folder),
        "manifest": None if m.path is None else str(m.path),
        "params": {k: (list(v) if isinstance(v, tuple) else v)
                   for k, v in dataclasses.asdict(p).items()},
        "densities_g_cm3": {"coated": m.density_coated, "uncoated": m.density_uncoated},
        "grain_volumes": {"coated": m.volume_coated, "uncoated": m.volume_uncoated},
        "units": UNITS,
        "n_files": len(result.files),
        "n_fitted": sum(fr.fit is not None for fr in result.files),
        "transition": {k: (list(v) if isinstance(v, tuple) else v)
                       for k, v in dataclasses.asdict(tr).items()},
        "files": {k: str(v) for k, v in paths.items()},
    }
    with atomic_write(paths["json"]) as tmp:
        tmp.write_text(json.dumps(meta, indent=2, default=float,
                                  allow_nan=True).replace("NaN", "null"))

    n_col = sum(1 for fr in result.files if fr.curve is not None and fr.curve.collapsed)
    n_bad = [fr for fr in result.files if fr.fit is None and not (fr.curve is not None
                                                                  and fr.curve.collapsed)]
    lines = [
        "# Laboratory compression tests: Young's moduli",
        "",
        f"gelgrain {__version__}; data `{folder}`; manifest `{m.path}`.",
        "",
        f"- recordings: {len(result.files)}, fitted: {meta['n_fitted']}, collapsed before "
        f"loading (force never above {p.resolution_N:g} N): {n_col}, not fitted otherwise: "
        f"{len(n_bad)}",
        f"- E from the longest linear window after the contact point (linearity test p = "
        f"{p.p_value:g}); E_err = standard error of the slope (+) window sensitivity",
        f"- per (alpha, v): mean over trials, error bars min/max; E1 = mean over alpha in "
        f"[{p.e1_range[0]:g}, {p.e1_range[1]:g}], E2 over [{p.e2_range[0]:g}, "
        f"{p.e2_range[1]:g}] ({p.alpha_basis} fraction)",
        "",
        "## E1 and E2 against v",
        "",
        "| v [mm/s] | E1 [kPa] | E2 [kPa] | E2/E1 |",
        "|---:|---:|---:|---:|",
    ]
    for r in result.branches:
        ratio = r["E2"] / r["E1"] if math.isfinite(r["E1"]) and r["E1"] else math.nan
        lines.append(f"| {r['v']:g} | {_fmt(r['E1'], '', 1e-3, 4)} ± "
                     f"{_fmt(r['E1_err'], '', 1e-3, 2)} | {_fmt(r['E2'], '', 1e-3, 4)} ± "
                     f"{_fmt(r['E2_err'], '', 1e-3, 2)} | {_fmt(ratio)} |")
    lines += ["", "## Transition speed", ""]
    if tr.ok:
        lines.append(f"- v_t = {_fmt(tr.v_t, 'mm/s')} ± {_fmt(tr.v_t_err, '', 1, 2)} "
                     f"(log10 v_t = {tr.log10_v_t:.3f} ± {_fmt(tr.log10_v_t_err, '', 1, 2)}), "
                     f"width {_fmt(tr.width)} decades; between the measured speeds "
                     f"{_fmt(tr.bracket[0])} and {_fmt(tr.bracket[1])} mm/s")
        for nm, (lo, hi, _, _) in tr.branches.items():
            lines.append(f"- {nm}: {_fmt(lo, 'kPa', 1e-3)} -> {_fmt(hi, 'kPa', 1e-3)} "
                         f"(x{_fmt(hi / lo if lo else math.nan)})")
        if tr.tau is not None:
            lines.append(f"- tau = <d>/v_t = {_fmt(tr.tau, 's')} ± {_fmt(tr.tau_err, '', 1, 2)}")
        if tr.message:
            lines.append(f"- note: {tr.message}")
    else:
        lines.append(f"- not fitted: {tr.message}")
    if n_bad:
        lines += ["", "## Recordings not fitted", ""]
        lines += [f"- `{fr.entry.file}`: {'; '.join(fr.flags)}" for fr in n_bad]
    if figures:
        lines += ["", "## Figures", "", "![stress-strain](fig2b_stress_strain.png)",
                  "![E vs alpha](fig2c_modulus_alpha.png)",
                  "![E1, E2 vs v](fig2d_moduli_speed.png)"]
    lines += ["", "Tables: `moduli.csv`, `summary.csv`, `speeds.csv`; parameters and units: "
              "`lab.json`.", ""]
    with atomic_write(paths["report"]) as tmp:
        tmp.write_text("\n".join(lines))
    return paths
