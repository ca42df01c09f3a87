"""Atomic file output: write to a temporary file next to the target, then rename.

No output file is ever left half-written: a crash leaves either the old file or none.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path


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
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
