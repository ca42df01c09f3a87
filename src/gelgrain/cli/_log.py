"""The log of a command, written next to its outputs.

Everything the command prints (stdout and stderr, progress included) is kept while it runs and
written at the end, with the command line, times, threads, gelgrain version and exit status, to
``<output folder>/gelgrain-<command>.log`` or ``<output file>.log``; only when the command has
produced that output (a command refused before any work leaves nothing behind).
"""

from __future__ import annotations

import contextlib
import io
import os
import shlex
import sys
import time
from pathlib import Path

#: longest captured text kept in the log (the end of it, progress bars can be long)
MAX_CHARS = 4_000_000


class _Tee(io.TextIOBase):
    def __init__(self, stream, sink: list):
        self._stream = stream
        self._sink = sink

    def write(self, s):
        self._sink.append(s)
        return self._stream.write(s)

    def flush(self):
        self._stream.flush()

    def isatty(self):
        return self._stream.isatty()

    @property
    def encoding(self):
        return getattr(self._stream, "encoding", "utf-8")

    def fileno(self):
        return self._stream.fileno()


def log_path(args) -> tuple[Path, Path] | None:
    """``(log file, the output it belongs to)`` of ``args.command``, or None (no output)."""
    cmd = args.command
    folder = {"labdata": "out", "slump": "out", "compress": "out", "shear": "out", "rate": "out",
              "experiment": "out", "sweep": "store", "export-lammps": "directory"}.get(cmd)
    if folder is not None:
        out = Path(getattr(args, folder))
        return out / f"gelgrain-{cmd}.log", out
    if cmd == "reproduce":
        from .reproduce import resolve

        try:
            out = Path(resolve(args)["out"])
        except Exception:  # the command has reported the problem already
            return None
        return out / "gelgrain-reproduce.log", out
    if cmd in ("pack", "elasticity", "coat", "rigidity"):
        out = getattr(args, "out", None)
        if out is None and cmd in ("coat", "rigidity"):
            src = Path(args.packing)
            out = src.with_name(f"{src.stem}_alpha{args.alpha:g}.gsd" if cmd == "coat" else
                                f"{src.stem}_rigidity.gsd")
        return None if out is None else (Path(f"{out}.log"), Path(out))
    return None


@contextlib.contextmanager
def run_log(args, argv):
    """Capture the command's output; afterwards write its log beside its output: after a
    success, or after a failure that created the output (a refused command leaves nothing)."""
    from .._version import __version__

    where = log_path(args)
    existed = where is not None and where[1].exists()
    sink: list[str] = []
    t0 = time.time()
    status = {"rc": None}
    old_out, old_err = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _Tee(old_out, sink), _Tee(old_err, sink)
    try:
        yield status
    finally:
        sys.stdout, sys.stderr = old_out, old_err
        if where is not None and where[1].exists() and (status["rc"] == 0 or not existed):
            _write(where[0], argv, args, t0, status["rc"], "".join(sink), __version__)


def _write(path: Path, argv, args, t0, rc, text, version) -> None:
    from ..io.atomic import atomic_write

    def utc(t):
        return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(t))

    if len(text) > MAX_CHARS:
        text = "[... earlier output cut ...]\n" + text[-MAX_CHARS:]
    threads = getattr(args, "threads", None)
    head = [f"# gelgrain {version}",
            "# command: gelgrain " + " ".join(shlex.quote(a) for a in argv),
            f"# cwd: {os.getcwd()}",
            f"# started: {utc(t0)}  finished: {utc(time.time())}  "
            f"({time.time() - t0:.1f} s)",
            f"# threads: {threads if threads is not None else 'default'}",
            f"# exit status: {rc}", ""]
    try:
        with atomic_write(path) as tmp:
            tmp.write_text("\n".join(head) + text.replace("\r", "\n"))
    except OSError as exc:  # the log is an extra: never fail the command for it
        print(f"(could not write the log {path}: {exc})", file=sys.stderr)
