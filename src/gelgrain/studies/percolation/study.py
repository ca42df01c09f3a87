"""The percolation study of Fujio et al. (figures 4 and 5): ``gelgrain reproduce``.

For each of ``n_configs`` packings made by :func:`gelgrain.protocols.paper_protocol` and each of
``n_replacements`` independent replacement draws, coated grains are added in the draw's random
order and the connectivity and rigid-proxy observables are recorded at every alpha of the grid
by one Newman-Ziff pass (:class:`gelgrain.analysis.percolation.NewmanZiff`), for each contact
factor r_c of the sweep. The result is aggregated per alpha into the paper's mean +- standard
deviation over the ``n_configs * n_replacements`` samples.

The unit of work is :func:`gelgrain.studies.percolation.measure.run_config`; :func:`reproduce`
is the driver: it runs the configurations in process or as tasks of :mod:`gelgrain.sweep`, then
writes the CSV tables, figures, GSD snapshots and ``report.md``.
"""

from __future__ import annotations

import json
import time
from functools import partial
from pathlib import Path

from ... import sweep
from ..._validate import check_int
from ..._version import __version__
from ...io.atomic import atomic_write
from ...io.gsd import read_packing
from ...io.tables import write_csv
from .. import rigidity as rs
from ..submit import digest, run_tasks
from ..thresholds import BETA_R_LEVEL
from .figures import order_parameter_figure, pebble_figure
from .measure import analyze_packing, run_drawn_config, sweep_task
from .packings import get_packing, packing_path, packing_seed
from .params import StudyParams, study_mixture
from .report import mixture_sections, write_report
from .snapshots import VIEW_ALPHAS_CLUSTERS, VIEW_ALPHAS_RIGID, write_snapshots
from .tables import aggregate_study, rc_tag, sample_columns, table_columns, thresholds

#: format of the float cells of the study's CSV tables
FLOAT_FORMAT = ".6g"


def _run_configs_on_sweep(params, seed: int, out: Path, packdir: Path, scheduler, workers,
                          progress: bool) -> tuple[list[dict], int]:
    """Run the per-configuration tasks through the sweep layer (Dask or serial) into the
    resumable store ``out/store``; returns the sample rows in configuration order and the
    number of configurations already finished in the store."""
    # the study's parameters are part of every task's identity (a store made with other
    # parameters, e.g. another N or rigidity subset, is never read as this study's); seeds come
    # from the configuration and the root seed only (run_config), so they do not change
    grid = sweep.Grid({"config": list(range(params.n_configs)),
                       "study": [digest(params.to_dict(), 16)]},
                      parameters={"config": sweep.integer(0), "study": sweep.anything},
                      seed=seed, seed_keys=("config",))
    res = run_tasks(partial(sweep_task, params=params.to_dict(), packing_dir=str(packdir)), grid,
                    out / "store", workers=workers, scheduler=scheduler, progress=progress,
                    what="configuration task")
    return [dict(r) for r in res.rows], res.n_skipped


def _rigidity_outputs(rig_rows, params: StudyParams, out: Path, meta: dict) -> list[str]:
    """Write ``rigidity.csv``, ``rigidity_samples.csv`` and ``rigidity.png``; record the
    thresholds in ``meta["rigidity"]``; return the report section."""
    from ... import plot

    table = rs.aggregate_rigidity(rig_rows, params)
    write_csv(out / "rigidity.csv", table, rs.TABLE_COLUMNS, float_format=FLOAT_FORMAT)
    write_csv(out / "rigidity_samples.csv", rig_rows, rs.SAMPLE_COLUMNS,
              float_format=FLOAT_FORMAT)
    th = rs.rigidity_thresholds(table)
    meta["rigidity_time_s"] = float(sum(r["time_s"] for r in rig_rows))
    meta["rigidity"] = {"thresholds": th, "table": table, "level": BETA_R_LEVEL,
                        "modulus_level": rs.MODULUS_LEVEL, "n_samples": len(rig_rows),
                        "time_s": meta["rigidity_time_s"]}
    plot.save(rs.rigidity_figure(table, th, params)[0], out / "rigidity.png")
    return rs.report_lines(table, th, params, meta)


