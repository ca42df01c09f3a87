"""Manifest of a laboratory dataset: which file is which mixture, speed, trial and sample.

A manifest is TOML or CSV. TOML::

    [defaults]                 # optional; every per-file key can be given here
    alpha_kind = "mass"        # "mass" (the paper's alpha) or "number"
    geometry = "cylinder"      # or "rectangle" (keys diameter | side_a, side_b; height)
    density_coated = 2.26      # [g/cm^3], for mass <-> number conversion
    density_uncoated = 2.62
    mean_grain_size_mm = 0.2   # <d> for tau = <d>/v_t (optional)

    [[file]]
    name = "a0.60_v0.01_t1.csv"
    alpha = 0.6
    v = 0.01                   # plate speed [mm/s]
    trial = 1

CSV: a header row with ``file`` (or ``name``), ``alpha``, ``v`` and optional columns with the same
names as the TOML keys; blank cells take the default.

Sizes are in mm, speeds in mm/s, densities in g/cm^3. Defaults are the paper's samples: a
74.0 mm x 42.0 mm cylinder, or a 67.8 x 67.8 x 42.5 mm block, and densities 2.62 (uncoated
silica sand) and 2.26 g/cm^3 (Kinetic Sand, coated).
"""

from __future__ import annotations

import csv
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from .._validate import check_real
from ..mixture import DENSITY_COATED, DENSITY_UNCOATED, convert_fraction

__all__ = [
    "BLOCK_HEIGHT_MM",
    "BLOCK_SIDE_MM",
    "CYLINDER_DIAMETER_MM",
    "CYLINDER_HEIGHT_MM",
    "Geometry",
    "Manifest",
    "ManifestEntry",
    "ManifestError",
    "read_manifest",
]

CYLINDER_DIAMETER_MM = 74.0
CYLINDER_HEIGHT_MM = 42.0
BLOCK_SIDE_MM = 67.8
BLOCK_HEIGHT_MM = 42.5


class ManifestError(ValueError):
    """A manifest entry is missing, malformed or out of range (the message names file/line)."""


@dataclass(frozen=True)
class Geometry:
    """Sample shape and size [mm].

    Attributes:
        kind (str): ``"cylinder"`` or ``"rectangle"``.
        diameter (float): cylinder diameter [mm] (cylinder only).
        side_a, side_b (float): rectangle sides [mm] (rectangle only).
        height (float): initial height H0 [mm].
    """

    kind: str = "cylinder"
    diameter: float = CYLINDER_DIAMETER_MM
    side_a: float = BLOCK_SIDE_MM
    side_b: float = BLOCK_SIDE_MM
    height: float = CYLINDER_HEIGHT_MM

    @property
    def area_m2(self) -> float:
        """Cross-section A0 [m^2]."""
        if self.kind == "cylinder":
            return math.pi * (0.5e-3 * self.diameter) ** 2
        return 1e-6 * self.side_a * self.side_b

    @property
    def height_m(self) -> float:
        """Initial height H0 [m]."""
        return 1e-3 * self.height

    def describe(self) -> str:
        """Short text, e.g. ``cylinder 74.0 x 42.0 mm``."""
        if self.kind == "cylinder":
            return f"cylinder {self.diameter:g} x {self.height:g} mm"
        return f"rectangle {self.side_a:g} x {self.side_b:g} x {self.height:g} mm"


@dataclass(frozen=True)
class ManifestEntry:
    """One recording of the manifest.

    Attributes:
        file (str): file name, relative to the data folder.
        alpha (float): coated-grain fraction as given [dimensionless].
        alpha_kind (str): ``"mass"`` or ``"number"``.
        alpha_mass, alpha_number (float): both fractions [dimensionless].
        v (float): plate speed [mm/s].
        trial (int): trial number.
        geometry (Geometry): sample size.
        columns (dict): column names for the reader (``time``, ``displacement``, ``force``).
        units (dict): units for the reader (``time``, ``displacement``, ``force``).
        delimiter (str or None): delimiter for the reader.
        line (int): line (CSV) or entry number (TOML) in the manifest, for messages.
    """

    file: str
    alpha: float
    alpha_kind: str
    alpha_mass: float
    alpha_number: float
    v: float
    trial: int
    geometry: Geometry = field(default_factory=Geometry)
    columns: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)
    delimiter: str | None = None
    line: int = 0


