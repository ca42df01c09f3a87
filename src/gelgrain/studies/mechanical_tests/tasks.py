"""The simulated laboratory tests as units of work: mixtures, fractions, tasks, sweeps.

One *task* is one test of one sample: a slump or a shear test at one coated fraction alpha, or
a compression at one (alpha, speed v, bond lifetime tau). Its inputs are a JSON-able options
dict (``opts``, made by the CLI: sample size and shape, seed, model parameters, the mixture and
the fraction basis of alpha, the output folder) plus the task's grid point; its output is one
row (plain JSON values; curves as list columns) and a GSD trajectory written under
``opts["out"]``. :func:`run_points` runs a list of points either in process or as tasks of
:func:`gelgrain.sweep.run` (Dask LocalCluster, an existing scheduler, or serially through the
resumable store ``OUT/store``); both give the same rows, since a task depends on its
arguments only (the seed is the study's seed, as in ``gelgrain reproduce``).

Fractions (``--fraction number|volume|mass``): alpha is read in the given basis and converted
to the coated *number* fraction with :meth:`gelgrain.mixture.Mixture.convert` (the only place
conversions live); a sample of N grains then has round(x N) coated grains. Mixtures
(``--mixture equal|experiment|FILE.toml``, as for ``gelgrain reproduce``):

* equal size distributions (``equal``, the paper's simulation, or a TOML mixture with one
  distribution): one bulk packing is carved once and coated by replacement (nested draws);
  number, volume and mass fractions coincide for ``equal``; with unequal densities only the
  mass fraction differs;
* unequal sizes (``experiment``): species are drawn before packing, one bulk packing per alpha
  (:meth:`Mixture.draw` then :func:`gelgrain.protocols.paper_protocol` with those diameters),
  then carved; the carved sample's realised fractions are reported beside the targets.

Bulk packings are cached as GSD files under ``OUT/bulk`` (written atomically), so the tasks of
a sweep (and a re-run) share them. A cached bulk is keyed by everything that made it (the
protocol's parameters, its current defaults included, the seed, and for species drawn before
packing the mixture, fraction and alpha): the file name carries a digest of that recipe and the
file's metadata is checked against it before reuse (:mod:`gelgrain.studies.packing_cache`).
``opts["protocol"]`` (optional) holds keyword arguments of the bulk's paper protocol
(:data:`PROTOCOL_KEYS`).
"""

from __future__ import annotations

import json
import math
from functools import partial
from pathlib import Path

import numpy as np

from ... import sweep
from ..._validate import check_int, check_real
from ...io.gsd import write_trajectory
from ..packing_cache import cached, protocol_parameters
from ..submit import digest, run_tasks

__all__ = ["PROTOCOL_KEYS", "TESTS", "alpha_columns", "alpha_key", "bulk_packing",
           "coated_sample", "run_points", "run_task", "study_digest", "sweep_task", "task_key"]

TESTS = ("slump", "compress", "shear")
#: keyword arguments of :func:`gelgrain.protocols.paper_protocol` that ``opts["protocol"]``
#: may set for the bulk packings
PROTOCOL_KEYS = ("polydispersity", "phi0", "energy_tol")


def alpha_key(fraction: str) -> str:
    """Name of the alpha column in the requested basis, e.g. ``"alpha_mass"``."""
    return f"alpha_{fraction}"


def _mixture(opts):
    from ...mixture import get_mixture

    return get_mixture(opts["mixture"])


def alpha_columns(alpha: float, fraction: str, mixture, packing) -> dict:
    """Table columns describing the coated fraction of a sample.

    Returns:
        dict with ``alpha_<fraction>`` (the requested alpha), ``alpha_number`` (its number
        fraction from :meth:`Mixture.convert`), ``n_coated`` and the realised fractions of the
        sample's grains ``realised_number`` and ``realised_<fraction>``.
    """
    x = float(mixture.convert(alpha, fraction, "number"))
    coated = np.asarray(packing.coated, bool)
    real = mixture.realised(packing.diameters, coated)
    out = {alpha_key(fraction): float(alpha), "alpha_number": x,
           "n_coated": int(coated.sum()), "realised_number": real["number"]}
    out[f"realised_{fraction}"] = real[fraction]
    return out


