"""Formatting shared by the ``report.md`` writers of the studies."""

from __future__ import annotations

import math
from pathlib import Path

from ..io.atomic import atomic_write


def fmt(v) -> str:
    """A number (3 decimals), a ``(mean, std)`` pair as ``mean ± std``, or ``n/a`` for None."""
    if v is None:
        return "n/a"
    if isinstance(v, tuple):
        return f"{v[0]:.3f} ± {v[1]:.3f}"
    return f"{v:.3f}"


def value_at(table, alpha, key):
    """``(mean, std)`` of ``key`` in the row of ``table`` at ``alpha`` (None if absent)."""
    for r in table:
        if math.isclose(r["alpha"], alpha):
            return r[f"{key}_mean"], r[f"{key}_std"]
    return None


def write_markdown(path, lines) -> None:
    """Write ``lines`` as one Markdown file (atomically)."""
    with atomic_write(path) as tmp:
        Path(tmp).write_text("\n".join(lines) + "\n")
