"""The tasks of ``gelgrain experiment`` and their grid: slump, compression, shear and the rate
test at every (mass fraction, seed), the rigidity measures of the same bulk packings, all in
one resumable sweep store (``OUT/store/experiment``).

A task is one test of one sample (:func:`gelgrain.studies.mechanical_tests.tasks.run_task`)
plus what the experiment adds to its row:

* slump: the heap angle of the final pile (:func:`heap_angle`);
* the compressions at the slowest speed without a bond lifetime, and the shear tests: the
  coated bonds lost and the largest coated cluster before and after (from the trajectory's
  first and last snapshots), and the creep while the plates are then held still
  (``hold_time``: :func:`gelgrain.mechanics.hold.hold` inside the test);
* rigidity: connectivity (beta_c), the >= 6 proxy and the central and frictional pebble games
  on the bulk packing the samples of that (alpha, seed) are carved from.

Every (size, seed) has its folder ``OUT/runs/n<size>_seed<seed>`` (trajectories and the bulk
packing cache of :mod:`gelgrain.studies.mechanical_tests.tasks`). A task's grid point carries a
digest of every option that changes its result, so a changed option recomputes exactly the
tasks it touches, and a re-run skips the finished ones.
"""

from __future__ import annotations

import math
import time
from functools import partial
from pathlib import Path

import numpy as np

from ... import sweep
from ..mechanical_tests import tasks as mt
from ..submit import digest, run_tasks

__all__ = ["KINDS", "base_options", "coated_bonds", "experiment_task", "heap_angle",
           "points", "run_dir", "run_experiment_tasks", "task_options", "well_range"]

KINDS = ("slump", "compress", "shear", "rigidity")
#: the shear test's failure level on largest coated cluster / initial
#: (:func:`gelgrain.mechanics.shear.shear`'s default), used for the compressions too
ONE_PIECE = 0.5


def run_dir(out, size: int, seed: int) -> Path:
    """Folder of the trajectories and bulk packings of one (size, seed)."""
    return Path(out) / "runs" / f"n{int(size)}_seed{int(seed)}"


def base_options(cfg: dict, out) -> dict:
    """The JSON options every task starts from (the checked configuration and the output
    folder)."""
    from ...mixture import get_mixture

    e = cfg["experiment"]
    mix = get_mixture(e["mixture"])
    return {"cfg": cfg, "out": str(Path(out).resolve()), "mixture": mix.to_dict(),
            "mixture_name": mix.name}


def task_options(base: dict, kind: str, size: int, seed: int) -> dict:
    """The options dict of :func:`run_task` for one task (``test`` is ``compress`` for the
    rigidity tasks: they use the same bulk packings)."""
    e = base["cfg"]["experiment"]
    o = {"test": "compress" if kind == "rigidity" else kind, "command": "experiment",
         "n": int(size), "shape": e["shape"], "seed": int(seed), "bulk": None,
         "params": {**base["cfg"]["model"], "tau": None, "seed": int(seed)},
         "mixture": base["mixture"], "mixture_name": base["mixture_name"],
         "fraction": "mass", "out": str(run_dir(base["out"], size, seed)),
         "checkpoint_every": None, "trajectories": True}
    if kind == "slump":
        o.update(duration=float(e["slump_duration"]), records=40)
    elif kind == "compress":
        o.update(max_strain=float(e["max_strain"]), age_before_loading=False)
    elif kind == "shear":
        o.update(max_strain=float(e["max_strain"]), rate=float(e["shear_rate"]))
    return o


def _study(base, kind, size, seed, hold: bool) -> str:
    o = {k: v for k, v in task_options(base, kind, size, seed).items() if k != "out"}
    if hold:
        o["hold_time"] = base["cfg"]["experiment"]["hold_time"]
    if kind == "rigidity":
        o["rigidity"] = "beta_c>=0.5 proxy>=6 central frictional"
    return digest(o, 12)


