"""Checks of command-line values shared by the commands: each error names the option, the value
it got and what it needs, before any work starts."""

from __future__ import annotations

import math
import sys
from pathlib import Path

from ..io.paths import check_not_input, check_output_dir, check_output_file

__all__ = ["KISSING_NUMBER", "at_least", "check_input_file", "check_not_input", "check_output_dir",
           "check_output_file", "contact_threshold", "grain_count", "mixture", "model_values",
           "nonnegative_int",
           "note_replaced", "note_replaced_run", "positive", "positive_int", "probability",
           "workers"]


def check_input_file(path, option: str) -> Path:
    """An existing regular file (a folder or a missing path is named in the error)."""
    p = Path(path)
    if p.is_dir():
        raise IsADirectoryError(f"{option}: {str(path)!r} is a folder; expected a file")
    if not p.is_file():
        raise FileNotFoundError(f"{option}: {str(path)!r} does not exist")
    return p


def note_replaced(*paths) -> None:
    """One line on stderr for each existing output that is about to be replaced."""
    for p in paths:
        if p is not None and Path(p).is_file():
            print(f"replacing existing {p}", file=sys.stderr)


def note_replaced_run(folder, main_file: str) -> None:
    """One line on stderr when ``folder`` holds the outputs of an earlier run (its
    ``main_file``), which this run replaces."""
    p = Path(folder) / main_file
    if p.is_file():
        print(f"replacing existing {p} and the other outputs in {folder}", file=sys.stderr)


def _num(value, option: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{option}: got {value!r}; expected a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{option}: got {value!r}; expected a finite number")
    return v


def positive(value, option: str, what: str = "a number > 0"):
    """``value`` > 0 (None passes: the option's default applies)."""
    if value is None:
        return None
    v = _num(value, option)
    if v <= 0:
        raise ValueError(f"{option}: got {value!r}; expected {what}")
    return v


def probability(value, option: str):
    """A probability strictly between 0 and 1."""
    if value is None:
        return None
    v = _num(value, option)
    if not 0 < v < 1:
        raise ValueError(f"{option}: got {value!r}; expected a probability in (0, 1)")
    return v


def _int(value, option: str, low: int, what: str):
    if value is None:
        return None
    if isinstance(value, bool) or int(value) != value or value < low:
        raise ValueError(f"{option}: got {value!r}; expected {what}")
    return int(value)


def positive_int(value, option: str):
    return _int(value, option, 1, "an integer >= 1")


def nonnegative_int(value, option: str):
    return _int(value, option, 0, "an integer >= 0")


def workers(value, option: str = "--workers"):
    """Worker processes: 0 (serial, through the store) or more."""
    return _int(value, option, 0, "0 (serial) or a number of worker processes >= 1")


#: most contacts a sphere can have with equal spheres (the kissing number in 3D); a rigid
#: grain needs between 1 and this many coated contacts
KISSING_NUMBER = 12


def contact_threshold(value, option: str = "--threshold"):
    """Coated contacts that make a grain rigid: an integer in [1, 12]."""
    return _int_range(value, option, 1, KISSING_NUMBER,
                      f"an integer in [1, {KISSING_NUMBER}] (a grain among equal spheres has at "
                      f"most {KISSING_NUMBER} contacts; the paper's is 6)")


def _int_range(value, option, low, high, what):
    v = _int(value, option, low, what)
    if v is not None and v > high:
        raise ValueError(f"{option}: got {value!r}; expected {what}")
    return v


def grain_count(value, option: str = "--n", low: int = 64):
    """Grains of a periodic packing: enough that the box is wider than twice a pair's reach."""
    return _int(value, option, low, f"an integer >= {low} (smaller periodic boxes are narrower "
                                   "than twice the neighbour reach)")


def mixture(spec, option: str = "--mixture"):
    """The mixture of ``spec`` (preset or TOML file); its errors name the option."""
    from ..mixture import get_mixture

    try:
        return get_mixture(spec)
    except (OSError, ValueError, TypeError, KeyError) as exc:
        msg = str(exc)
        if msg.startswith("mixture: "):
            msg = msg[len("mixture: "):]
        raise ValueError(f"{option}: {msg}") from None


def at_least(value, option: str, low: float, *, open_: bool = False, what: str = ""):
    """A finite number >= low (> low with ``open_``); None passes."""
    if value is None:
        return None
    v = _num(value, option)
    if v < low or (open_ and v == low):
        rel = ">" if open_ else ">="
        raise ValueError(f"{option}: got {value!r}; expected {what or 'a number'} {rel} {low:g}")
    return v


def model_values(args) -> None:
    """The interaction and dynamics options shared by the commands, checked by name."""
    for opt, attr, low, open_, what in (
            ("--k", "k", 0.0, True, "a stiffness"),
            ("--k-att", "k_att", 0.0, False, "a well stiffness"),
            ("--rc", "rc", 1.0, False, "a well range"),
            ("--k-wall", "k_wall", 0.0, True, "a wall stiffness"),
            ("--gravity", "gravity", 0.0, False, "a gravity number"),
            ("--dt", "dt", 0.0, True, "a time step"),
            ("--tau", "tau", 0.0, True, "a bond lifetime"),
            ("--skin", "skin", 0.0, True, "a neighbour skin"),
            ("--ftol", "ftol", 0.0, True, "a force tolerance")):
        at_least(getattr(args, attr, None), opt, low, open_=open_, what=what)
    g = getattr(args, "gravity", None)
    if g is not None and g > 0 and not (args.k_att > 0 and args.rc > 1):
        opt = "--k-att" if not args.k_att > 0 else "--rc"
        raise ValueError(f"{opt}: got --k-att {args.k_att:g}, --rc {args.rc:g}; --gravity "
                         f"{g:g} is in units of the well's force k_att (r_c - 1) <d>, so it "
                         "needs --k-att > 0 and --rc > 1 (or --gravity 0)")
