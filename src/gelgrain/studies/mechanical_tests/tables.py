"""Tables of the simulated tests: the ``# key: value`` header every table carries, the long
tables of the recorded curves and the summary rows (written with
:func:`gelgrain.io.tables.write_csv`)."""

from __future__ import annotations

__all__ = ["alpha_label", "expand", "header", "summary"]


def header(opts: dict, **extra) -> dict:
    """``# key: value`` header of every table: command, parameters, seed, mixture, fraction."""
    h = {"command": f"gelgrain {opts['command']}", "params": opts["params"], "n": opts["n"],
         "shape": opts["shape"], "seed": opts["seed"], "mixture": opts["mixture_name"],
         "fraction": opts["fraction"],
         "alpha_columns": f"alpha_{opts['fraction']} = the coated fraction requested "
                          f"({opts['fraction']} fraction); alpha_number = its number fraction "
                          "(Mixture.convert); n_coated = round(alpha_number N) coated grains "
                          "(replacement) or the carved count (species drawn before packing); "
                          "realised_* = fractions of the sample's grains"}
    if opts.get("protocol"):
        h["protocol"] = opts["protocol"]
    h.update(extra)
    return h


def alpha_label(fraction: str) -> str:
    """Label of an alpha axis naming its fraction basis, e.g. ``"alpha (mass fraction)"``."""
    return f"alpha ({fraction} fraction)"


def expand(rows: list, akey: str, columns: tuple, keep=("alpha",)) -> list:
    """Long table of the list columns ``columns`` of ``rows`` (one line per record), each line
    carrying the row's ``akey`` (and the point keys in ``keep`` when present)."""
    out = []
    for r in rows:
        base = {akey: r[akey], "alpha_number": r["alpha_number"],
                **{k: r[k] for k in keep if k in r and k != "alpha"}}
        for vals in zip(*(r[c] for c in columns), strict=True):
            out.append({**base, **dict(zip(columns, vals, strict=True))})
    return out


def summary(rows: list, drop: tuple) -> list:
    """Rows without the list columns ``drop`` (and without the internal ``alpha`` point key)."""
    return [{k: v for k, v in r.items() if k not in drop and k != "alpha"} for r in rows]