@dataclass(frozen=True)
class Manifest:
    """Entries plus dataset-wide settings.

    Attributes:
        entries (list of ManifestEntry)
        path (Path or None): manifest file.
        density_coated, density_uncoated (float): [g/cm^3].
        volume_coated, volume_uncoated (float): mean grain volumes (relative).
        mean_grain_size_mm (float or None): <d> for tau [mm].
        resolution_N (float): force resolution [N].
    """

    entries: list
    path: Path | None = None
    density_coated: float = DENSITY_COATED
    density_uncoated: float = DENSITY_UNCOATED
    volume_coated: float = 1.0
    volume_uncoated: float = 1.0
    mean_grain_size_mm: float | None = None
    resolution_N: float = 1e-3


_ENTRY_KEYS = {"file", "name", "alpha", "alpha_kind", "v", "trial", "geometry", "diameter",
               "side_a", "side_b", "height", "columns", "units", "delimiter"}
_GLOBAL_KEYS = {"density_coated", "density_uncoated", "grain_volume_coated",
                "grain_volume_uncoated", "mean_diameter_coated_mm", "mean_diameter_uncoated_mm",
                "mean_grain_size_mm", "resolution_N"}
_READER_KEYS = {"time", "displacement", "force"}


def _num(value, key, where, low=None, low_open=False, high=None):
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise ManifestError(f"{where}: {key} = {value!r} is not a number") from None
    try:
        return check_real(value, key, low=low, low_open=low_open, high=high)
    except (TypeError, ValueError) as exc:
        raise ManifestError(f"{where}: {exc}") from None


def _build(raw: dict, defaults: dict, settings: dict, where: str, line: int) -> ManifestEntry:
    d = {**defaults, **{k: v for k, v in raw.items() if v not in ("", None)}}
    unknown = set(d) - _ENTRY_KEYS
    if unknown:
        raise ManifestError(f"{where}: unknown key(s) {sorted(unknown)}; expected some of "
                            f"{sorted(_ENTRY_KEYS)}")
    name = d.get("file", d.get("name"))
    if not name:
        raise ManifestError(f"{where}: no file name (key 'file' or 'name')")
    for key in ("alpha", "v"):
        if key not in d:
            raise ManifestError(f"{where} ({name}): missing {key!r}")
    alpha = _num(d["alpha"], "alpha", where, low=0.0, high=1.0)
    v = _num(d["v"], "v", where, low=0.0, low_open=True)
    kind = str(d.get("alpha_kind", "mass")).strip().lower()
    if kind not in ("mass", "number"):
        raise ManifestError(f"{where} ({name}): alpha_kind = {kind!r}; expected 'mass' or "
                            "'number'")
    conv = {k: settings[k] for k in ("density_coated", "density_uncoated", "volume_coated",
                                     "volume_uncoated")}
    if kind == "mass":
        a_m, a_n = alpha, convert_fraction(alpha, "mass", "number", **conv)
    else:
        a_m, a_n = convert_fraction(alpha, "number", "mass", **conv), alpha
    trial = d.get("trial", 1)
    try:
        trial = int(float(trial))
    except (TypeError, ValueError):
        raise ManifestError(f"{where} ({name}): trial = {trial!r} is not an integer") from None
    gkind = str(d.get("geometry", "cylinder")).strip().lower()
    if gkind in ("block", "rect", "rectangular", "box"):
        gkind = "rectangle"
    if gkind not in ("cylinder", "rectangle"):
        raise ManifestError(f"{where} ({name}): geometry = {gkind!r}; expected 'cylinder' or "
                            "'rectangle'")
    if gkind == "cylinder":
        geo = Geometry("cylinder",
                       diameter=_num(d.get("diameter", CYLINDER_DIAMETER_MM), "diameter", where,
                                     low=0, low_open=True),
                       height=_num(d.get("height", CYLINDER_HEIGHT_MM), "height", where, low=0,
                                   low_open=True))
    else:
        geo = Geometry("rectangle",
                       side_a=_num(d.get("side_a", BLOCK_SIDE_MM), "side_a", where, low=0,
                                   low_open=True),
                       side_b=_num(d.get("side_b", BLOCK_SIDE_MM), "side_b", where, low=0,
                                   low_open=True),
                       height=_num(d.get("height", BLOCK_HEIGHT_MM), "height", where, low=0,
                                   low_open=True))
    cols, units = d.get("columns", {}), d.get("units", {})
    for key, val in (("columns", cols), ("units", units)):
        if not isinstance(val, dict) or set(val) - _READER_KEYS:
            raise ManifestError(f"{where} ({name}): {key} must be a table with keys among "
                                f"{sorted(_READER_KEYS)}; got {val!r}")
    return ManifestEntry(file=str(name), alpha=alpha, alpha_kind=kind, alpha_mass=float(a_m),
                         alpha_number=float(a_n), v=v, trial=trial, geometry=geo,
                         columns=dict(cols), units=dict(units), delimiter=d.get("delimiter"),
                         line=line)