def _bulk_n(opts) -> int:
    return math.ceil(1.3 * int(opts["n"]))


def _room(opts) -> float:
    return 3.0 if opts["test"] == "slump" else 1.5


def _protocol_kwargs(opts) -> dict:
    kw = dict(opts.get("protocol") or {})
    bad = sorted(set(kw) - set(PROTOCOL_KEYS))
    if bad:
        raise ValueError(f"protocol: unknown key(s) {bad}; expected some of {PROTOCOL_KEYS}")
    return kw


def bulk_packing(opts: dict, alpha: float, mixture):
    """The bulk packing a task carves its sample from, made or read from the cache
    ``OUT/bulk`` (see the module docstring).

    Returns:
        (packing, reused)
    """
    from ...protocols import paper_protocol

    seed = int(opts["seed"])
    nb = _bulk_n(opts)
    kw = _protocol_kwargs(opts)
    out = Path(opts["out"]) / "bulk"
    if mixture.equal_sizes:
        expected = protocol_parameters(nb, **kw)
        recipe = {"protocol": "paper", "parameters": expected, "seed": seed}

        def make():
            return paper_protocol(nb, seed=seed, **kw)

        name = f"bulk_n{nb}_seed{seed}"
    else:
        fraction = opts["fraction"]
        expected = protocol_parameters(nb, distribution="given", **kw)
        recipe = {"protocol": "paper", "parameters": expected, "seed": seed,
                  "mixture": mixture.to_dict(), "fraction": fraction, "alpha": float(alpha),
                  "size_seed": [seed, 7], "order_seed": seed}

        def make():
            ss = np.random.SeedSequence([seed, 7])
            d = mixture.draw(nb, alpha, fraction, size_seed=ss, order_seed=seed)
            return paper_protocol(nb, seed=seed, diameters_in=d.diameters, typeid=d.typeid,
                                  **kw)

        name = f"bulk_n{nb}_seed{seed}_{mixture.name}"
    recipe = json.loads(json.dumps(recipe, sort_keys=True, default=str))  # as the file holds it
    return cached(out / f"{name}_{digest(recipe, 10)}.gsd", make, expected, seed,
                  required=("n", *kw), extra={"bulk_recipe": recipe})


def coated_sample(opts: dict, alpha: float):
    """The coated sample of a task at ``alpha`` (basis ``opts["fraction"]``).

    Returns:
        (Sample, columns) with the columns of :func:`alpha_columns`.
    """
    from ...mechanics.samples import carve, make_sample, sample_dimensions
    from ...mixture import coat

    mix = _mixture(opts)
    fraction = opts["fraction"]
    x = float(mix.convert(alpha, fraction, "number"))
    seed = int(opts["seed"])
    if mix.equal_sizes:
        if opts.get("bulk"):
            from ...io.gsd import read_packing

            bulk = read_packing(opts["bulk"])
        else:
            bulk, _ = bulk_packing(opts, alpha, mix)
        s = make_sample(int(opts["n"]), opts["shape"], 0.0, seed=seed, bulk=bulk,
                        room=_room(opts))
        s.packing = coat(s.packing, x, seed=seed)
    else:
        if opts.get("bulk"):
            raise ValueError(f"--bulk: mixture {mix.name!r} has unequal sizes, its species are "
                             "drawn before packing (one bulk per alpha); a given bulk packing "
                             "cannot be used")
        bulk, _ = bulk_packing(opts, alpha, mix)
        dims = sample_dimensions(int(opts["n"]), opts["shape"], bulk.n / bulk.box.volume)
        s = carve(bulk, opts["shape"], dims, room=_room(opts))
    cols = alpha_columns(alpha, fraction, mix, s.packing)
    s.info.update({"alpha_" + fraction: float(alpha), "alpha_number": x})
    s.packing.metadata.update({"sample": s.info, "fraction": fraction, "mixture": mix.name})
    return s, cols


