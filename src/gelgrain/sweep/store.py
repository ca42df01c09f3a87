"""On-disk result store of a sweep: one checksummed JSON file per finished task.

Layout of a store directory::

    sweep.json            manifest: sweep seed, function, parameter names, gelgrain version
    tasks/<id>.json       one finished task: parameters, seed, version, timing, rows, checksum
    failed/<id>.json      the last failure of a task: parameters, error, traceback
    corrupt/<id>.<t>.json unreadable or inconsistent task files moved aside (never read as data)
    results.csv           consolidated table rebuilt from tasks/ (results.parquet with pyarrow)
    summary.json          the last run's summary

Every file is written atomically (:func:`gelgrain.io.atomic.atomic_write`): a crash leaves the
old file or none, never half of one; temporary files left by a killed writer are removed when
the store is opened. A task file is only used when it parses, its SHA-256 checksum matches, and
its id, parameters and seed are those of the task; otherwise it is reported and recomputed.
"""

from __future__ import annotations

import csv
import fcntl
import hashlib
import io
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from .._version import __version__
from ..io.atomic import atomic_write
from .grid import Grid, Task, canonical_json

FORMAT = "gelgrain.sweep.task/1"
MANIFEST_FORMAT = "gelgrain.sweep/1"


class StoreError(RuntimeError):
    """The store cannot be used for this sweep (in use, or made by another sweep)."""


