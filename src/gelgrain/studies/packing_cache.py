"""Packings cached as GSD files, reused only when they were made with every parameter that a
study would make them with now.

A cached packing records what made it (:func:`gelgrain.protocols.paper_protocol` writes its
protocol, parameters and seed into the metadata); :func:`made_with` compares that record with
the parameters the protocol would record for this call (:func:`protocol_parameters`: its
current defaults, e.g. the FIRE variant, plus the call's own values), so a file made with other
settings, or by a gelgrain whose protocol defaults differ, is not reused.
"""

from __future__ import annotations

import inspect
import math
import warnings
from pathlib import Path

from ..io.gsd import read_packing, write_packing
from ..packing import Packing


def protocol_parameters(n: int, **kwargs) -> dict:
    """The ``parameters`` :func:`gelgrain.protocols.paper_protocol` records for a call with
    ``n`` grains and the keyword arguments ``kwargs`` (its current defaults for the rest)."""
    from ..protocols import paper_protocol

    exp = {k: v.default for k, v in inspect.signature(paper_protocol).parameters.items()
           if v.default is not inspect.Parameter.empty
           and isinstance(v.default, (int, float, str))}
    exp.update(kwargs)
    exp["n"] = int(n)
    return exp


def _same(a, b) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return math.isclose(a, b)
    return a == b


def made_with(p: Packing, expected: dict, seed, required=("n",), extra: dict | None = None
              ) -> bool:
    """True if ``p`` was made by the paper protocol with seed ``seed`` and the parameters
    ``expected`` (from :func:`protocol_parameters`).

    Args:
        required: parameters the packing's record must hold (the others are compared where it
            holds them, so a record written before a parameter existed still matches).
        extra (dict): further metadata entries the packing must carry with these values (e.g.
            the recipe of a cached bulk).
    """
    m = p.metadata
    pp = m.get("parameters", {})
    if m.get("protocol") != "paper" or m.get("seed") != seed or p.n != expected["n"]:
        return False
    if not all(k in pp and _same(pp[k], expected[k]) for k in required):
        return False
    if not all(_same(pp[k], v) for k, v in expected.items() if k in pp):
        return False
    return all(m.get(k) == v for k, v in (extra or {}).items())


def cached(path, make, expected: dict, seed, required=("n",), extra: dict | None = None
           ) -> tuple[Packing, bool]:
    """The packing at ``path`` if it was made with ``expected`` and ``seed`` (:func:`made_with`),
    otherwise ``make()`` written there (atomically) and read back, so the bits are the same
    whether made now or read from the cache.

    Returns:
        (packing, reused)

    Raises:
        ValueError: the file exists but is not a readable GSD file.
    """
    path = Path(path)
    if path.exists():
        try:
            p = read_packing(path)
        except ValueError as exc:
            raise ValueError(f"{path}: cannot reuse this packing ({exc}); delete the file "
                             "or choose another --out") from exc
        if made_with(p, expected, seed, required, extra):
            return p, True
        warnings.warn(f"{path}: metadata does not match the parameters of this run; "
                      "regenerating it", stacklevel=2)
    p = make()
    p.metadata.update(extra or {})
    write_packing(path, p)
    return read_packing(path), False
