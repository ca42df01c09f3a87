"""Run a grid of independent tasks with dask.distributed (or in process) into a result store.

The same call runs on a laptop and on a cluster:

* default: a ``LocalCluster`` sized to the machine (worker processes; numba threads per task x
  tasks running at once = cores);
* ``scheduler="tcp://host:8786"`` or ``scheduler="scheduler.json"``: an existing Dask cluster
  (e.g. one started by dask-jobqueue on SLURM/PBS, or ``dask scheduler`` + ``dask worker``);
* ``client=some_distributed_Client``: that client;
* ``client=False``: in process, one task after another (tests, debugging, profiling).

Finished tasks are written by the client as soon as they finish, one atomic checksummed file
each (:mod:`gelgrain.sweep.store`), so a crash, Ctrl-C or SIGKILL loses at most the tasks then
running; the next call with ``resume=True`` (the default) skips every finished task.
"""

from __future__ import annotations

import os
import socket
import sys
import time
import traceback
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from .._validate import check_int
from .._version import __version__
from .grid import Grid, Task
from .store import ResultStore, StoreError, normalize_rows


class TaskError(RuntimeError):
    """A task function raised; carries the task's id, parameters and formatted traceback."""

    def __init__(self, task_id: str, params: dict, error: str, tb: str):
        super().__init__(task_id, params, error, tb)
        self.task_id, self.params, self.error, self.tb = task_id, params, error, tb

    def __str__(self) -> str:
        return f"task {self.task_id} {self.params}: {self.error}"


@dataclass
class Failure:
    """A task that failed after all retries."""

    task_id: str
    params: dict
    seed: int
    error: str
    traceback: str
    attempts: int | None = None

    def as_dict(self) -> dict:
        return {"task_id": self.task_id, "params": self.params, "seed": self.seed,
                "error": self.error, "traceback": self.traceback, "attempts": self.attempts}


@dataclass
class SweepResult:
    """Summary of one :func:`run` call.

    Attributes:
        n_tasks (int): tasks in the grid.
        n_skipped (int): tasks already finished in the store (resume).
        n_computed (int): tasks computed and stored by this call.
        failures (list[Failure]): tasks that failed after all retries (parameters, traceback).
        invalid (list[dict]): task files found corrupt/truncated/inconsistent, moved to
            ``corrupt/`` and recomputed (``task_id``, ``params``, ``reason``, ``moved_to``).
        table (dict): paths of the consolidated table (``"csv"``, maybe ``"parquet"``).
        columns (list[str]), rows (list[dict]): the consolidated table.
        wall_time_s (float): wall time of the call [s].
        mode (str): ``"serial"`` or the Dask scheduler address.
    """

    n_tasks: int
    n_skipped: int
    n_computed: int
    failures: list = field(default_factory=list)
    invalid: list = field(default_factory=list)
    table: dict = field(default_factory=dict)
    columns: list = field(default_factory=list)
    rows: list = field(default_factory=list)
    wall_time_s: float = 0.0
    mode: str = "serial"
    store: str = ""

    @property
    def ok(self) -> bool:
        """True when every task of the grid is finished."""
        return not self.failures and self.n_skipped + self.n_computed == self.n_tasks

    def as_dict(self) -> dict:
        return {"n_tasks": self.n_tasks, "n_skipped": self.n_skipped,
                "n_computed": self.n_computed, "n_failed": len(self.failures),
                "failures": [f.as_dict() for f in self.failures], "invalid": self.invalid,
                "table": {k: str(v) for k, v in self.table.items()},
                "wall_time_s": self.wall_time_s, "mode": self.mode, "store": self.store,
                "gelgrain_version": __version__}

    def __str__(self) -> str:
        lines = [f"sweep: {self.n_tasks} tasks, {self.n_skipped} already done, "
                 f"{self.n_computed} computed, {len(self.failures)} failed "
                 f"({self.wall_time_s:.1f} s, {self.mode}); table: {self.table.get('csv')}"]
        for inv in self.invalid:
            lines.append(f"  recomputed invalid file of task {inv['task_id']} {inv['params']}: "
                         f"{inv['reason']} (moved to {inv['moved_to']})")
        for f in self.failures:
            lines.append(f"  FAILED task {f.task_id} {f.params} (seed {f.seed}): {f.error}")
            lines.extend("    " + ln for ln in f.traceback.rstrip().splitlines())
        return "\n".join(lines)


