"""Sweeps at scale: a parameter grid becomes independent tasks run with dask.distributed into a
resumable on-disk result store; checkpoints for long single simulations.

* :class:`Grid` (with :class:`Parameter` and the validators :func:`real`, :func:`integer`,
  :func:`choice`): tasks with stable ids and SeedSequence seeds from the sweep seed and the
  task's parameters (independent of scheduling and worker count).
* :func:`run`: LocalCluster by default, an existing cluster with ``scheduler=``, in process
  with ``client=False``; retries, a failure summary, tqdm progress, resume, force.
* :class:`ResultStore`: one atomic checksummed JSON file per task, corrupt files detected and
  recomputed, the consolidated ``results.csv`` (+ Parquet with pyarrow) rebuilt from it.
* :class:`Checkpoint`: Packing + state dict to GSD every n steps, restart from the last.

Example::

    from gelgrain import sweep

    def measure(alpha, config, seed):      # pure: depends on its arguments only
        ...
        return {"z": 6.1, "energy": 1e-3}

    grid = sweep.Grid({"alpha": [0.0, 0.5, 1.0], "config": range(8)},
                      parameters={"alpha": sweep.real(0.0, 1.0), "config": sweep.integer(0)},
                      seed=2024)
    result = sweep.run(measure, grid, store="out/alpha_sweep")
    print(result)                 # counts, failures with tracebacks
    result.table["csv"]           # out/alpha_sweep/results.csv

On a cluster, start a scheduler and workers (``dask scheduler`` / ``dask worker``, or
dask-jobqueue's ``SLURMCluster``/``PBSCluster``) and pass ``scheduler="tcp://host:8786"`` or a
scheduler file; the store directory must be writable by the process calling :func:`run`.
"""

from ..io.checkpoint import Checkpoint, Restart
from .grid import (
    Grid,
    GridError,
    Parameter,
    Task,
    anything,
    choice,
    integer,
    real,
    seed_of,
    seed_sequence,
    task_id,
)
from .runner import (
    Failure,
    SweepResult,
    TaskError,
    execute,
    plan_local_cluster,
    run,
)
from .store import ResultStore, StoreError, read_table

__all__ = [
    "Checkpoint",
    "Failure",
    "Grid",
    "GridError",
    "Parameter",
    "Restart",
    "ResultStore",
    "StoreError",
    "SweepResult",
    "Task",
    "TaskError",
    "anything",
    "choice",
    "execute",
    "integer",
    "plan_local_cluster",
    "read_table",
    "real",
    "run",
    "seed_of",
    "seed_sequence",
    "task_id",
]
