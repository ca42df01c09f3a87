"""Output paths checked before any work starts.

A command that would fail at its end because ``--out`` names a directory, an empty string, a
path below a plain file or a place nobody may write, fails at once instead, naming the user's
path (never an internal temporary file); an output that would replace one of the command's
inputs is refused.
"""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path

__all__ = ["check_inside", "check_not_input", "check_output_dir", "check_output_file"]


def _text(path) -> str:
    return repr(str(path))


def _nonempty(path, option: str) -> Path:
    if path is None or str(path).strip() == "":
        raise ValueError(f"{option}: got {_text('' if path is None else path)}; expected a path")
    return Path(path)


def _existing_ancestor(path: Path, option: str, user) -> Path:
    """The deepest existing folder above ``path`` (a plain file there is an error)."""
    p = path.absolute().parent
    while not p.exists():
        p = p.parent
    if not p.is_dir():
        raise ValueError(f"{option}: {_text(user)} lies below {_text(p)}, which is a file, not "
                         "a folder")
    return p


def _check_writable(folder: Path, option: str, user) -> None:
    """Create and remove a probe file in ``folder`` (permission bits alone miss /proc, read-only
    mounts and root)."""
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".gelgrain-probe.")
    except OSError as exc:
        why = os.strerror(exc.errno) if exc.errno else str(exc)
        if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
            why = f"no permission to write in {_text(folder)} ({why})"
        else:
            why = f"{_text(folder)} does not accept new files ({why})"
        raise PermissionError(f"{option}: cannot write {_text(user)}: {why}") from None
    os.close(fd)
    os.unlink(probe)


def check_output_file(path, option: str, inputs=()) -> Path:
    """Check that a file can be written at ``path``; returns it as a Path.

    Args:
        path: the output file the user asked for.
        option (str): the option or argument name used in messages (``"--out"``).
        inputs: input files of the command, which ``path`` must not be.

    Raises:
        ValueError: empty path, an existing folder, a path below a plain file, or one of
            ``inputs``.
        PermissionError: the folder that would hold the file cannot be written.
    """
    p = _nonempty(path, option)
    if p.is_dir():
        raise ValueError(f"{option}: {_text(path)} is a folder; expected a file name")
    if p.exists() and not p.is_file():
        raise ValueError(f"{option}: {_text(path)} exists and is not a regular file")
    check_not_input(p, option, inputs)
    _check_writable(_existing_ancestor(p, option, path) if not p.parent.is_dir()
                    else p.absolute().parent, option, path)
    return p


def check_output_dir(path, option: str, inputs=()) -> Path:
    """Check that ``path`` is, or can be created as, a writable folder; returns it as a Path.

    Raises:
        ValueError: empty path, an existing plain file, a path below a plain file, or a folder
            that is one of ``inputs``.
        PermissionError: the folder (or the one that would hold it) cannot be written.
    """
    p = _nonempty(path, option)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{option}: {_text(path)} is a file; expected a folder")
    check_not_input(p, option, inputs)
    _check_writable(p if p.is_dir() else _existing_ancestor(p, option, path), option, path)
    return p


def _same(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_not_input(path, option: str, inputs=()) -> None:
    """Refuse an output ``path`` that is one of the command's ``inputs`` (same file, by inode
    or by resolved path)."""
    p = Path(path)
    for inp in inputs:
        if inp is None:
            continue
        q = Path(inp)
        if _same(p, q) or p.resolve() == q.resolve():
            raise ValueError(f"{option}: {_text(path)} is the input {_text(inp)}; refusing to "
                             "overwrite an input, choose another output")


def check_inside(path, roots, what: str) -> Path:
    """Refuse a ``path`` that resolves (symbolic links and ``..`` followed) outside every folder
    of ``roots``: a list of input files names files of one folder, not of the whole machine.

    Args:
        path: the path to check.
        roots: folders the path may lie in.
        what (str): where the path came from, for the message (``"manifest line 3"``).

    Returns:
        Path: the resolved path.
    """
    p = Path(path).resolve()
    for r in roots:
        r = Path(r).resolve()
        if p == r or r in p.parents:
            return p
    shown = ", ".join(repr(str(r)) for r in roots)
    raise PermissionError(f"{what}: {str(path)!r} lies outside the data folder ({shown}); "
                          "recordings are read from there only (allow another folder "
                          "explicitly with --allow-folder)")
