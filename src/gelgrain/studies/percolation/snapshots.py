"""GSD snapshots and 3D views of the percolation study at the figure alphas."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..._version import __version__
from ...analysis.clusters import Clusters
from ...analysis.proxy import RigidClusters
from ...io.gsd import write_packing
from ...mixture import coated_mask, replacement_order
from ...neighbors import pairs
from ...packing import Packing
from .packings import replacement_seed
from .params import StudyParams, study_mixture

VIEW_ALPHAS_CLUSTERS = (0.2, 0.3)


VIEW_ALPHAS_RIGID = (0.5, 0.6)


def write_snapshots(packing: Packing, params, seed: int, out, config_index: int = 0,
                    replacement: int = 0, cases=None) -> list[dict]:
    """GSD snapshots and 3D views at the figure alphas for the primary r_c.

    ``cases``: optional list of (alpha, packing, order) to show instead (species drawn before
    packing: one packing per alpha); alpha is in the basis ``params.fraction``.

    Files: ``snapshot_alpha{a}.gsd`` (per-particle ``coated``, ``cluster_id``, ``rigid`` and
    ``rigid_cluster_id`` in ``log/particles``), ``clusters_alpha{a}.png`` for alpha in 0.2, 0.3
    and ``rigid_alpha{a}.png`` for 0.5, 0.6.
    """
    from ... import plot
    from ...mixture import coat

    params = StudyParams.from_dict(params)
    out = Path(out)
    rc = params.rcs[0]
    mix = study_mixture(params)
    if cases is None:
        order = replacement_order(packing.n, replacement_seed(seed, config_index, replacement))
        cases = [(a, packing, order)
                 for a in sorted(set(VIEW_ALPHAS_CLUSTERS) | set(VIEW_ALPHAS_RIGID))]
    xlab = "alpha" if params.legacy else f"alpha_{params.fraction}"
    info = []
    for a, packing, order in cases:
        pr = pairs(packing, factor=rc)
        x = mix.convert(a, params.fraction, "number")
        mixed = coat(packing, x, order=order)
        mixed.metadata["mixture"]["seed"] = {"study_seed": int(seed), "config": config_index,
                                             "replacement": replacement}
        mask = coated_mask(packing.n, x, order=order)
        cl = Clusters(rc).compute(mixed, mask, pr)
        rg = RigidClusters(rc, params.threshold).compute(mixed, mask, pr)
        mixed.metadata["analysis"] = {"rc": rc, "threshold": params.threshold,
                                      "beta_c": cl.beta_c, "z_cluster": cl.z_largest,
                                      "beta_r": rg.beta_r, "gelgrain_version": __version__}
        tag = f"{a:.2f}"
        write_packing(out / f"snapshot_alpha{tag}.gsd", mixed,
                      extra={"coated": mask.astype(np.uint8),
                             "cluster_id": cl.cluster_idx.astype(np.int32),
                             "rigid": rg.rigid.astype(np.uint8),
                             "rigid_cluster_id": rg.cluster_idx.astype(np.int32)})
        figs = []
        if any(math.isclose(a, v) for v in VIEW_ALPHAS_CLUSTERS):
            ax = plot.clusters_3d(mixed, cl.cluster_idx, title=(
                f"coated clusters, {xlab} = {a:.2f}, beta_c = {cl.beta_c:.2f} (N = {packing.n})"))
            name = f"clusters_alpha{tag}.png"
            plot.save(ax, out / name)
            figs.append(name)
        if any(math.isclose(a, v) for v in VIEW_ALPHAS_RIGID):
            ax = plot.clusters_3d(mixed, rg.cluster_idx, cmap="plasma", title=(
                f"rigid clusters, {xlab} = {a:.2f}, beta_r = {rg.beta_r:.2f} (N = {packing.n})"))
            name = f"rigid_alpha{tag}.png"
            plot.save(ax, out / name)
            figs.append(name)
        info.append({"alpha": a, "beta_c": cl.beta_c, "z_cluster": cl.z_largest,
                     "dimension_c": cl.largest_dimension, "beta_r": rg.beta_r,
                     "dimension_r": rg.largest_dimension, "num_rigid": rg.num_rigid,
                     "gsd": f"snapshot_alpha{tag}.gsd", "figures": figs})
    return info
