"""Parameter grids, tasks with stable ids, and seeds independent of scheduling.

A :class:`Grid` turns a parameter specification into independent :class:`Task` objects. Each
task has

* ``id``: the first 16 hex digits of the SHA-256 of its parameters as canonical JSON (sorted
  keys, shortest float repr), so the same parameters always give the same id, whatever the
  grid's order or size;
* ``seed``: from ``numpy.random.SeedSequence(entropy=sweep_seed, spawn_key=H)`` where ``H`` is
  four 32-bit words of the SHA-256 of the parameters named in ``seed_keys`` (all by default).
  A result depends on the sweep seed and its own parameters only: not on the order tasks run
  in, on the worker count or on which other tasks are in the grid.

A study declares its parameters (names, validators, defaults); a bad grid (empty, unknown or
missing names, values out of range, duplicated tasks) raises :class:`GridError` before anything
runs.
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from itertools import product
from typing import Any

import numpy as np

from .._validate import check_int, check_real

_MISSING = object()


class GridError(ValueError):
    """A parameter grid that cannot run (raised before any task starts)."""


# ----------------------------------------------------------------------------- canonical JSON
def _plain(value, where: str):
    """Convert a parameter value to plain JSON data (numpy scalars and arrays included)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        v = float(value)
        if not math.isfinite(v):
            raise GridError(f"{where}: got {v}; expected a finite number")
        return v
    if isinstance(value, list | tuple):
        return [_plain(v, where) for v in value]
    raise GridError(f"{where}: got {value!r} of type {type(value).__name__}; expected a number, "
                    "string, bool, None or a list of those (values must be JSON data)")


def canonical_json(obj) -> str:
    """Canonical JSON text (sorted keys, no spaces) used for ids, seeds and checksums."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def _digest(obj) -> bytes:
    return hashlib.sha256(canonical_json(obj).encode()).digest()


def task_id(params: Mapping) -> str:
    """Stable id of a parameter dict: 16 hex digits of SHA-256 of its canonical JSON."""
    return _digest(dict(params)).hex()[:16]


def seed_sequence(sweep_seed: int, params: Mapping) -> np.random.SeedSequence:
    """SeedSequence of one task from the sweep seed and a stable hash of ``params``."""
    words = np.frombuffer(_digest(dict(params))[:16], dtype="<u4")
    return np.random.SeedSequence(entropy=int(sweep_seed), spawn_key=tuple(int(w) for w in words))


def seed_of(sweep_seed: int, params: Mapping) -> int:
    """Integer seed in [0, 2^63) of one task (fits an int64; pass it to any gelgrain seed=)."""
    return int(seed_sequence(sweep_seed, params).generate_state(1, np.uint64)[0] >> np.uint64(1))


# ----------------------------------------------------------------------------- validators
def real(low=None, high=None, *, low_open: bool = False, high_open: bool = False) -> Callable:
    """Validator: a finite real number in the given bounds (returned as float).

    Example::

        >>> Parameter("alpha", real(0.0, 1.0)).validate(0.5)
        0.5
    """
    def check(value, name):
        return check_real(value, name, low=low, high=high, low_open=low_open, high_open=high_open)

    check.__doc__ = f"real in {'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"
    return check


def integer(low=None, high=None) -> Callable:
    """Validator: an integer in [low, high] (returned as int)."""
    def check(value, name):
        return check_int(value, name, low=low, high=high)

    check.__doc__ = f"integer in [{low}, {high}]"
    return check


def choice(*options) -> Callable:
    """Validator: one of ``options``."""
    def check(value, name):
        if isinstance(value, np.generic):
            value = value.item()
        if value not in options or (isinstance(value, bool) and not any(
                isinstance(o, bool) for o in options)):
            raise ValueError(f"{name}: got {value!r}; expected one of {list(options)}")
        return value

    check.__doc__ = f"one of {list(options)}"
    return check


def anything(value, name):
    """Validator accepting any JSON value."""
    return value


@dataclass(frozen=True)
class Parameter:
    """A sweep parameter a study accepts.

    Args:
        name (str): parameter name.
        validator (callable): ``validator(value, name) -> value`` returning the normalised
            value or raising ``ValueError``/``TypeError``; see :func:`real`, :func:`integer`,
            :func:`choice`.
        default: value used when a grid does not give the parameter (no default: required).
        doc (str): description with its dimension, e.g. ``"coated fraction [dimensionless]"``.
    """

    name: str
    validator: Callable = anything
    default: Any = _MISSING
    doc: str = ""

    @property
    def required(self) -> bool:
        return self.default is _MISSING

    def validate(self, value):
        return self.validator(value, self.name)


def _as_parameters(parameters) -> dict[str, Parameter] | None:
    if parameters is None:
        return None
    out: dict[str, Parameter] = {}
    items = parameters.items() if isinstance(parameters, Mapping) else [
        (p.name, p) for p in parameters]
    for name, p in items:
        if isinstance(p, Parameter):
            if p.name != name:
                raise GridError(f"parameters: key {name!r} holds Parameter {p.name!r}")
        elif callable(p):
            p = Parameter(name, p)
        else:
            raise GridError(f"parameters[{name!r}]: got {p!r}; expected a Parameter or a "
                            "validator callable")
        out[name] = p
    return out


# ----------------------------------------------------------------------------- tasks and grids
@dataclass(frozen=True)
class Task:
    """One independent unit of a sweep.

    Attributes:
        id (str): stable id from the parameters (16 hex digits).
        index (int): position in the grid (table order).
        params (dict): parameter values (plain JSON data).
        seed (int): the task's seed in [0, 2^63).
        sweep_seed (int): the sweep's seed.
        seed_params (dict): the parameters the seed was derived from.
    """

    id: str
    index: int
    params: dict
    seed: int
    sweep_seed: int
    seed_params: dict = field(repr=False)

    @property
    def seed_sequence(self) -> np.random.SeedSequence:
        """The task's SeedSequence (spawn children from it for several streams)."""
        return seed_sequence(self.sweep_seed, self.seed_params)

    def rng(self) -> np.random.Generator:
        """A fresh ``numpy.random.Generator`` seeded from the task's SeedSequence."""
        return np.random.default_rng(self.seed_sequence)