def points(base: dict) -> list[dict]:
    """Every task of the experiment, in the order they run (slump first, so the bulk
    packings they make serve the other tests)."""
    e = base["cfg"]["experiment"]
    vmin = e["speeds"][0]
    sizes = [e["n"], *[s for s in e["sizes"] if s != e["n"]]]
    pts = []

    def add(kind, alpha, size, seed, v=None, tau=None, hold=False):
        pts.append({"kind": kind, "alpha": float(alpha), "size": int(size),
                    "run_seed": int(seed), "v": v, "tau": tau, "hold": bool(hold),
                    "study": _study(base, kind, size, seed, hold)})

    for kind in ("slump", "compress"):
        for size in sizes:
            for s in e["seeds"]:
                for a in e["alphas"]:
                    if kind == "slump":
                        add("slump", a, size, s)
                    else:
                        add("compress", a, size, s, vmin, None, hold=size == e["n"])
    for s in e["seeds"]:
        for a in e["alphas"]:
            add("shear", a, e["n"], s, hold=True)
    for s in e["seeds"][:e["rate_seeds"]]:
        for tau in (None, float(e["bond_tau"])):
            for v in e["speeds"]:
                for a in e["rate_alphas"]:
                    if tau is None and v == vmin and any(math.isclose(a, b)
                                                         for b in e["alphas"]):
                        continue  # the compression of figure 2 is this point
                    add("compress", a, e["n"], s, float(v), tau)
    if e["rigidity"]:
        for s in e["seeds"]:
            for a in e["alphas"]:
                add("rigidity", a, e["n"], s)
    return pts


def grid(base: dict) -> sweep.Grid:
    """The sweep grid of :func:`points` (task seeds unused: every task's seed is its
    ``run_seed``)."""
    params = {"kind": sweep.choice(*KINDS), "alpha": sweep.real(0.0, 1.0),
              "size": sweep.integer(1), "run_seed": sweep.integer(0), "v": sweep.anything,
              "tau": sweep.anything, "hold": sweep.choice(True, False),
              "study": sweep.anything}
    return sweep.Grid(points(base), parameters=params, seed=0)


# ----------------------------------------------------------------------------- measures
def well_range(params) -> float:
    """Bond range r_c of the model (a coated pair within r_c (d_i + d_j)/2 is bonded); the
    analyses' default contact factor when the model has none."""
    from ...analysis.clusters import DEFAULT_RC

    return float(getattr(params, "rc", DEFAULT_RC))


def coated_bonds(packing, rc: float) -> np.ndarray:
    """(M, 2) coated pairs i < j within r_c (d_i + d_j)/2 of a snapshot."""
    from ...neighbors import pairs

    pr = pairs(packing, factor=rc)
    c = np.asarray(packing.coated, bool)
    sel = c[pr.i] & c[pr.j] & (pr.distances < rc * pr.contact_distances)
    i, j = pr.i[sel], pr.j[sel]
    return np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1).astype(np.int64)


def _bonds_and_cluster(first, last, rc) -> dict:
    from ...mechanics.shear import largest_cluster

    b0, b1 = coated_bonds(first, rc), coated_bonds(last, rc)
    c = np.asarray(first.coated, bool)
    l0, l1 = largest_cluster(first.n, b0, c), largest_cluster(last.n, b1, c)
    k0, k1 = set(map(tuple, b0.tolist())), set(map(tuple, b1.tolist()))
    lost = 1.0 - len(k0 & k1) / len(k0) if k0 else math.nan
    return {"bonds_initial": len(k0), "bonds_final": len(k1), "bonds_lost": lost,
            "largest_initial": l0, "largest_final": l1,
            "one_piece": bool(l0 > 0 and l1 >= ONE_PIECE * l0)}


def heap_angle(packing) -> tuple[float, float, str]:
    """Angle of the pile of a slumped cylinder [degrees]: the grains' tops against their
    signed distance from the axis (sign of x), fitted on both flanks by
    :func:`gelgrain.analysis.heap.fit_ridge`. Returns (angle, error, message); NaN with the
    fit's reason when the pile is too small to fit."""
    from ...analysis.heap import fit_ridge

    x = packing.unwrapped_positions
    d = packing.diameters
    c = x[:, :2] - np.mean(x[:, :2], axis=0)
    r = np.sqrt(np.sum(c * c, axis=1))
    xs = np.where(c[:, 0] >= 0, r, -r)
    pts = np.c_[xs, np.zeros_like(xs), x[:, 2]]
    try:
        fit = fit_ridge(pts, d, floor=0.0)
    except ValueError as exc:
        return math.nan, math.nan, str(exc)
    return float(fit.angle_deg), float(fit.angle_err_deg), ""


def _gsd(o, test, alpha, v=None, tau=None) -> Path:
    return Path(o["out"]) / f"{test}_{mt.task_key(test, alpha, v, tau)}.gsd"