def _params(opts, tau="opts"):
    """The task's MechanicsParams; the grains' densities, where not given, from the mixture
    (relative to the uncoated sand's: the reduced mass unit)."""
    from ...mechanics.simulation import MechanicsParams

    p = dict(opts["params"])
    if tau != "opts":
        p["tau"] = tau
    if p.get("density") is None:
        mix = _mixture(opts)
        p["density"] = {"uncoated": 1.0, "coated": mix.coated.density / mix.uncoated.density}
    return MechanicsParams(**p)


def _fmt(x) -> str:
    return "inf" if x is None else f"{x:g}"


def task_key(test: str, alpha: float, v=None, tau="none") -> str:
    """File-name key of a task: ``alpha0.4``, ``alpha0.4_v0.001_tauinf``."""
    k = f"alpha{alpha:g}"
    if test == "compress":
        k += f"_v{v:g}_tau{_fmt(tau)}"
    return k


def _gsd_name(opts, key) -> Path:
    return Path(opts["out"]) / f"{opts['test']}_{key}.gsd"


def _checkpoint(opts, key):
    if not opts.get("checkpoint_every"):
        return None, 10000
    return (Path(opts["out"]) / "checkpoints" / f"{opts['test']}_{key}.ckpt.gsd",
            int(opts["checkpoint_every"]))


def _f(x) -> float:
    return float(x) if x is not None else math.nan


def run_task(opts: dict, alpha: float, v=None, tau="opts", progress=None) -> dict:
    """Run one task (see the module docstring) and return its row.

    Args:
        opts (dict): options (``test`` in slump/compress/shear, ``n``, ``shape``, ``seed``,
            ``params``, ``mixture``, ``fraction``, ``out`` and the test's settings).
        alpha (float): coated fraction in basis ``opts["fraction"]`` [dimensionless].
        v (float): plate speed of a compression [length/time].
        tau: bond lifetime of a compression [time] (None: none; ``"opts"``: the one in
            ``opts["params"]``).
        progress: optional callable(done, total).
    """
    test = opts["test"]
    if test not in TESTS:
        raise ValueError(f"test: got {test!r}; expected one of {TESTS}")
    sample, cols = coated_sample(opts, alpha)
    prm = _params(opts, tau)
    key = task_key(test, alpha, v, prm.tau)
    ck, every = _checkpoint(opts, key)
    row = {**cols, "n": sample.n}
    if test == "slump":
        from ...mechanics.slump import slump

        r = slump(sample, prm, duration=float(opts["duration"]), n_records=int(opts["records"]),
                  progress=progress, checkpoint=ck, checkpoint_every=every)
        row.update({"H0": r.H0, "H_final": float(r.height[-1]), "ratio": r.ratio,
                    "com_ratio": r.com_ratio, "verdict": r.verdict,
                    "collapse_level": r.collapse_level,
                    "bonds_initial": int(r.bonds[0]), "bonds_final": int(r.bonds[-1]),
                    "time": r.time.tolist(), "height": r.height.tolist(),
                    "com_height": r.com_height.tolist()})
    elif test == "compress":
        from ...mechanics.compress import compress

        v = check_real(v, "v", low=0.0, low_open=True)
        r = compress(sample, prm, v=v, max_strain=float(opts["max_strain"]), progress=progress,
                     checkpoint=ck, checkpoint_every=every,
                     age_before_loading=bool(opts.get("age_before_loading", False)),
                     hold_time=float(opts.get("hold_time", 0.0)))
        row.update({"E": r.E, "E_err": r.fit.E_err if r.fit else math.nan,
                    "fit_strain_end": r.fit.strain_end if r.fit else math.nan,
                    "H0": r.H0, "A0": r.A0, "settle_ratio": r.settle_ratio,
                    "creep_speed": r.creep_speed, "inertial_number": r.inertial_number,
                    "bulge_final": _f(r.bulge[-1]) if r.bulge.size else math.nan,
                    "message": r.message, "strain": r.strain.tolist(),
                    "stress": r.stress.tolist(), "plate_force": r.plate_force.tolist(),
                    "floor_force": r.floor_force.tolist(),
                    "bulge_strain": r.bulge_strain.tolist(), "bulge": r.bulge.tolist()})
    else:
        from ...mechanics.shear import shear

        r = shear(sample, prm, max_strain=float(opts["max_strain"]), rate=float(opts["rate"]),
                  hold_time=float(opts.get("hold_time", 0.0)), progress=progress)
        nc = max(int(cols["n_coated"]), 1)
        row.update({"failed": r.failed, "bonds_lost": r.bonds_lost,
                    "inertial_number": r.params["inertial_number"],
                    "largest_initial": int(r.largest[0]), "largest_final": int(r.largest[-1]),
                    "beta_initial": int(r.largest[0]) / nc, "beta_final": int(r.largest[-1]) / nc,
                    "strain": r.strain.tolist(), "largest": [int(m) for m in r.largest],
                    "bonds": [int(b) for b in r.bonds]})
    if test != "slump" and opts.get("hold_time", 0.0) > 0:
        row.update(r.hold)
    if opts.get("trajectories", True):
        write_trajectory(_gsd_name(opts, key), r.frames)
    return json.loads(json.dumps(row))  # plain JSON values, as the sweep store holds them


