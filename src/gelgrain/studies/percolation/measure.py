"""The per-draw measurement of the percolation study: Newman-Ziff observables of every sample,
the rigidity rows of the rigidity subset, and the unit of work :func:`run_config` (a pure
function of ``(config_index, params, seed)`` returning plain row dicts, so a sweep layer can
map it over workers)."""

from __future__ import annotations

import math

import numpy as np

from ..._validate import check_int
from ...analysis.percolation import NewmanZiff
from ...mixture import FRACTIONS, Mixture, coated_mask, replacement_order
from ...neighbors import pairs
from ...packing import Packing
from ..rigidity import rigidity_rows
from .packings import drawn_packing, get_packing, replacement_seed
from .params import StudyParams, study_mixture


def _sample_rows(packing: Packing, order, config_index: int, replacement: int,
                 params: StudyParams, grid, mix: Mixture, pr) -> list[dict]:
    """Rows of one draw: Newman-Ziff observables at each grid alpha (basis ``params.fraction``,
    converted to the number fraction that sets the coated count) for every r_c."""
    legacy = params.legacy
    grid = list(grid)
    x = [float(v) for v in np.atleast_1d(mix.convert(np.asarray(grid, float), params.fraction,
                                                     "number"))]
    extra = [{} for _ in grid]
    if not legacy:
        for s, xv in enumerate(x):
            mask = coated_mask(packing.n, xv, order=order)
            real = mix.realised(packing.diameters, mask)
            extra[s] = {"fraction": params.fraction, **{f"alpha_{k}": real[k] for k in FRACTIONS}}
            if params.pebble:
                from ...analysis.rigidity import PebbleGame
                from ...mixture import coat

                mixed = coat(packing, xv, order=order)
                for kind in params.pebble:
                    try:
                        g = PebbleGame(kind, params.rcs[0]).compute(mixed)
                        extra[s][f"beta_p_{kind}"] = float(g.beta_r)
                    except IndexError:  # PebbleGame fails when its largest cluster has no
                        # internal bond (seen in the frictional game); the sample is left out
                        # of the pebble means (NaN in samples.csv)
                        extra[s][f"beta_p_{kind}"] = float("nan")
    rows = []
    for rc in params.rcs:
        nz = NewmanZiff(rc, params.threshold, x).compute(packing, order=order, neighbors=pr)
        cols = (nz.n_coated, nz.beta_c, nz.z_cluster, nz.dimension_c, nz.wrap_c,
                nz.num_clusters, nz.beta_r, nz.dimension_r, nz.wrap_r, nz.num_rigid,
                nz.num_rigid_clusters)
        for s, a in enumerate(grid):
            (k, bc, z, dc, wc, ncl, br, dr, wr, nrig, nrc) = (c[s] for c in cols)
            row = {"rc": rc, "config": int(config_index), "replacement": replacement,
                   "alpha": a, "n": packing.n, "n_coated": int(k),
                   "beta_c": float(bc), "z_cluster": float(z), "dimension_c": int(dc),
                   "wrap_c": bool(wc), "num_clusters": int(ncl), "beta_r": float(br),
                   "dimension_r": int(dr), "wrap_r": bool(wr), "num_rigid": int(nrig),
                   "num_rigid_clusters": int(nrc)}
            row.update(extra[s])
            if rc != params.rcs[0]:
                row.update({f"beta_p_{kind}": float("nan") for kind in params.pebble})
            rows.append(row)
    return rows


def analyze_packing(packing: Packing, config_index: int, params, seed: int,
                    progress=None) -> list[dict]:
    """Rows (one per r_c, draw and alpha) of the Newman-Ziff observables of one packing
    (replacement after packing); ``progress(text)`` hears of each rigidity sample."""
    params = StudyParams.from_dict(params)
    mix = study_mixture(params)
    pr = pairs(packing, factor=max(params.rcs))
    rows = []
    rig_alphas = params.rigidity_grid()
    for r in range(params.n_replacements):
        order = replacement_order(packing.n, replacement_seed(seed, config_index, r))
        rows.extend(_sample_rows(packing, order, config_index, r, params, params.alphas, mix,
                                 pr))
        if rig_alphas and r < params.rigidity_draws and \
                config_index < params.rigidity_config_count():
            rows.extend(rigidity_rows(packing, order, config_index, r, rig_alphas, params, mix,
                                      progress))
    return rows


def run_drawn_config(config_index: int, params, seed: int, progress=None,
                     keep_alphas=()) -> tuple[list[dict], dict]:
    """All samples of one configuration with species drawn before packing.

    Returns:
        (rows, kept) where kept maps (replacement, alpha) -> (packing, order) for the alphas
        in ``keep_alphas`` (snapshots).
    """
    params = StudyParams.from_dict(params)
    mix = study_mixture(params)
    rows, kept = [], {}
    for r in range(params.n_replacements):
        for a in params.alphas:
            p, order, _ = drawn_packing(config_index, r, a, params, seed)
            pr = pairs(p, factor=max(params.rcs))
            rows.extend(_sample_rows(p, order, config_index, r, params, [a], mix, pr))
            if (r < params.rigidity_draws and config_index < params.rigidity_config_count()
                    and any(math.isclose(a, v) for v in params.rigidity_grid())):
                rows.extend(rigidity_rows(p, order, config_index, r, [a], params, mix))
            if any(math.isclose(a, k) for k in keep_alphas):
                kept[(r, a)] = (p, order)
            if progress is not None:
                progress()
    return rows, kept


def run_config(config_index: int, params, seed: int, packing_dir=None) -> list[dict]:
    """One task of the study: get (or make) packing ``config_index`` and analyse it.

    Args:
        config_index (int): configuration number, >= 0.
        params (StudyParams | dict): study parameters.
        seed (int): root seed of the study.
        packing_dir: directory for reusing/writing packings (None: always generate, write none).

    Returns:
        list of row dicts: the percolation samples (keys of
        :data:`gelgrain.studies.percolation.tables.SAMPLE_COLUMNS`) and, when
        ``params.rigidity``, the rigidity samples (tagged ``"table": "rigidity"``, keys of
        :data:`gelgrain.studies.rigidity.SAMPLE_COLUMNS`;
        :func:`gelgrain.studies.rigidity.split_rows` separates them).
    """
    config_index = check_int(config_index, "config_index", low=0)
    params = StudyParams.from_dict(params)
    if params.drawn:
        return run_drawn_config(config_index, params, seed)[0]
    p, _ = get_packing(config_index, params, seed, packing_dir)
    return analyze_packing(p, config_index, params, seed)


def sweep_task(task, params, packing_dir=None) -> list[dict]:
    """Adapter for :func:`gelgrain.sweep.run` (``call="task"``): configuration
    ``task.params["config"]`` of the study, seeded by the study's root seed (the sweep seed), so
    the rows are those of the in-process run whatever the worker count."""
    return run_config(task.params["config"], params, task.sweep_seed, packing_dir)