def function_name(fn) -> str:
    """``module:qualname`` of a task function (``functools.partial`` unwrapped)."""
    base = fn
    while hasattr(base, "func"):
        base = base.func
    return f"{getattr(base, '__module__', '?')}:{getattr(base, '__qualname__', repr(base))}"


def execute(fn: Callable, task: Task, call: str = "kwargs", numba_threads: int | None = None,
            store_root: str | None = None) -> dict:
    """Run one task and return its record (parameters, seed, version, timing, rows).

    This runs on the worker. ``call="kwargs"`` calls ``fn(**task.params, seed=task.seed)``;
    ``call="task"`` calls ``fn(task)``. An exception becomes :class:`TaskError` with the
    formatted traceback (Dask retries it).

    With ``store_root`` (a store directory the worker can see, e.g. on a shared file system)
    the worker returns the stored record when the task is already finished there, and writes
    the record itself as soon as it is computed. Dask recomputes results that were lost with
    a dead worker before the client fetched them; this makes such a rerun free.
    """
    st = None
    if store_root is not None:
        try:
            st = ResultStore(store_root, lock=False, clean=False)
            state, rec = st.load(task)
            if state == "ok":
                return rec
        except OSError:  # the store is not visible from this worker: the client writes
            st = None
    if numba_threads:
        import numba

        numba.set_num_threads(max(1, min(int(numba_threads), numba.config.NUMBA_NUM_THREADS)))
    t0 = time.perf_counter()
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    try:
        result = fn(task) if call == "task" else fn(**task.params, seed=task.seed)
        rows = normalize_rows(result, task)
    except Exception as exc:
        raise TaskError(task.id, task.params, f"{type(exc).__name__}: {exc}",
                        traceback.format_exc()) from None
    record = {"task_id": task.id, "params": task.params, "seed": task.seed,
              "sweep_seed": task.sweep_seed, "seed_params": task.seed_params,
              "function": function_name(fn), "gelgrain_version": __version__,
              "started_utc": started, "wall_time_s": time.perf_counter() - t0,
              "host": socket.gethostname(), "pid": os.getpid(), "rows": rows}
    if st is not None:
        try:
            st.write_task(record)
        except OSError:
            pass
    return record