def _settings(defaults: dict, where: str) -> dict:
    s = {"density_coated": DENSITY_COATED, "density_uncoated": DENSITY_UNCOATED,
         "volume_coated": 1.0, "volume_uncoated": 1.0, "mean_grain_size_mm": None,
         "resolution_N": 1e-3}
    for key in ("density_coated", "density_uncoated", "mean_grain_size_mm", "resolution_N"):
        if defaults.get(key) not in (None, ""):
            s[key] = _num(defaults[key], key, where, low=0, low_open=key != "resolution_N")
    for sp in ("coated", "uncoated"):
        if defaults.get(f"grain_volume_{sp}") not in (None, ""):
            s[f"volume_{sp}"] = _num(defaults[f"grain_volume_{sp}"], f"grain_volume_{sp}",
                                     where, low=0, low_open=True)
        if defaults.get(f"mean_diameter_{sp}_mm") not in (None, ""):
            dd = _num(defaults[f"mean_diameter_{sp}_mm"], f"mean_diameter_{sp}_mm", where, low=0,
                      low_open=True)
            s[f"volume_{sp}"] = math.pi / 6.0 * dd**3
    return s


def read_manifest(path, **overrides) -> Manifest:
    """Read a TOML (``.toml``) or CSV manifest.

    Args:
        path: manifest file.
        **overrides: dataset-wide settings that replace the manifest's (``density_coated``,
            ``density_uncoated``, ``mean_grain_size_mm``, ``resolution_N``); None is ignored.

    Returns:
        Manifest

    Raises:
        ManifestError: malformed manifest (the message names the file and entry/line).
        FileNotFoundError: no such file.
    """
    path = Path(path)
    text = path.read_text()
    entries = []
    if path.suffix.lower() == ".toml":
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ManifestError(f"{path}: invalid TOML: {exc}") from None
        extra = set(doc) - {"defaults", "file", "files"}
        if extra:
            raise ManifestError(f"{path}: unknown table(s) {sorted(extra)}; expected "
                                "[defaults] and [[file]]")
        defaults = dict(doc.get("defaults", {}))
        settings = _settings(defaults, f"{path} [defaults]")
        defaults = {k: v for k, v in defaults.items() if k not in _GLOBAL_KEYS}
        items = doc.get("file", doc.get("files", []))
        if not isinstance(items, list) or not items:
            raise ManifestError(f"{path}: no [[file]] entries")
        for i, raw in enumerate(items, start=1):
            entries.append(_build(raw, defaults, settings, f"{path} [[file]] #{i}", i))
    else:
        rows = list(csv.reader(line for line in text.splitlines()
                               if not line.lstrip().startswith("#")))
        lines = [i + 1 for i, line in enumerate(text.splitlines())
                 if not line.lstrip().startswith("#")]
        if not rows:
            raise ManifestError(f"{path}: empty manifest")
        header = [h.strip() for h in rows[0]]
        settings = _settings({}, str(path))
        for row, ln in zip(rows[1:], lines[1:], strict=True):
            if not any(c.strip() for c in row):
                continue
            if len(row) != len(header):
                raise ManifestError(f"{path}, line {ln}: {len(row)} fields; expected "
                                    f"{len(header)} ({', '.join(header)})")
            raw = {h: c.strip() for h, c in zip(header, row, strict=True)}
            glob = sorted(set(raw) & _GLOBAL_KEYS)
            if glob:
                raise ManifestError(f"{path}, line {ln}: dataset-wide setting(s) {glob} cannot "
                                    "be CSV columns; use a TOML manifest or the CLI options")
            entries.append(_build(raw, {}, settings, f"{path}, line {ln}", ln))
        if not entries:
            raise ManifestError(f"{path}: no entries")
    settings.update({k: v for k, v in overrides.items() if v is not None})
    if overrides:  # recompute fractions with the overridden densities
        conv = {k: settings[k] for k in ("density_coated", "density_uncoated", "volume_coated",
                                         "volume_uncoated")}
        entries = [replace(e, alpha_number=convert_fraction(e.alpha_mass, "mass", "number",
                                                            **conv))
                   if e.alpha_kind == "mass" else
                   replace(e, alpha_mass=convert_fraction(e.alpha_number, "number", "mass",
                                                          **conv))
                   for e in entries]
    names = [e.file for e in entries]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ManifestError(f"{path}: file(s) listed more than once: {dup}")
    return Manifest(entries=entries, path=path, **settings)

