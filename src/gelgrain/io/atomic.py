"""Atomic file output: write to a temporary file next to the target, then rename.

No output file is ever left half-written: a crash leaves either the old file or none. The
finished file gets the permissions ``open`` would give it (``0o666`` less the umask for a new
file, the old file's mode when one is replaced), not ``mkstemp``'s private ``0o600``: on a
shared machine a colleague must be able to read the results.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from pathlib import Path


def current_umask() -> int:
    """The process's umask, read without changing it where Linux allows (``/proc``)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # no read-only query elsewhere: set and restore at once
    os.umask(mask)
    return mask


def output_mode(path) -> int:
    """Permission bits ``open(path, "w")`` would leave ``path`` with."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        return 0o666 & ~current_umask()


@contextlib.contextmanager
def atomic_write(path, suffix: str | None = None):
    """Yield a temporary path; on success it is renamed to ``path`` (atomic on POSIX).

    Args:
        path: final file path.
        suffix (str): suffix of the temporary file (defaults to the final suffix, so libraries
            that look at the extension still work).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.",
                               suffix=suffix or path.suffix or ".tmp")
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        # after the writer: a library may have recreated the temporary file
        os.chmod(tmp, output_mode(path))
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
