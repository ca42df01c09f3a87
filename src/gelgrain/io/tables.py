"""CSV tables: dict rows, optional ``# key: value`` header lines, written atomically."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from .._version import __version__
from .atomic import atomic_write


def write_csv(path, rows, columns=None, *, header: dict | None = None,
              float_format: str | None = None, nonfinite: str | None = None) -> Path:
    """Write dict ``rows`` as a CSV table (atomically: a temporary file, then a rename).

    Args:
        path: the file.
        rows (list of dict): one dict per line.
        columns (sequence of str): the columns, in order; keys outside them are left out
            (default: the keys of the first row).
        header (dict): recorded as ``# key: <JSON value>`` lines before the column names,
            after ``# gelgrain_version: ...`` (what made the table: command, parameters, seed);
            None writes no comment lines (plain CSV).
        float_format (str): format spec of float cells (e.g. ``".6g"``; default: ``repr``,
            exact).
        nonfinite (str): the cell of a NaN or infinite float (default: as formatted, e.g.
            ``nan``); None values are always empty cells.

    Returns:
        Path: ``path``.
    """
    path = Path(path)
    if columns is None:
        columns = list(dict.fromkeys(k for r in rows for k in r))
    with atomic_write(path) as tmp, open(tmp, "w", newline="") as fh:
        if header is not None:
            for k, v in {"gelgrain_version": __version__, **header}.items():
                fh.write(f"# {k}: {json.dumps(v, default=str)}\n")
        w = csv.DictWriter(fh, fieldnames=list(columns), extrasaction="ignore",
                           lineterminator="\n")
        w.writeheader()
        for r in rows:
            if float_format is not None or nonfinite is not None:
                r = {k: (_float_cell(v, float_format, nonfinite) if isinstance(v, float) else v)
                     for k, v in r.items()}
            w.writerow(r)
    return path


def read_csv(path) -> tuple[dict, list[dict]]:
    """Read a table of :func:`write_csv`: (its ``# key: value`` header lines as a dict of
    JSON values, its rows as dicts of strings)."""
    hdr, lines = {}, []
    with open(path, newline="") as fh:
        for line in fh:
            if line.startswith("# "):
                k, v = line[2:].split(": ", 1)
                hdr[k] = json.loads(v)
            else:
                lines.append(line)
    return hdr, list(csv.DictReader(lines))


def _float_cell(v: float, float_format, nonfinite):
    if nonfinite is not None and not math.isfinite(v):
        return nonfinite
    return v if float_format is None else format(v, float_format)
