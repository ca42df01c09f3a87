"""The options of ``gelgrain experiment``: defaults, validation, and the TOML file written
next to the results (``config.toml``) and read back with ``--config``.

The file has three tables:

* ``[experiment]``: the grid (mass fractions, seeds, speeds...), the sample size and the
  settings of the tests (see :data:`DEFAULTS` for every key and its meaning);
* ``[model]``: the model parameters, passed through as
  ``gelgrain.mechanics.MechanicsParams(**table)`` (its scalar fields at their defaults;
  ``tau`` and ``seed`` are set per task: no lifetime or ``bond_tau``, and the run's seed);
* ``[lab]``: the numbers of the reduced-to-laboratory unit map (:mod:`.units`).

Python's :mod:`tomllib` reads the file; :func:`to_toml` writes it (flat tables of numbers,
strings, booleans and lists of those are all it needs, so no TOML package is added).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

from ..._version import __version__

__all__ = ["DEFAULTS", "HELP", "LAB_DEFAULTS", "ConfigError", "model_defaults", "read_config",
           "resolve", "to_toml", "write_config"]

#: the mass fractions the paper's experiments quote their thresholds between
PAPER_ALPHAS = (0.0, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0)

#: the ``[experiment]`` table at its defaults (see :data:`HELP`). The size: per-task CPU times
#: at n = 600 on the frictional engine (one core each; 2026-12-24, 2-core EPYC VM) are about
#: 10 s per slump (its bulk packing included), 28 s per held compression, 6 s per rate
#: compression and per shear, 0.02 s per rigidity measure: the 153 tasks cost about 1490 CPU
#: seconds, 12-13 minutes on 2 cores plus numba's first compilation, about the 15 minutes
#: asked for
DEFAULTS = {
    "n": 600,
    "shape": "cylinder",
    "mixture": "experiment",
    "seeds": [1, 2, 3],
    "alphas": list(PAPER_ALPHAS),
    "slump_duration": 15.0,
    "speeds": [1e-4, 3e-4, 1e-3, 3e-3, 1e-2],
    "rate_alphas": [0.4, 0.5, 0.6, 0.8, 1.0],
    "rate_seeds": 1,
    "bond_tau": 1000.0,
    "max_strain": 0.15,
    "shear_rate": 1e-4,
    "hold_time": 1000.0,
    "still_ratio": 0.01,
    "view_alphas": [0.0, 0.3, 0.5],
    "stress_alphas": [0.4, 0.6, 0.8, 1.0],
    "sizes": [],
    "rigidity": True,
}

HELP = {
    "n": "grains per sample (the finite-size line adds `sizes`)",
    "shape": "sample shape, cylinder or block",
    "mixture": "mixture of the samples: experiment (the paper's two sands) or a TOML file",
    "seeds": "seeds of the bulk packings and draws; every point runs once per seed",
    "alphas": "coated mass fractions of the slump, compression and shear tests",
    "slump_duration": "slump run length in gravity times",
    "speeds": "plate speeds [<d>/t] of the rate test; the slowest is the speed of "
              "every other compression",
    "rate_alphas": "mass fractions of the rate test (E1: 0.4-0.5, E2: 0.6-1.0)",
    "rate_seeds": "the rate test runs on the first this many seeds",
    "bond_tau": "the finite bond lifetime [t] compared with none in the rate test",
    "max_strain": "final strain of compression and shear",
    "shear_rate": "shear rate [1/t]",
    "hold_time": "time the plates are held still after the loading [t]",
    "still_ratio": "a held sample stands still when its creep speed is below this fraction "
                   "of the loading speed",
    "view_alphas": "mass fractions of the side views of figure 1",
    "stress_alphas": "mass fractions of the stress-strain curves of figure 2",
    "sizes": "extra sample sizes of the finite-size line (slump and compression only; [] "
             "skips it)",
    "rigidity": "measure connectivity, the >= 6 proxy and the pebble games on the bulk "
                "packings of every seed and alpha",
}

#: the ``[lab]`` table: what fixes the reduced-to-laboratory units (:mod:`.units`)
LAB_DEFAULTS = {
    "gravity_m_s2": 9.81,
}

LAB_HELP = {
    "gravity_m_s2": "acceleration of gravity [m/s^2]",
}

#: model fields set per task, not in the ``[model]`` table
PER_TASK = ("tau", "seed")


class ConfigError(ValueError):
    """A bad key or value of the configuration (the message names it)."""


def model_defaults() -> dict:
    """The scalar fields of :class:`gelgrain.mechanics.MechanicsParams` at their defaults,
    without the per-task ``tau`` and ``seed``."""
    from ...mechanics import MechanicsParams

    d = MechanicsParams().as_dict()
    return {k: v for k, v in d.items() if k not in PER_TASK
            and isinstance(v, (bool, int, float, str)) and v is not None}


def _model_fields() -> tuple:
    from ...mechanics import MechanicsParams

    return tuple(f.name for f in dataclasses.fields(MechanicsParams))


# ----------------------------------------------------------------------------- validation
def _where(table, key):
    return f"[{table}] {key}"


def _number(v, where, low=None, open_=False, integer=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"{where}: got {v!r}; expected a number")
    if integer and int(v) != v:
        raise ConfigError(f"{where}: got {v!r}; expected an integer")
    if not math.isfinite(v):
        raise ConfigError(f"{where}: got {v!r}; expected a finite number")
    if low is not None and (v < low or (open_ and v == low)):
        raise ConfigError(f"{where}: got {v!r}; expected a number {'>' if open_ else '>='} "
                          f"{low:g}")
    return int(v) if integer else float(v)


def _list(v, where, item, nonempty=True):
    if not isinstance(v, (list, tuple)):
        raise ConfigError(f"{where}: got {v!r}; expected a list")
    if nonempty and not v:
        raise ConfigError(f"{where}: empty; expected at least one value")
    return [item(x, f"{where}[{k}]") for k, x in enumerate(v)]


def _fraction(v, where):
    x = _number(v, where)
    if not 0.0 <= x <= 1.0:
        raise ConfigError(f"{where}: got {v!r}; expected a mass fraction in [0, 1]")
    return x


def _check_experiment(e: dict) -> dict:
    from ...mechanics.samples import MIN_GRAINS, SHAPES

    out = dict(e)
    out["n"] = _number(e["n"], _where("experiment", "n"), MIN_GRAINS, integer=True)
    if e["shape"] not in SHAPES:
        raise ConfigError(f"[experiment] shape: got {e['shape']!r}; expected one of {SHAPES}")
    if not isinstance(e["mixture"], str):
        raise ConfigError(f"[experiment] mixture: got {e['mixture']!r}; expected a name or a "
                          "TOML file")
    from ...mixture import get_mixture

    try:
        mix = get_mixture(e["mixture"])
    except (OSError, ValueError, TypeError, KeyError) as exc:
        raise ConfigError(f"[experiment] mixture: {exc}") from None
    if mix.equal_sizes:
        raise ConfigError(f"[experiment] mixture: {e['mixture']!r} has equal size "
                          "distributions; the experiment runs a mixture whose species have "
                          "their own sizes (e.g. 'experiment')")
    seeds = _list(e["seeds"], "[experiment] seeds",
                  lambda x, w: _number(x, w, 0, integer=True))
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"[experiment] seeds: got {seeds}; expected distinct seeds")
    out["seeds"] = seeds
    for key in ("alphas", "rate_alphas", "view_alphas", "stress_alphas"):
        vals = _list(e[key], _where("experiment", key), _fraction)
        if len(set(vals)) != len(vals):
            raise ConfigError(f"[experiment] {key}: got {vals}; expected distinct values")
        out[key] = sorted(vals)
    if len(out["alphas"]) < 2:
        raise ConfigError(f"[experiment] alphas: got {out['alphas']}; a threshold needs at "
                          "least 2 mass fractions")
    for key in ("view_alphas", "stress_alphas"):
        bad = [a for a in out[key] if not any(math.isclose(a, b) for b in out["alphas"])]
        if bad:
            raise ConfigError(f"[experiment] {key}: {bad} not in alphas {out['alphas']}")
    speeds = _list(e["speeds"], "[experiment] speeds", lambda x, w: _number(x, w, 0.0, True))
    if len(set(speeds)) < 4:
        raise ConfigError(f"[experiment] speeds: got {speeds}; the v_t fit needs at least 4 "
                          "distinct speeds")
    speeds = sorted(speeds)
    if speeds[-1] < 100 * speeds[0] * (1 - 1e-9):
        raise ConfigError(f"[experiment] speeds: got {speeds}; expected at least two decades "
                          "(fastest >= 100 x slowest)")
    out["speeds"] = speeds
    out["rate_seeds"] = _number(e["rate_seeds"], "[experiment] rate_seeds", 1, integer=True)
    if out["rate_seeds"] > len(seeds):
        raise ConfigError(f"[experiment] rate_seeds: got {out['rate_seeds']}; expected at most "
                          f"the {len(seeds)} seeds")
    for key, low, open_ in (("slump_duration", 0.0, True), ("bond_tau", 0.0, True),
                            ("shear_rate", 0.0, True), ("hold_time", 0.0, False),
                            ("still_ratio", 0.0, True)):
        out[key] = _number(e[key], _where("experiment", key), low, open_)
    ms = _number(e["max_strain"], "[experiment] max_strain", 0.0, True)
    if ms >= 1.0:
        raise ConfigError(f"[experiment] max_strain: got {ms}; expected a strain in (0, 1)")
    out["max_strain"] = ms
    out["sizes"] = _list(e["sizes"], "[experiment] sizes",
                         lambda x, w: _number(x, w, MIN_GRAINS, integer=True), nonempty=False)
    if out["sizes"] and len(set(out["sizes"]) | {out["n"]}) < 3:
        raise ConfigError(f"[experiment] sizes: got {out['sizes']} with n = {out['n']}; the "
                          "finite-size line needs three distinct sizes (n and two more)")
    if not isinstance(e["rigidity"], bool):
        raise ConfigError(f"[experiment] rigidity: got {e['rigidity']!r}; expected true or "
                          "false")
    return out


def _check_model(m: dict) -> dict:
    from ...mechanics import MechanicsParams

    fields = _model_fields()
    for k in m:
        if k in PER_TASK:
            raise ConfigError(f"[model] {k}: set per task (tau: none, or [experiment] "
                              "bond_tau in the rate test; seed: [experiment] seeds); remove "
                              "it from [model]")
        if k not in fields:
            raise ConfigError(f"[model] {k}: unknown key; expected some of "
                              f"{sorted(set(fields) - set(PER_TASK))}")
    try:
        MechanicsParams(**m)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"[model]: {exc}") from None
    g = m.get("gravity", MechanicsParams().gravity)
    if not g > 0:
        raise ConfigError(f"[model] gravity: got {g!r}; expected > 0 (the slump test "
                          "releases the samples under gravity)")
    return dict(m)


def _check_lab(lab: dict) -> dict:
    return {k: _number(v, _where("lab", k), 0.0, True) for k, v in lab.items()}


def _merge(table: str, defaults: dict, given: dict) -> dict:
    bad = sorted(set(given) - set(defaults))
    if bad:
        raise ConfigError(f"[{table}] {bad[0]}: unknown key; expected some of "
                          f"{sorted(defaults)}")
    return {**defaults, **given}


def resolve(given: dict | None = None, **overrides) -> dict:
    """The full, checked configuration.

    Args:
        given (dict): a configuration as read from TOML (tables ``experiment``, ``model``,
            ``lab``; each optional, missing keys take their defaults).
        **overrides: keys of ``[experiment]`` that win over ``given`` (the command-line
            flags; None values are ignored).

    Returns:
        dict with the three tables, checked.

    Raises:
        ConfigError: an unknown table or key, or a bad value (the message names it).
    """
    given = dict(given or {})
    bad = sorted(set(given) - {"experiment", "model", "lab"})
    if bad:
        raise ConfigError(f"[{bad[0]}]: unknown table; expected [experiment], [model], [lab]")
    for t in ("experiment", "model", "lab"):
        if not isinstance(given.get(t, {}), dict):
            raise ConfigError(f"{t}: expected a table [{t}]")
    e = _merge("experiment", DEFAULTS, given.get("experiment", {}))
    e.update({k: v for k, v in overrides.items() if v is not None})
    m = {**model_defaults(), **given.get("model", {})}
    lab = _merge("lab", LAB_DEFAULTS, given.get("lab", {}))
    return {"experiment": _check_experiment(e), "model": _check_model(m),
            "lab": _check_lab(lab)}


# ----------------------------------------------------------------------------- TOML
def _toml_value(v, where) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ConfigError(f"{where}: got {v!r}; TOML holds finite numbers here")
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x, where) for x in v) + "]"
    raise ConfigError(f"{where}: got {v!r} of type {type(v).__name__}; expected a number, "
                      "string, boolean or list")


def to_toml(cfg: dict, comments: bool = True) -> str:
    """TOML text of a configuration of flat tables (values: numbers, strings, booleans and
    lists of those); each key preceded by its help as a comment when known."""
    helps = {"experiment": HELP, "lab": LAB_HELP}
    lines = [f"# gelgrain {__version__}: configuration of `gelgrain experiment` (read it back "
             "with --config)"]
    for table, vals in cfg.items():
        lines.append("")
        if table == "model":
            lines.append("# passed through as gelgrain.mechanics.MechanicsParams(**model); "
                         "tau and seed are set per task")
        lines.append(f"[{table}]")
        for k, v in vals.items():
            if comments and k in helps.get(table, {}):
                lines.append(f"# {helps[table][k]}")
            lines.append(f"{k} = {_toml_value(v, f'[{table}] {k}')}")
    return "\n".join(lines) + "\n"


def read_config(path) -> dict:
    """The tables of a TOML configuration file (not yet checked: see :func:`resolve`)."""
    p = Path(path)
    if p.is_dir():
        raise IsADirectoryError(f"--config: {str(path)!r} is a folder; expected a TOML file")
    try:
        with open(p, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise FileNotFoundError(f"--config: {str(path)!r} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"--config: {path} is not valid TOML ({exc})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"--config: {path} is not a text file; expected TOML") from None


def write_config(path, cfg: dict) -> Path:
    """Write ``cfg`` as TOML (atomically)."""
    from ...io.atomic import atomic_write

    path = Path(path)
    text = to_toml(cfg)
    with atomic_write(path) as tmp:
        Path(tmp).write_text(text)
    return path
