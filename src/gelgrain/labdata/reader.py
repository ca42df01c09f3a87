"""Read force-gauge recordings: CSV or whitespace text with time, displacement, force columns.

Columns are recognised by name (``time``/``t``, ``displacement``/``disp``/``position``/
``stroke``/``d``, ``force``/``load``/``f``) and their units from the name (``force [mN]``,
``disp (m)``, ``t_s``) or from a units row under the header; without a header, 3 columns mean
time, displacement, force and 2 mean displacement, force. Missing units default to s, mm, N
(flagged). The delimiter (comma, semicolon, tab or whitespace) is detected. Lines starting with
``#`` are comments.

Every error is a :class:`RecordingError` that names the file and the line.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Recording", "RecordingError", "read_recording"]

ROLES = ("time", "displacement", "force")
UNITS = {
    "time": {"s": 1.0, "sec": 1.0, "ms": 1e-3, "min": 60.0},
    "displacement": {"mm": 1e-3, "m": 1.0, "cm": 1e-2, "um": 1e-6, "µm": 1e-6, "μm": 1e-6},
    "force": {"n": 1.0, "mn": 1e-3, "kn": 1e3},
}
DEFAULT_UNITS = {"time": "s", "displacement": "mm", "force": "N"}
_NAMES = {
    "time": {"t", "time", "elapsed", "elapsed_time", "sec", "seconds"},
    "displacement": {"d", "disp", "displacement", "position", "pos", "stroke", "distance",
                     "extension", "deformation", "travel", "z", "x", "delta"},
    "force": {"f", "force", "load"},
}
_ALL_UNITS = {u for table in UNITS.values() for u in table}


class RecordingError(ValueError):
    """A recording cannot be read or is physically inconsistent.

    Attributes:
        path (Path): the file.
        line (int or None): 1-based line number of the offending row (None: whole file).
    """

    def __init__(self, path, line, message):
        self.path = Path(path)
        self.line = line
        where = f"{self.path}" if line is None else f"{self.path}, line {line}"
        super().__init__(f"{where}: {message}")


@dataclass(frozen=True)
class Recording:
    """A recording in SI units, displacement increasing and force positive in compression.

    Attributes:
        path (Path): source file.
        time ((N,) float or None): time [s] (None when the file has no time column).
        displacement ((N,) float): plate displacement [m].
        force ((N,) float): force [N].
        lines ((N,) int): line number of each sample in the file.
        columns (dict): role -> column name (or index) used.
        units (dict): role -> unit used.
        delimiter (str or None): delimiter used (None: whitespace).
        flags (tuple of str): e.g. ``"assumed_unit:displacement=mm"``, ``"force_negated"``.
    """

    path: Path
    time: np.ndarray | None
    displacement: np.ndarray
    force: np.ndarray
    lines: np.ndarray
    columns: dict
    units: dict
    delimiter: str | None
    flags: tuple = ()


def _is_number(tok: str) -> bool:
    try:
        float(tok)
    except ValueError:
        return False
    return True


def _split(line: str, delimiter):
    if delimiter is None:
        return line.split()
    return [t.strip() for t in line.split(delimiter)]


def _detect_delimiter(lines):
    for cand in (",", ";", "\t"):
        counts = [ln.count(cand) for ln in lines]
        # present in the first line, with the same count in most lines (a ragged row
        # must not change the delimiter: it gets its own error)
        if counts and counts[0] > 0 and 2 * sum(c == counts[0] for c in counts) > len(counts):
            return cand
    return None


def _parse_name(name: str):
    """Column name -> (base name lower-case, unit or None)."""
    s = name.strip().strip('"').strip("'")
    unit = None
    m = re.search(r"[\[\(]\s*([^\]\)]*?)\s*[\]\)]", s)
    if m:
        unit = m.group(1)
        s = (s[: m.start()] + s[m.end():]).strip()
    base = s.lower()
    toks = [t for t in re.split(r"[\s_/]+", base) if t]
    if unit is None and len(toks) > 1 and toks[-1] in _ALL_UNITS:
        unit = s.split()[-1] if " " in s else re.split(r"[_/]", s)[-1]
        toks = toks[:-1]
    return "_".join(toks), unit


def _role_of(base: str):
    for role, names in _NAMES.items():
        if base in names or any(base.startswith(n) for n in names if len(n) > 2):
            return role
    return None


def _unit_factor(role, unit, path, line):
    key = unit.strip().lower()
    if key not in UNITS[role]:
        raise RecordingError(path, line, f"unknown {role} unit {unit!r}; expected one of "
                             f"{sorted(UNITS[role])}")
    return UNITS[role][key]


def read_recording(path, *, columns=None, units=None, delimiter="auto",
                   displacement_sign="auto", force_sign="auto", displacement_tol=0.0
                   ) -> Recording:
    """Read one recording and check it.

    Args:
        path: CSV or text file.
        columns (dict): role (``"time"``, ``"displacement"``, ``"force"``) -> column name or
            0-based index; overrides the detection.
        units (dict): role -> unit (``s``, ``ms``, ``min``; ``mm``, ``m``, ``cm``, ``um``; ``N``,
            ``mN``, ``kN``); overrides the header.
        delimiter (str or None): ``"auto"`` (detect), a delimiter, or None for whitespace.
        displacement_sign ("auto", 1, -1): ``auto`` negates a displacement that decreases
            overall (plate position measured upwards).
        force_sign ("auto", 1, -1): ``auto`` negates a force whose largest excursion from the
            initial value is negative (compression read as negative).
        displacement_tol (float): largest decrease of the displacement between samples
            tolerated as jitter [m].

    Returns:
        Recording

    Raises:
        RecordingError: unreadable file, missing columns, non-numeric or NaN values, ragged
            rows, non-monotonic displacement, negative time steps (naming file and line).
    """
    path = Path(path)
    columns = dict(columns or {})
    units = dict(units or {})
    for d, what in ((columns, "columns"), (units, "units")):
        bad = set(d) - set(ROLES)
        if bad:
            raise ValueError(f"{what}: unknown role(s) {sorted(bad)}; expected {ROLES}")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise RecordingError(path, None, f"not a text file ({exc})") from None
    numbered = [(i + 1, ln) for i, ln in enumerate(text.splitlines())
                if ln.strip() and not ln.lstrip().startswith("#")]
    if not numbered:
        raise RecordingError(path, None, "no data (empty file or only comments)")
    if delimiter == "auto":
        delimiter = _detect_delimiter([ln for _, ln in numbered[:6]])
    flags = []

    first_no, first = numbered[0]
    tokens = _split(first, delimiter)
    has_header = not all(_is_number(t) for t in tokens if t)
    header = None
    detected_units = {}
    body = numbered
    if has_header:
        header = tokens
        body = numbered[1:]
        if body:
            nxt = _split(body[0][1], delimiter)
            stripped = [t.strip("[]() ").lower() for t in nxt]
            if len(nxt) == len(header) and all(t in _ALL_UNITS or t == "" for t in stripped):
                for col, u in zip(header, nxt, strict=True):
                    detected_units[col] = u.strip("[]() ")
                body = body[1:]
    ncol = len(header) if header is not None else len(tokens)

    # map roles to column indices
    idx = {}
    if header is not None:
        parsed = [_parse_name(h) for h in header]
        for role in ROLES:
            if role in columns:
                c = columns[role]
                if isinstance(c, int):
                    idx[role] = c
                else:
                    names = [h.strip() for h in header]
                    if c not in names:
                        raise RecordingError(path, first_no, f"column {c!r} given for {role} "
                                             f"not in the header {names}")
                    idx[role] = names.index(c)
                continue
            hits = [i for i, (base, _) in enumerate(parsed) if _role_of(base) == role]
            if len(hits) > 1:
                raise RecordingError(path, first_no, f"several columns look like {role}: "
                                     f"{[header[i] for i in hits]}; pass columns={{'{role}': "
                                     "...}")
            if hits:
                idx[role] = hits[0]
        for role, i in idx.items():
            u = parsed[i][1] or detected_units.get(header[i])
            if u and role not in units:
                units[role] = u
    else:
        if columns:
            idx = {r: int(c) for r, c in columns.items()}
        elif ncol == 3:
            idx = {"time": 0, "displacement": 1, "force": 2}
        elif ncol == 2:
            idx = {"displacement": 0, "force": 1}
        else:
            raise RecordingError(path, first_no, f"{ncol} columns and no header; expected 2 "
                                 "(displacement, force) or 3 (time, displacement, force), or "
                                 "pass columns={...}")
    for role in ("displacement", "force"):
        if role not in idx:
            found = header if header is not None else f"{ncol} unnamed columns"
            raise RecordingError(path, first_no, f"missing {role} column (found {found}); "
                                 f"name it e.g. '{role} [{DEFAULT_UNITS[role]}]' or pass "
                                 f"columns={{'{role}': ...}}")
    for role, i in idx.items():
        if not 0 <= i < ncol:
            raise RecordingError(path, first_no, f"{role} column index {i} out of range "
                                 f"(file has {ncol} columns)")
    names = {r: (header[i].strip() if header is not None else f"column {i + 1}")
             for r, i in idx.items()}
    factors = {}
    for role in idx:
        if role not in units:
            units[role] = DEFAULT_UNITS[role]
            flags.append(f"assumed_unit:{role}={DEFAULT_UNITS[role]}")
        factors[role] = _unit_factor(role, units[role], path, first_no)

    # parse the body row by row (for messages that name the line)
    if len(body) < 5:
        raise RecordingError(path, None, f"{len(body)} data rows; expected at least 5")
    roles = list(idx)
    data = np.empty((len(body), len(roles)))
    lines = np.empty(len(body), dtype=np.int64)
    for r, (no, ln) in enumerate(body):
        toks = _split(ln, delimiter)
        if len(toks) != ncol:
            raise RecordingError(path, no, f"{len(toks)} fields; expected {ncol}")
        lines[r] = no
        for c, role in enumerate(roles):
            tok = toks[idx[role]]
            if tok == "":
                raise RecordingError(path, no, f"missing value in column {names[role]!r}")
            try:
                val = float(tok)
            except ValueError:
                raise RecordingError(path, no, f"non-numeric value {tok!r} in column "
                                     f"{names[role]!r}") from None
            if not math.isfinite(val):
                raise RecordingError(path, no, f"{tok} (not finite) in column "
                                     f"{names[role]!r}")
            data[r, c] = val
    cols = {role: data[:, c] * factors[role] for c, role in enumerate(roles)}
    t = cols.get("time")
    d = cols["displacement"]
    f = cols["force"]

    if t is not None:
        bad = np.nonzero(np.diff(t) < 0)[0]
        if bad.size:
            i = int(bad[0])
            raise RecordingError(path, int(lines[i + 1]), f"negative time step: time goes from "
                                 f"{t[i]:g} s (line {lines[i]}) to {t[i + 1]:g} s")
    if displacement_sign == "auto":
        sign_d = -1.0 if d[-1] < d[0] else 1.0
    elif displacement_sign in (1, -1):
        sign_d = float(displacement_sign)
    else:
        raise ValueError(f"displacement_sign: got {displacement_sign!r}; expected 'auto', 1 "
                         "or -1")
    if sign_d < 0:
        d = -d
        flags.append("displacement_negated")
    bad = np.nonzero(np.diff(d) < -abs(displacement_tol))[0]
    if bad.size:
        i = int(bad[0])
        raise RecordingError(path, int(lines[i + 1]), "non-monotonic displacement: it goes "
                             f"back from {d[i] * 1e3 * sign_d:g} mm (line {lines[i]}) to "
                             f"{d[i + 1] * 1e3 * sign_d:g} mm; expected a steady compression")
    f0 = float(np.median(f[: max(3, min(50, f.size // 20))]))
    if force_sign == "auto":
        # negate only for a clear negative excursion (not for a flat, noisy record)
        d2 = np.diff(f, 2)
        noise = 1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0)
        neg, pos = f0 - f.min(), f.max() - f0
        sign_f = -1.0 if (neg > pos and neg > 10.0 * noise) else 1.0
    elif force_sign in (1, -1):
        sign_f = float(force_sign)
    else:
        raise ValueError(f"force_sign: got {force_sign!r}; expected 'auto', 1 or -1")
    if sign_f < 0:
        f = -f
        flags.append("force_negated")
    return Recording(path=path, time=t, displacement=d, force=f, lines=lines,
                     columns={r: names[r] for r in roles}, units=units, delimiter=delimiter,
                     flags=tuple(flags))
