"""The one path from a study's tasks to :func:`gelgrain.sweep.run`.

A study builds its :class:`gelgrain.sweep.Grid` (with a digest of its settings as a grid
parameter, so a store never serves rows made with other settings) and a task function (a
``functools.partial`` of a module-level function, ``call="task"``); :func:`run_tasks` chooses
the executor from ``workers`` / ``scheduler`` the same way for every study and turns failed
tasks into one error.
"""

from __future__ import annotations

import hashlib
import json

from .. import sweep


def digest(obj, length: int = 16) -> str:
    """Hex digest (first ``length`` characters of SHA-256) of the canonical JSON of ``obj``."""
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[
        :length]


def run_tasks(fn, grid, store, *, workers=None, scheduler=None, progress: bool = False,
              force: bool = False, table_name: str = "results",
              what: str = "task") -> sweep.SweepResult:
    """Run ``fn`` over ``grid`` into the resumable ``store`` and return the sweep's result.

    Args:
        fn (callable): ``fn(task)`` (importable by the workers).
        grid (Grid): the tasks.
        store: the store directory.
        workers (int or None): 0: serially in this process (still through the store); N: a
            Dask LocalCluster of N worker processes; None: ``scheduler`` if given, else a
            LocalCluster of the default size.
        scheduler (str): address or scheduler file of a running Dask cluster.
        progress (bool): progress bar over tasks.
        force (bool): recompute tasks already in the store.
        table_name (str): base name of the store's consolidated table.
        what (str): what a task is, for the error message (e.g. ``"configuration task"``).

    Raises:
        RuntimeError: some tasks failed (the first one's parameters and error are named).
    """
    client = False if (workers == 0 and scheduler is None) else None
    res = sweep.run(fn, grid, store=store, client=client, scheduler=scheduler,
                    n_workers=workers or None, call="task", progress=progress, force=force,
                    table_name=table_name)
    if res.failures:
        f = res.failures[0]
        raise RuntimeError(f"{len(res.failures)} {what}(s) failed; first: "
                           f"{getattr(f, 'params', '')}: {getattr(f, 'error', f)}")
    return res