def sweep_task(task, opts) -> dict:
    """Adapter for :func:`gelgrain.sweep.run` (``call="task"``): the task's grid point
    (``alpha``, and ``v``, ``tau`` for compressions) with the study's ``opts``."""
    p = task.params
    if opts["test"] == "compress":
        return run_task(opts, p["alpha"], p["v"], p["tau"])
    return run_task(opts, p["alpha"])


def study_digest(opts: dict) -> str:
    """Digest of the options that change a task's result (not the output folder, checkpoint
    interval or trajectory flag): a grid parameter, so a store never serves rows of other
    settings."""
    keep = {k: v for k, v in opts.items() if k not in ("out", "checkpoint_every",
                                                       "trajectories")}
    return digest(keep, 10)


def _grid(opts, points, seed):
    study = study_digest(opts)
    spec = [{**p, "study": study} for p in points]
    params = {"alpha": sweep.real(0.0, 1.0), "study": sweep.anything}
    if opts["test"] == "compress":
        params["v"] = sweep.real(0.0, low_open=True)
        params["tau"] = sweep.anything
    return sweep.Grid(spec, parameters=params, seed=seed)


def run_points(opts: dict, points: list, *, workers=None, scheduler=None,
               progress: bool = False, force: bool = False) -> list[dict]:
    """Run the tasks ``points`` (dicts with ``alpha`` and, for compressions, ``v`` and
    ``tau``) and return one row per point, in order, with the point's values first.

    Args:
        opts (dict): options (see :func:`run_task`).
        points (list of dict): the grid points.
        workers (int or None): None with no ``scheduler``: in this process, no store; 0:
            serially through the store ``OUT/store/<command>``; N: a Dask LocalCluster of N
            workers (same store).
        scheduler (str): address or scheduler file of an existing Dask cluster.
        progress (bool): progress bar over tasks.
        force (bool): recompute tasks already in the store.
    """
    from tqdm.auto import tqdm

    if not points:
        raise ValueError("points: empty; expected at least one alpha")
    for p in points:
        check_real(p["alpha"], "alpha", low=0.0, high=1.0)
    if workers is None and scheduler is None:
        rows = []
        for p in tqdm(points, desc=opts["test"], disable=not progress):
            r = run_task(opts, p["alpha"], p.get("v"), p.get("tau", "opts"))
            rows.append({**p, **r})
        return rows
    if workers is not None:
        workers = check_int(workers, "workers", low=0)
    grid = _grid(opts, points, int(opts["seed"]))
    store = Path(opts["out"]) / "store" / opts.get("command", opts["test"])
    res = run_tasks(partial(sweep_task, opts=opts), grid, store, workers=workers,
                    scheduler=scheduler, progress=progress, force=force,
                    table_name=opts["test"], what=f"{opts['test']} task")
    names = set(grid.names) | {"task_id", "seed"}
    rows = []
    for p, r in zip(points, res.rows, strict=True):
        rows.append({**p, **{k: v for k, v in r.items() if k not in names}})
    return rows