class Grid:
    """A parameter grid: the tasks of a sweep.

    Args:
        spec: either a dict ``{name: [values...]}`` (the Cartesian product, the last name
            varying fastest) or a list of dicts (explicit tasks).
        parameters: the study's declared parameters: a dict ``{name: validator or
            Parameter}`` or a list of :class:`Parameter`. Unknown names are rejected, missing
            ones take their default (or are rejected if required), every value is validated.
            ``None`` accepts any names (values must still be JSON data).
        seed (int): the sweep seed, >= 0.
        seed_keys (sequence of str): parameters the task seeds derive from (default all).
            E.g. ``seed_keys=("config",)`` gives every alpha of one configuration the same
            seed, so the same packing.

    Raises:
        GridError: empty grid or axis, unknown/missing names, invalid values, duplicate tasks.

    Example::

        >>> g = Grid({"alpha": [0.0, 0.5], "config": [0, 1, 2]},
        ...          parameters={"alpha": real(0, 1), "config": integer(0)}, seed=7)
        >>> len(g), g.names
        (6, ('alpha', 'config'))
        >>> g.tasks[1].params
        {'alpha': 0.0, 'config': 1}
    """

    def __init__(self, spec, *, parameters=None, seed: int = 0, seed_keys=None):
        self.seed = self._check_seed(seed)
        self.parameters = _as_parameters(parameters)
        raw = self._expand(spec)
        rows = [self._complete(r, i) for i, r in enumerate(raw)]
        names = list(rows[0])
        for i, r in enumerate(rows):
            if set(r) != set(names):
                raise GridError(f"grid: task {i} has parameters {sorted(r)}; task 0 has "
                                f"{sorted(names)} (every task needs the same names)")
        self.names = tuple(names)
        if seed_keys is None:
            self.seed_keys = self.names
        else:
            self.seed_keys = tuple(str(k) for k in seed_keys)
            unknown = [k for k in self.seed_keys if k not in self.names]
            if unknown:
                raise GridError(f"seed_keys: {unknown} not among the parameters {list(self.names)}")
        tasks, seen = [], {}
        for i, r in enumerate(rows):
            params = {n: r[n] for n in self.names}
            tid = task_id(params)
            if tid in seen:
                raise GridError(f"grid: task {i} {params} duplicates task {seen[tid]}")
            seen[tid] = i
            sp = {k: params[k] for k in self.seed_keys}
            tasks.append(Task(tid, i, params, seed_of(self.seed, sp), self.seed, sp))
        self.tasks: tuple[Task, ...] = tuple(tasks)

    @staticmethod
    def _check_seed(seed) -> int:
        try:
            return check_int(seed, "seed", low=0)
        except (TypeError, ValueError) as exc:
            raise GridError(str(exc)) from None

    @staticmethod
    def _expand(spec) -> list[dict]:
        if isinstance(spec, Mapping):
            if not spec:
                raise GridError("grid: no parameters; expected {name: [values...]} with at "
                                "least one name")
            axes = {}
            for name, values in spec.items():
                if not isinstance(name, str):
                    raise GridError(f"grid: parameter name {name!r}; expected a string")
                if isinstance(values, str | bytes) or not isinstance(values, Iterable | np.ndarray):
                    raise GridError(f"grid[{name!r}]: got {values!r}; expected a list of values "
                                    f"(write [{values!r}] for a single value)")
                vals = list(values)
                if not vals:
                    raise GridError(f"grid[{name!r}]: empty list of values; the grid would have "
                                    "no task")
                axes[name] = vals
            return [dict(zip(axes, combo, strict=True)) for combo in product(*axes.values())]
        if isinstance(spec, Sequence) and not isinstance(spec, str | bytes):
            if len(spec) == 0:
                raise GridError("grid: empty list of tasks; expected at least one parameter dict")
            out = []
            for i, r in enumerate(spec):
                if not isinstance(r, Mapping):
                    raise GridError(f"grid: task {i} is {r!r}; expected a dict of parameters")
                out.append(dict(r))
            return out
        if isinstance(spec, Grid):
            return [dict(t.params) for t in spec.tasks]
        raise GridError(f"grid: got {type(spec).__name__}; expected a dict {{name: [values]}} or "
                        "a list of parameter dicts")

    def _complete(self, row: dict, i: int) -> dict:
        decl = self.parameters
        if decl is not None:
            unknown = [k for k in row if k not in decl]
            if unknown:
                raise GridError(f"grid: unknown parameter(s) {unknown} (task {i}); this study "
                                f"accepts {sorted(decl)}")
            full = {}
            for name, p in decl.items():
                if name in row:
                    full[name] = row[name]
                elif p.required:
                    raise GridError(f"grid: required parameter {name!r} missing (task {i})")
                else:
                    full[name] = p.default
            row = full
        out = {}
        for name, value in row.items():
            where = f"grid: parameter {name!r} of task {i}"
            if decl is not None:
                try:
                    value = decl[name].validate(value)
                except (TypeError, ValueError) as exc:
                    raise GridError(f"grid: task {i} {row}: {exc}") from None
            out[name] = _plain(value, where)
        return out

    # -------------------------------------------------------------------- container protocol
    def __len__(self) -> int:
        return len(self.tasks)

    def __iter__(self):
        return iter(self.tasks)

    def __getitem__(self, i) -> Task:
        return self.tasks[i]

    @property
    def ids(self) -> list[str]:
        """Task ids in grid order."""
        return [t.id for t in self.tasks]

    def __repr__(self) -> str:
        return f"Grid({len(self)} tasks, parameters={list(self.names)}, seed={self.seed})"
