"""``gelgrain sweep MODULE:FUNCTION GRID.json STORE``: run any task function over a grid.

The function is called as ``FUNCTION(**params, seed=seed)`` and returns a dict or a list of
dicts (table rows). If it has a ``sweep_parameters`` attribute (a dict of validators or a list
of :class:`gelgrain.sweep.Parameter`), the grid is validated against it. ``GRID.json`` holds
``{"name": [values...]}`` (Cartesian product) or a list of parameter dicts.

Examples::

    gelgrain sweep mystudy:measure grid.json out/sweep --seed 7            # LocalCluster
    gelgrain sweep mystudy:measure grid.json out/sweep --scheduler tcp://head:8786
    gelgrain sweep mystudy:measure grid.json out/sweep --serial --force
"""

from __future__ import annotations

import importlib
import json


def add_parser(sub):
    p = sub.add_parser("sweep", help="run a task function over a parameter grid (Dask)",
                       description="Run MODULE:FUNCTION(**params, seed=seed) for every task of "
                                   "GRID.json into the resumable result store STORE; rebuilds "
                                   "STORE/results.csv.")
    p.add_argument("function", help="MODULE:FUNCTION (importable by the workers)")
    p.add_argument("grid", help='JSON file: {"name": [values...]} or a list of parameter dicts')
    p.add_argument("store", help="result store directory")
    p.add_argument("--seed", type=int, default=0, help="sweep seed (default 0)")
    p.add_argument("--seed-keys", nargs="+", default=None,
                   help="parameters the task seeds derive from (default all)")
    p.add_argument("--scheduler", default=None,
                   help="Dask scheduler address (tcp://host:8786) or scheduler file")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes")
    p.add_argument("--threads-per-worker", type=int, default=None,
                   help="Dask threads per LocalCluster worker (default 1)")
    p.add_argument("--serial", action="store_true", help="run in this process, no Dask")
    p.add_argument("--retries", type=int, default=2, help="retries of a failing task (2)")
    p.add_argument("--force", action="store_true", help="recompute every task")
    p.add_argument("--no-resume", action="store_true",
                   help="refuse a store that already holds finished tasks")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(func=run)


def _load_function(spec: str):
    if ":" not in spec:
        raise ValueError(f"function: got {spec!r}; expected MODULE:FUNCTION")
    mod, _, name = spec.partition(":")
    try:
        obj = importlib.import_module(mod)
    except ImportError as exc:
        raise ValueError(f"function: cannot import module {mod!r} of {spec!r} ({exc})") from None
    for part in name.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"function: {spec!r}: {mod!r} has no attribute {part!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ValueError(f"function: {spec!r} is not callable")
    return obj


def _read_grid(path):
    """The grid file's JSON; errors name the file."""
    from pathlib import Path

    p = Path(path)
    if not p.is_file():
        what = "is a folder" if p.is_dir() else "does not exist"
        raise FileNotFoundError(f"GRID: {str(p)!r} {what}; expected a JSON file")
    try:
        return json.loads(p.read_text())
    except UnicodeDecodeError:
        raise ValueError(f"GRID: {str(p)!r} is not a text file; expected JSON") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"GRID: {str(p)!r} is not valid JSON ({exc})") from None


def run(args) -> int:
    from .. import sweep
    from ._checks import check_output_dir, nonnegative_int, positive_int

    check_output_dir(args.store, "STORE", inputs=[args.grid])
    positive_int(args.workers, "--workers")
    positive_int(args.threads_per_worker, "--threads-per-worker")
    nonnegative_int(args.retries, "--retries")
    nonnegative_int(args.seed, "--seed")
    fn = _load_function(args.function)
    spec = _read_grid(args.grid)
    try:
        grid = sweep.Grid(spec, parameters=getattr(fn, "sweep_parameters", None),
                          seed=args.seed, seed_keys=args.seed_keys)
    except sweep.GridError as exc:
        raise sweep.GridError(f"GRID {str(args.grid)!r}: {exc}") from None
    res = sweep.run(fn, grid, store=args.store, client=False if args.serial else None,
                    scheduler=args.scheduler, n_workers=args.workers,
                    threads_per_worker=args.threads_per_worker, retries=args.retries,
                    resume=not args.no_resume, force=args.force, progress=not args.quiet)
    return 0 if res.ok else 2