def cores() -> int:
    """CPU cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def plan_local_cluster(n_tasks: int, n_workers=None, threads_per_worker=None,
                       n_cores: int | None = None) -> tuple[int, int, int]:
    """Worker processes, Dask threads per worker and numba threads per task for a machine.

    Defaults: one Dask thread per worker (numba's parallel kernels are not meant to be
    launched from several threads of one process at once), as many workers as cores (fewer
    when there are fewer tasks), and numba threads = cores // (workers x threads), at least 1.
    """
    c = n_cores or cores()
    tpw = 1 if threads_per_worker is None else check_int(threads_per_worker,
                                                          "threads_per_worker", low=1)
    nw = (max(1, min(n_tasks, c // tpw)) if n_workers is None
          else check_int(n_workers, "n_workers", low=1))
    return nw, tpw, max(1, c // (nw * tpw))


def _connect(client, scheduler, n_tasks, n_workers, threads_per_worker):
    """(client, cluster_to_close, numba_threads, mode)."""
    from distributed import Client, LocalCluster

    if client is not None and client is not True:
        return client, None, None, str(getattr(client.scheduler, "address", "client"))
    if scheduler is not None:
        s = str(scheduler)
        if "://" in s:
            c = Client(s)
        elif Path(s).exists():
            c = Client(scheduler_file=s)
        else:
            raise ValueError(f"scheduler: got {s!r}; expected an address like "
                             "'tcp://host:8786' or an existing scheduler file")
        return c, c, None, s
    nw, tpw, nthreads = plan_local_cluster(n_tasks, n_workers, threads_per_worker)
    cluster = LocalCluster(n_workers=nw, threads_per_worker=tpw, processes=True,
                           dashboard_address=None)
    c = Client(cluster)
    return c, cluster, nthreads, f"LocalCluster({nw} workers x {tpw} threads, numba {nthreads})"


def run(fn: Callable, grid: Grid, *, store, client=None, scheduler=None, n_workers=None,
        threads_per_worker=None, retries: int = 2, resume: bool = True, force: bool = False,
        progress: bool = True, call: str = "kwargs", table_name: str = "results"
        ) -> SweepResult:
    """Run every task of ``grid`` not yet in ``store`` and rebuild the consolidated table.

    Args:
        fn (callable): the task function, pure: its result depends on its parameters and seed
            only. Called as ``fn(**params, seed=seed)`` (``call="task"``: ``fn(task)`` with a
            :class:`~gelgrain.sweep.grid.Task`). Returns a dict (one table row), a list of
            dicts, or None; values are numbers, strings, bools, None or lists. It must be
            importable by the workers (a module-level function or a ``functools.partial`` of
            one).
        grid (Grid): the tasks (a dict or list is turned into a Grid with seed 0).
        store: the result directory (path or :class:`ResultStore`).
        client: ``None`` (default: ``scheduler`` if given, else a new LocalCluster closed at
            the end), ``False`` (in process, serial), or a ``distributed.Client``.
        scheduler (str): address ``"tcp://host:8786"`` or scheduler-file path of a running
            Dask cluster.
        n_workers, threads_per_worker (int): LocalCluster size (see
            :func:`plan_local_cluster`).
        retries (int): extra attempts of a failing task (Dask ``retries``) before it is
            reported.
        resume (bool): skip tasks already finished in the store. With ``resume=False`` a
            store holding finished tasks of this grid is an error (use ``force``).
        force (bool): delete the grid's finished tasks and recompute all.
        progress (bool): tqdm progress bar over tasks (with ETA) and a summary on stderr.
        call (str): ``"kwargs"`` or ``"task"`` (see ``fn``).
        table_name (str): base name of the consolidated table files.

    Returns:
        SweepResult: counts, failures with parameters and tracebacks, invalid files found,
        table paths and rows. A failed task does not stop the others; the summary (also in
        ``store/summary.json``) lists it and the next call retries it.

    Raises:
        GridError: bad grid (before anything runs). StoreError: the store is in use or belongs
        to another sweep.

    Example::

        from gelgrain import sweep

        def measure(alpha, config, seed):
            ...
            return {"z": z, "energy": e}

        grid = sweep.Grid({"alpha": [0.0, 0.5, 1.0], "config": range(4)},
                          parameters={"alpha": sweep.real(0, 1), "config": sweep.integer(0)},
                          seed=2024, seed_keys=("config",))
        res = sweep.run(measure, grid, store="out/sweep")   # LocalCluster on this machine
        res = sweep.run(measure, grid, store="out/sweep", scheduler="tcp://head:8786")
    """
    t0 = time.perf_counter()
    if not isinstance(grid, Grid):
        grid = Grid(grid)
    if call not in ("kwargs", "task"):
        raise ValueError(f"call: got {call!r}; expected 'kwargs' or 'task'")
    retries = check_int(retries, "retries", low=0)
    if not callable(fn):
        raise TypeError(f"fn: got {type(fn).__name__}; expected a callable")
    fname = function_name(fn)
    if client is None and scheduler is None:  # a bad cluster size leaves no store behind
        plan_local_cluster(max(1, len(grid)), n_workers, threads_per_worker)
    st = store if isinstance(store, ResultStore) else ResultStore(store)
    own_store = st is not store
    try:
        return _run(fn, grid, st, fname, client, scheduler, n_workers, threads_per_worker,
                    retries, resume, force, progress, call, table_name, t0)
    finally:
        if own_store:
            st.close()


def _run(fn, grid, st, fname, client, scheduler, n_workers, threads_per_worker, retries,
         resume, force, progress, call, table_name, t0):
    from tqdm.auto import tqdm

    if force:
        for t in grid.tasks:
            st.remove(t)
    else:
        st.check_manifest(grid, fname)
    st.write_manifest(grid, fname)

    pending, invalid, n_done = [], [], 0
    for t in grid.tasks:
        state, info = st.load(t)
        if state == "ok":
            n_done += 1
        elif state == "invalid":
            moved = st.quarantine(t)
            invalid.append({"task_id": t.id, "params": t.params, "reason": info,
                            "moved_to": str(moved)})
            if progress:
                print(f"gelgrain.sweep: task {t.id} {t.params}: invalid result file ({info}); "
                      f"moved to {moved}, recomputing", file=sys.stderr)
            pending.append(t)
        else:
            pending.append(t)
    if n_done and not resume:
        raise StoreError(f"store {str(st.root)!r} already holds {n_done} finished task(s) of "
                         "this grid; use resume=True to skip them or force=True to recompute")

    result = SweepResult(len(grid), n_done, 0, invalid=invalid, store=str(st.root))
    by_id = {t.id: t for t in grid.tasks}
    bar = tqdm(total=len(grid), initial=n_done, unit="task", desc="sweep",
               disable=not progress, file=sys.stderr, dynamic_ncols=True)

    def done(record):
        task = by_id[record["task_id"]]
        if st.load(task)[0] != "ok":  # a worker that sees the store has written it already
            st.write_task(record)
        result.n_computed += 1
        bar.update(1)

    def failed(task, error, tb, attempts):
        st.write_failure(task, error, tb, attempts)
        result.failures.append(Failure(task.id, task.params, task.seed, error, tb, attempts))
        bar.set_postfix(failed=len(result.failures))

    try:
        if pending and client is False:
            result.mode = "serial"
            for task in pending:
                for attempt in range(retries + 1):
                    try:
                        done(execute(fn, task, call))
                        break
                    except TaskError as exc:
                        if attempt == retries:
                            failed(task, exc.error, exc.tb, attempt + 1)
        elif pending:
            _run_dask(fn, pending, client, scheduler, n_workers, threads_per_worker, retries,
                      call, done, failed, result, str(st.root.resolve()))
    finally:
        bar.close()
        result.columns, result.rows = st.rows(grid)
        result.table = st.write_table(grid, table_name, (result.columns, result.rows))
        result.wall_time_s = time.perf_counter() - t0
        st._write_json(st.root / "summary.json", result.as_dict())
    if progress:
        print(str(result), file=sys.stderr)
    return result


def _run_dask(fn, pending, client, scheduler, n_workers, threads_per_worker, retries, call,
              done, failed, result, store_root):
    from distributed import as_completed

    c, to_close, nthreads, mode = _connect(client, scheduler, len(pending), n_workers,
                                           threads_per_worker)
    result.mode = mode
    token = uuid.uuid4().hex[:8]
    futures = {}
    try:
        for task in pending:
            fut = c.submit(execute, fn, task, call, nthreads, store_root,
                           key=f"gelgrain-{task.id}-{token}", retries=retries, pure=False)
            futures[fut.key] = (fut, task)
        for fut in as_completed([f for f, _ in futures.values()]):
            task = futures[fut.key][1]
            # Do not trust fut.status here: a future that as_completed yields as finished
            # goes back to 'lost' (and is recomputed) when the worker holding its result dies
            # before the client fetches it. result() waits for the recomputation.
            try:
                record = fut.result()
            except TaskError as exc:
                failed(task, exc.error, exc.tb, retries + 1)
            except Exception as exc:  # e.g. KilledWorker: the task took its workers down
                tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
                failed(task, f"{type(exc).__name__}: {exc}", tb, None)
            else:
                done(record)
            fut.release()
    except BaseException:
        for f, _ in futures.values():
            f.cancel()
        raise
    finally:
        if to_close is not None:
            if to_close is not c:
                c.close()
            to_close.close()