def _deformation(o, p, row) -> dict:
    """Bonds lost and the largest coated cluster (first and last snapshots of the loading),
    and the creep of the hold that followed it (in ``row`` from the test)."""
    from ...io.gsd import read_packing
    from ...mechanics import MechanicsParams

    prm = MechanicsParams(**{**o["params"], "tau": None})
    test = p["kind"]
    path = _gsd(o, test, p["alpha"], p["v"], None)
    first, last = read_packing(path, 0), read_packing(path, -1)
    out = {}
    if test == "compress":
        out.update(_bonds_and_cluster(first, last, well_range(prm)))
        out["strain_final"] = row["bulge_strain"][-1] if row["bulge_strain"] else math.nan
        load_speed = float(p["v"])
    else:
        # the fastest grains of a shear move at the plate's top: rate x height
        height = float(np.max(first.unwrapped_positions[:, 2] + 0.5 * first.diameters))
        load_speed = float(o["rate"]) * height
        out["one_piece"] = bool(row["largest_initial"] > 0 and not row["failed"])
    out["load_speed"] = load_speed
    out["creep_over_load"] = row["hold_creep_speed"] / load_speed
    return out


def rigidity_row(o: dict, alpha: float) -> dict:
    """Connectivity, proxy and pebble-game measures of the bulk packing of ``alpha``."""
    from ...analysis.clusters import Clusters
    from ...analysis.proxy import DEFAULT_THRESHOLD, RigidClusters
    from ...analysis.rigidity import PebbleGame
    from ...mechanics import MechanicsParams
    from ...mixture import get_mixture
    from ...neighbors import pairs

    mix = get_mixture(o["mixture"])
    bulk, _ = mt.bulk_packing(o, alpha, mix)
    rc = well_range(MechanicsParams(**o["params"]))
    mask = np.asarray(bulk.coated, bool)
    row = {**mt.alpha_columns(alpha, "mass", mix, bulk), "n": int(bulk.n), "rc": rc,
           "threshold": DEFAULT_THRESHOLD}
    if not mask.any():
        row.update(beta_c=0.0, beta_proxy=0.0, beta_central=0.0, beta_frictional=0.0)
        return row
    pr = pairs(bulk, factor=rc)
    row["beta_c"] = float(Clusters(rc).compute(bulk, mask, pr).beta_c)
    row["beta_proxy"] = float(RigidClusters(rc, DEFAULT_THRESHOLD).compute(bulk, mask,
                                                                           pr).beta_r)
    for kind in ("central", "frictional"):
        try:
            row[f"beta_{kind}"] = float(PebbleGame(kind, rc).compute(bulk).beta_r)
        except IndexError:  # no bond in the largest cluster (a few coated grains)
            row[f"beta_{kind}"] = 0.0
    return row


def experiment_task(task, base: dict) -> dict:
    """One task of the grid (``call="task"`` of :func:`gelgrain.sweep.run`)."""
    t0, c0 = time.perf_counter(), time.process_time()
    p = task.params
    kind = p["kind"]
    o = task_options(base, kind, p["size"], p["run_seed"])
    Path(o["out"]).mkdir(parents=True, exist_ok=True)
    if kind == "rigidity":
        row = rigidity_row(o, p["alpha"])
    else:
        if p["hold"]:
            o["hold_time"] = float(base["cfg"]["experiment"]["hold_time"])
        if kind == "compress":
            o["trajectories"] = bool(p["hold"])
            row = mt.run_task(o, p["alpha"], p["v"], p["tau"])
        else:
            row = mt.run_task(o, p["alpha"])
    if kind == "slump":
        from ...io.gsd import read_packing

        ang, err, msg = heap_angle(read_packing(_gsd(o, "slump", p["alpha"]), -1))
        row.update(heap_angle_deg=ang, heap_angle_err_deg=err, heap_fit=msg)
    if p["hold"]:
        row.update(_deformation(o, p, row))
    row["wall_s"] = time.perf_counter() - t0
    # the CPU time of this process: what the task costs on one core, whatever the load
    row["cpu_s"] = time.process_time() - c0
    import json

    return json.loads(json.dumps(row))


def run_experiment_tasks(base: dict, *, workers=0, scheduler=None, progress=False,
                         force=False) -> list[dict]:
    """Run every task not yet in the store and return all rows (the point's values first;
    ``wall_s``, ``cpu_s``: the task's wall and CPU time)."""
    g = grid(base)
    store = Path(base["out"]) / "store" / "experiment"
    res = run_tasks(partial(experiment_task, base=base), g, store, workers=workers,
                    scheduler=scheduler, progress=progress, force=force,
                    table_name="experiment_tasks", what="experiment task")
    rows = []
    for t, r in zip(g.tasks, res.rows, strict=True):
        rows.append({**t.params, **{k: v for k, v in r.items()
                                    if k not in t.params and k not in ("task_id", "seed")}})
    return rows