def _checksum(record: dict) -> str:
    body = {k: v for k, v in record.items() if k != "checksum"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return "sha256:" + hashlib.sha256(text.encode()).hexdigest()


def _cell(value):
    """Plain JSON value of one result cell (numpy scalars/arrays converted)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, list | tuple):
        return [_cell(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _cell(v) for k, v in value.items()}
    raise TypeError(f"got {value!r} of type {type(value).__name__}; expected a number, string, "
                    "bool, None, list or dict")


def normalize_rows(result, task: Task) -> list[dict]:
    """Turn a task function's return value into a list of plain row dicts.

    ``None`` gives no row, a dict one row, a list/tuple of dicts several. A row column named
    like a parameter or ``seed`` must hold the task's value (it is then dropped, the table has
    it already); ``task_id`` is reserved.
    """
    if result is None:
        rows = []
    elif isinstance(result, dict):
        rows = [result]
    elif isinstance(result, list | tuple) and all(isinstance(r, dict) for r in result):
        rows = list(result)
    else:
        raise TypeError(f"task function returned {type(result).__name__}; expected a dict (one "
                        "row), a list of dicts, or None")
    out = []
    fixed = dict(task.params, seed=task.seed)
    for j, row in enumerate(rows):
        clean = {}
        for key, value in row.items():
            key = str(key)
            if key == "task_id":
                raise ValueError(f"row {j}: column 'task_id' is reserved")
            try:
                v = _cell(value)
            except TypeError as exc:
                raise TypeError(f"row {j}, column {key!r}: {exc}") from None
            if key in fixed:
                if v != fixed[key]:
                    raise ValueError(f"row {j}: column {key!r} = {v!r} differs from the task's "
                                     f"{key} = {fixed[key]!r}; rename the column")
                continue
            clean[key] = v
        out.append(clean)
    return out


class ResultStore:
    """A sweep's result directory (see the module docstring for the layout).

    Args:
        root: the directory (created if missing).
        lock (bool): take an exclusive lock (``flock`` on the store directory itself, released
            by the OS if the process dies, and no lock file left behind) so two sweeps never
            write one store at once.
        clean (bool): remove temporary files of interrupted writes. Workers open the store
            with ``lock=False, clean=False`` (other workers may be writing).
    """

    def __init__(self, root, *, lock: bool = True, clean: bool = True):
        self.root = Path(root)
        self.tasks_dir = self.root / "tasks"
        self.failed_dir = self.root / "failed"
        self.corrupt_dir = self.root / "corrupt"
        for d in (self.tasks_dir, self.failed_dir, self.corrupt_dir):
            d.mkdir(parents=True, exist_ok=True)
        self._lock_fd = None
        if lock:
            self._lock_fd = os.open(self.root, os.O_RDONLY)  # held while the store is open
            try:
                fcntl.flock(self._lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(self._lock_fd)
                self._lock_fd = None
                raise StoreError(f"store {str(self.root)!r} is in use by another running sweep"
                                 ) from None
        self.removed_temporaries = self._clean_temporaries() if clean else []

    # ---------------------------------------------------------------------- lifetime
    def close(self) -> None:
        """Release the lock."""
        if self._lock_fd is not None:
            fcntl.flock(self._lock_fd, fcntl.LOCK_UN)
            os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _clean_temporaries(self) -> list[Path]:
        """Remove temporary files of interrupted atomic writes (``.<name>.<random><suffix>``)."""
        removed = []
        for d in (self.root, self.tasks_dir, self.failed_dir, self.corrupt_dir):
            for p in d.glob(".*"):
                if p.is_file():  # (a .lock of older versions goes too)
                    p.unlink()
                    removed.append(p)
        return removed

    # ---------------------------------------------------------------------- manifest
    @property
    def manifest_path(self) -> Path:
        return self.root / "sweep.json"

    def read_manifest(self) -> dict | None:
        if not self.manifest_path.exists():
            return None
        try:
            return json.loads(self.manifest_path.read_text())
        except (OSError, ValueError) as exc:
            raise StoreError(f"{self.manifest_path}: unreadable manifest ({exc}); remove it or "
                             "use force=True") from None

    def write_manifest(self, grid: Grid, function: str) -> None:
        data = {"format": MANIFEST_FORMAT, "sweep_seed": grid.seed, "function": function,
                "parameter_names": list(grid.names), "seed_keys": list(grid.seed_keys),
                "gelgrain_version": __version__,
                "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        old = self.read_manifest() if self.manifest_path.exists() else None
        if old and {k: old.get(k) for k in ("sweep_seed", "function", "seed_keys")} == {
                k: data[k] for k in ("sweep_seed", "function", "seed_keys")}:
            return
        self._write_json(self.manifest_path, data)

    def check_manifest(self, grid: Grid, function: str) -> None:
        """Raise :class:`StoreError` if the store was made by a sweep with another seed,
        function or seed derivation (its results would not be this sweep's)."""
        old = self.read_manifest()
        if old is None:
            return
        mism = []
        if old.get("sweep_seed") != grid.seed:
            mism.append(f"seed {old.get('sweep_seed')} (this sweep: {grid.seed})")
        if old.get("function") != function:
            mism.append(f"function {old.get('function')!r} (this sweep: {function!r})")
        if old.get("seed_keys", list(grid.seed_keys)) != list(grid.seed_keys):
            mism.append(f"seed_keys {old.get('seed_keys')} (this sweep: {list(grid.seed_keys)})")
        if mism:
            raise StoreError(f"store {str(self.root)!r} was made by another sweep: "
                             + "; ".join(mism) + ". Use a new store directory, or force=True "
                             "to recompute everything")

    # ---------------------------------------------------------------------- task files
    def task_path(self, tid: str) -> Path:
        return self.tasks_dir / f"{tid}.json"

    @staticmethod
    def _write_json(path: Path, data: dict) -> None:
        text = json.dumps(data, indent=1, allow_nan=True)  # keeps the rows' column order
        with atomic_write(path) as tmp:
            tmp.write_text(text + "\n")

    def write_task(self, record: dict) -> Path:
        """Write a finished task's record atomically, adding its checksum."""
        rec = {k: v for k, v in record.items() if k != "checksum"}
        rec["format"] = FORMAT
        rec["checksum"] = _checksum(rec)
        path = self.task_path(rec["task_id"])
        self._write_json(path, rec)
        # a worker that sees the store and the client may both get here
        (self.failed_dir / f"{rec['task_id']}.json").unlink(missing_ok=True)
        return path

    def load(self, task: Task) -> tuple[str, dict | str | None]:
        """State of one task in the store.

        Returns:
            ``("missing", None)``, ``("ok", record)`` or ``("invalid", reason)``.
        """
        path = self.task_path(task.id)
        if not path.exists():
            return "missing", None
        try:
            rec = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            return "invalid", f"unreadable JSON ({type(exc).__name__}: {exc})"
        if not isinstance(rec, dict):
            return "invalid", "not a JSON object"
        if rec.get("format") != FORMAT:
            return "invalid", f"format {rec.get('format')!r}; expected {FORMAT!r}"
        if rec.get("checksum") != _checksum(rec):
            return "invalid", "checksum mismatch (file modified or damaged)"
        if rec.get("task_id") != task.id or rec.get("params") != task.params:
            return "invalid", f"holds task {rec.get('task_id')} {rec.get('params')}"
        if rec.get("seed") != task.seed:
            return "invalid", f"seed {rec.get('seed')}; this task's seed is {task.seed}"
        if not isinstance(rec.get("rows"), list):
            return "invalid", "no list of rows"
        return "ok", rec

    def quarantine(self, task: Task) -> Path:
        """Move a task's invalid file to ``corrupt/`` (kept for inspection, never read)."""
        src = self.task_path(task.id)
        dst = self.corrupt_dir / f"{task.id}.{time.strftime('%Y%m%dT%H%M%S')}.{os.getpid()}.json"
        os.replace(src, dst)
        return dst

    def remove(self, task: Task) -> None:
        p = self.task_path(task.id)
        if p.exists():
            p.unlink()

    def write_failure(self, task: Task, error: str, tb: str, attempts: int) -> Path:
        path = self.failed_dir / f"{task.id}.json"
        self._write_json(path, {"task_id": task.id, "params": task.params, "seed": task.seed,
                                "error": error, "traceback": tb, "attempts": attempts,
                                "gelgrain_version": __version__,
                                "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())})
        return path

    # ---------------------------------------------------------------------- tables
    def rows(self, grid: Grid) -> tuple[list[str], list[dict]]:
        """Columns and rows of the consolidated table of ``grid``'s finished tasks.

        Rows are in grid order (then in the order the task returned them): the table does not
        depend on completion order. Columns: ``task_id``, the parameters, ``seed``, then the
        result columns in order of first appearance.
        """
        columns = ["task_id", *grid.names, "seed"]
        extra: dict[str, None] = {}
        out = []
        for task in grid.tasks:
            state, rec = self.load(task)
            if state != "ok":
                continue
            for row in rec["rows"]:
                for k in row:
                    extra.setdefault(k, None)
                out.append({"task_id": task.id, **task.params, "seed": task.seed, **row})
        return columns + list(extra), out

    def write_table(self, grid: Grid, name: str = "results", table=None) -> dict[str, Path | str]:
        """Rebuild ``<name>.csv`` (and ``<name>.parquet`` when pyarrow is importable).

        Args:
            grid (Grid): the sweep's tasks (table order).
            name (str): base file name.
            table: ``(columns, rows)`` from :meth:`rows` if already read.

        Returns:
            dict with ``"csv"`` and, when written, ``"parquet"`` paths (``"parquet_error"``
            holds the reason when pyarrow could not write the table).
        """
        columns, rows = self.rows(grid) if table is None else table
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(columns)
        for r in rows:
            w.writerow([_csv_text(r.get(c)) for c in columns])
        out: dict[str, Path | str] = {"csv": self.root / f"{name}.csv"}
        with atomic_write(out["csv"]) as tmp:
            tmp.write_text(buf.getvalue())
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            return out
        try:
            table = pa.Table.from_pylist([{c: r.get(c) for c in columns} for r in rows])
            path = self.root / f"{name}.parquet"
            with atomic_write(path) as tmp:
                pq.write_table(table, tmp)
            out["parquet"] = path
        except Exception as exc:  # mixed column types: the CSV is complete
            out["parquet_error"] = f"{type(exc).__name__}: {exc}"
        return out


def _csv_text(v) -> str:
    """Text of one CSV cell: exact float repr, empty for None, JSON for lists/dicts."""
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    if isinstance(v, list | dict):
        return canonical_json(v)
    return str(v)


def read_table(path) -> list[dict]:
    """Read a consolidated CSV table back as a list of dicts of strings."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))