def _figures(tables: dict, params: StudyParams, out: Path) -> None:
    """``beta_c.png``, ``beta_r.png`` and, with pebble games, ``beta_p.png``."""
    from ... import plot

    for key in ("beta_c", "beta_r"):
        plot.save(order_parameter_figure(tables, params, key), out / f"{key}.png")
    if params.pebble:
        plot.save(pebble_figure(tables, params), out / "beta_p.png")


def reproduce(params=None, seed: int = 1, out="results", progress: bool = True,
              packing_files=None, command: str | None = None, scheduler: str | None = None,
              workers: int | None = None) -> dict:
    """Run the whole study and write every output under ``out``.

    Args:
        params (StudyParams | dict): study parameters (default :class:`StudyParams()`).
        seed (int): root seed.
        out: output directory.
        progress (bool): tqdm progress bars on stderr.
        packing_files: optional list of GSD packings to analyse instead of generating
            ``n_configs`` packings (then n_configs = len(packing_files)).
        command (str): the command line, recorded in the outputs.
        scheduler (str): run the configurations as tasks of :func:`gelgrain.sweep.run` on this
            Dask scheduler (``tcp://host:8786`` or a scheduler file); results go to the
            resumable store ``out/store`` (a re-run skips finished configurations).
        workers (int): run them through the sweep layer on a LocalCluster of this many worker
            processes (0: serially in this process, still through the store).

    Returns:
        dict: the metadata written to ``percolation.json`` plus ``tables`` (per r_c).
    """
    from tqdm.auto import tqdm

    t_start = time.perf_counter()
    params = StudyParams() if params is None else StudyParams.from_dict(params)
    seed = check_int(seed, "seed", low=0)
    if workers is not None:
        workers = check_int(workers, "workers", low=0)
    out = Path(out)
    packdir = out / "packings"
    given = []
    if packing_files:
        packing_files = [Path(f) for f in packing_files]
        for f in packing_files:
            if f.suffix.lower() != ".gsd":
                raise ValueError(f"packing file {str(f)!r}: expected a GSD file (.gsd)")
        given = [read_packing(f) for f in packing_files]
        for f, g in zip(packing_files, given, strict=True):
            extra = [t for t in g.types if t not in ("uncoated", "coated")]
            if extra:
                raise ValueError(
                    f"packing file {str(f)!r}: types {list(g.types)}; the study coats grains "
                    "itself and reads a packing of 'uncoated' (and 'coated') grains only: map "
                    f"the types {extra} to those first (e.g. Packing.replace(typeid=..., "
                    "types=('uncoated', 'coated')))")
            if g.n != given[0].n:
                raise ValueError(f"packing file {str(f)!r}: {g.n} grains, but "
                                 f"{str(packing_files[0])!r} has {given[0].n}; the study needs "
                                 "one N")
        params = StudyParams.from_dict({**params.to_dict(), "n_configs": len(given),
                                        "n": given[0].n})
    if given and params.drawn:
        raise ValueError(f"--packings: mixture {params.mixture!r} draws species before packing "
                         "(one packing per alpha); given packings cannot be used with it")
    out.mkdir(parents=True, exist_ok=True)  # the inputs are read: nothing is left on an error
    mix = study_mixture(params)
    rows: list[dict] = []
    packings = []
    kept: dict = {}
    reused = 0
    t_pack = 0.0
    if params.drawn:
        total = params.n_configs * params.n_replacements * len(params.alphas)
        bar = tqdm(total=total, desc="packings (species drawn before packing)", unit="packing",
                   disable=not progress)
        t0 = time.perf_counter()
        for c in range(params.n_configs):
            r_c, k_c = run_drawn_config(c, params, seed, progress=lambda: bar.update(1),
                                        keep_alphas=(VIEW_ALPHAS_CLUSTERS + VIEW_ALPHAS_RIGID)
                                        if c == 0 else ())
            rows.extend(r_c)
            kept.update(k_c)
        bar.close()
        t_pack = time.perf_counter() - t0
        packings = [kept[k][0] for k in sorted(kept)]
    elif (scheduler is not None or workers is not None) and not given:
        t0 = time.perf_counter()
        rows, reused = _run_configs_on_sweep(params, seed, out, packdir, scheduler, workers,
                                             progress)
        t_pack = time.perf_counter() - t0
        packings = [get_packing(0, params, seed, packdir)[0]]
    else:
        bar = tqdm(range(params.n_configs), desc="packings", unit="config",
                   disable=not progress)
        for c in bar:
            t0 = time.perf_counter()
            if given:
                p = given[c]
                was_reused = True
            else:
                bar.set_postfix_str(f"N = {params.n}")
                p, was_reused = get_packing(c, params, seed, packdir)
            reused += int(was_reused)
            t_pack += time.perf_counter() - t0
            packings.append(p)
            bar.set_postfix_str("clusters")
            rows.extend(analyze_packing(p, c, params, seed, progress=bar.set_postfix_str))
    rows, rig_rows = rs.split_rows(rows)
    tables = {rc: aggregate_study(rows, rc, params) for rc in params.rcs}
    cols = table_columns(params)
    write_csv(out / "percolation.csv", tables[params.rcs[0]], cols, float_format=FLOAT_FORMAT)
    if len(params.rcs) > 1:
        for rc in params.rcs:
            write_csv(out / f"percolation_rc{rc_tag(rc)}.csv", tables[rc], cols,
                      float_format=FLOAT_FORMAT)
    write_csv(out / "samples.csv", rows, sample_columns(params), float_format=FLOAT_FORMAT)
    _figures(tables, params, out)
    if params.drawn:
        cases = [(a, *kept[(r, a)]) for (r, a) in sorted(kept) if r == 0]
        snaps = write_snapshots(None, params, seed, out, cases=cases) if cases else []
    else:
        snaps = write_snapshots(packings[0], params, seed, out)
    meta = {
        "gelgrain_version": __version__, "seed": seed, "parameters": params.to_dict(),
        "command": command or "gelgrain reproduce", "packings_reused": reused,
        "packing_files": [str(f) for f in packing_files] if packing_files else (
            [] if params.drawn else
            [str(packing_path(packdir, params, seed, c)) for c in range(params.n_configs)]),
        "packing_seeds": None if packing_files else [packing_seed(seed, c)
                                                     for c in range(params.n_configs)],
        "packings_given": bool(packing_files),
        "packing_protocols": [str(p.metadata.get("protocol", "unknown")) for p in packings],
        "packing_phi": [p.phi for p in packings],
        "packing_z": [float(p.metadata.get("z_mean", float("nan"))) for p in packings],
        "packing_time_s": t_pack, "snapshots": snaps,
    }
    if not params.legacy:
        meta["mixture"] = mix.to_dict()
        meta["fraction"] = params.fraction
        meta["placement"] = "draw" if params.drawn else "replace"
        meta["thresholds"] = thresholds(tables[params.rcs[0]], params, mix)
        if params.mixture != "equal":
            eq = StudyParams.from_dict({**params.to_dict(), "mixture": "equal",
                                        "fraction": "number", "placement": "replace",
                                        "rcs": [params.rcs[0]], "rigidity": False})
            eq_rows = []
            for c in tqdm(range(eq.n_configs), desc="equal-size model", unit="config",
                          disable=not progress):
                p, _ = get_packing(c, eq, seed, packdir)
                eq_rows.extend(analyze_packing(p, c, eq, seed))
            eq_table = aggregate_study(eq_rows, eq.rcs[0], eq)
            write_csv(out / "equal_model.csv", eq_table, table_columns(eq),
                      float_format=FLOAT_FORMAT)
            meta["equal_model"] = {"thresholds": thresholds(eq_table, eq), "table": eq_table}
        meta["extra_sections"] = mixture_sections(params, mix, meta)
    if rig_rows:
        meta["extra_sections"] = meta.get("extra_sections", []) + _rigidity_outputs(
            rig_rows, params, out, meta)
    meta["wall_time_s"] = time.perf_counter() - t_start
    write_report(out / "report.md", tables, params, seed, meta, snaps)
    meta["wall_time_s"] = time.perf_counter() - t_start
    with atomic_write(out / "percolation.json") as tmp:
        Path(tmp).write_text(json.dumps({**meta, "tables": {rc_tag(k): v for k, v in
                                                           tables.items()}}, indent=1))
    meta["tables"] = tables
    return meta
