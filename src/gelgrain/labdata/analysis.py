"""From a manifest and a folder of recordings to moduli per file, per (alpha, v), E1/E2 and v_t.

Conventions (the paper's): E for each (alpha, v) is the mean over trials with the min and max
as error bars (the standard deviation is reported too); E1 is the mean of those means over
``0.4 <= alpha <= 0.5`` and E2 over ``0.6 <= alpha <= 1.0`` (ranges configurable, on the mass
fraction by default); the transition speed v_t comes from a sigmoid in log10 v fitted to E1 and
E2 together (shared v_t and width), ``tau = <d> / v_t`` for a given mean grain size ``<d>``.
E1/E2 and the sigmoid fit live in :mod:`gelgrain.analysis.loading_rate` (the simulated
loading-rate test uses the same ones).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..analysis.loading_rate import TransitionFit, branch_moduli, fit_transition
from ..analysis.stress_strain import ModulusFit, StressStrainCurve, fit_modulus, stress_strain_curve
from .manifest import Manifest, ManifestEntry
from .reader import Recording, RecordingError, read_recording

__all__ = [
    "FileResult",
    "LabParams",
    "LabResult",
    "TransitionFit",
    "aggregate",
    "analyze",
    "analyze_file",
    "branch_moduli",
    "fit_transition",
]


@dataclass(frozen=True)
class LabParams:
    """Parameters of the laboratory analysis.

    Attributes:
        resolution_N (float): force resolution of the gauge [N].
        rtol, p_value, min_points, start_max: passed to
            :func:`gelgrain.analysis.stress_strain.fit_modulus`.
        max_strain (float or None): fit only up to this strain [dimensionless].
        e1_range, e2_range (pair of float): alpha ranges of E1 and E2 (inclusive).
        alpha_basis (str): ``"mass"`` or ``"number"``: the fraction the ranges refer to.
        mean_grain_size_mm (float or None): <d> for tau = <d>/v_t [mm].
        skip_bad (bool): flag unreadable files in the results instead of raising.
    """

    resolution_N: float = 1e-3
    rtol: float = 1e-4
    p_value: float = 0.05
    min_points: int = 10
    start_max: float = 0.4
    max_strain: float | None = None
    e1_range: tuple = (0.4, 0.5)
    e2_range: tuple = (0.6, 1.0)
    alpha_basis: str = "mass"
    mean_grain_size_mm: float | None = None
    skip_bad: bool = False

    def __post_init__(self):
        if self.alpha_basis not in ("mass", "number"):
            raise ValueError(f"alpha_basis: got {self.alpha_basis!r}; expected 'mass' or "
                             "'number'")
        for name in ("e1_range", "e2_range"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi <= 1:
                raise ValueError(f"{name}: got {(lo, hi)}; expected 0 <= low <= high <= 1")


@dataclass
class FileResult:
    """Analysis of one recording.

    Attributes:
        entry (ManifestEntry): its manifest entry.
        recording (Recording or None): the data (None if unreadable).
        curve (StressStrainCurve or None): the loading curve.
        fit (ModulusFit or None): the modulus fit (None if collapsed or unreadable).
        flags (list of str): notes (``collapsed``, ``no_linear_window: ...``, ``error: ...``).
    """

    entry: ManifestEntry
    recording: Recording | None = None
    curve: StressStrainCurve | None = None
    fit: ModulusFit | None = None
    flags: list = field(default_factory=list)

    def alpha_on(self, basis: str) -> float:
        """Coated fraction on the given basis (``"mass"`` or ``"number"``)."""
        return self.entry.alpha_mass if basis == "mass" else self.entry.alpha_number


def analyze_file(entry: ManifestEntry, folder, params: LabParams = LabParams()) -> FileResult:
    """Read, convert and fit one recording.

    Raises:
        RecordingError: the file is unreadable or inconsistent (unless ``params.skip_bad``).
    """
    path = Path(folder) / entry.file
    res = FileResult(entry=entry)
    try:
        if not path.is_file():
            raise RecordingError(path, None, "file listed in the manifest"
                                 f"{f' (entry/line {entry.line})' if entry.line else ''} "
                                 "not found")
        rec = read_recording(path, columns=entry.columns, units=entry.units,
                             delimiter="auto" if entry.delimiter is None else entry.delimiter)
    except RecordingError as exc:
        if not params.skip_bad:
            raise
        res.flags.append(f"error: {exc}")
        return res
    res.recording = rec
    res.flags.extend(rec.flags)
    geo = entry.geometry
    curve = stress_strain_curve(rec.displacement, rec.force, geo.area_m2, geo.height_m,
                                resolution=params.resolution_N)
    res.curve = curve
    res.flags.extend(curve.flags)
    if curve.collapsed:
        return res
    strain, stress = curve.strain, curve.stress
    if params.max_strain is not None:
        keep = strain <= params.max_strain
        strain, stress = strain[keep], stress[keep]
    try:
        res.fit = fit_modulus(strain, stress, noise=curve.noise, resolution=curve.resolution,
                              rtol=params.rtol, p_value=params.p_value,
                              min_points=params.min_points, start_max=params.start_max)
        res.flags.extend(res.fit.flags)
    except ValueError as exc:
        res.flags.append(f"no_linear_window: {exc}")
    return res


def aggregate(files, basis: str = "mass") -> list:
    """Per (alpha, v) statistics of the fitted moduli.

    Args:
        files (list of FileResult)
        basis (str): which fraction identifies the group (``"mass"`` or ``"number"``).

    Returns:
        list of dict, sorted by v then alpha, with ``alpha`` (on ``basis``), ``alpha_mass``,
        ``alpha_number``, ``v`` [mm/s], ``n_files``, ``n_fitted``, ``n_collapsed``, ``E_mean``,
        ``E_std`` (ddof = 1), ``E_min``, ``E_max``, ``E_sem`` (std/sqrt(n), or the fit error
        for a single trial), ``E_fit_err`` (mean per-file fit uncertainty) [Pa]; NaN where
        undefined.
    """
    groups = {}
    for fr in files:
        key = (round(fr.alpha_on(basis), 9), round(fr.entry.v, 12))
        groups.setdefault(key, []).append(fr)
    rows = []
    for (a, v), frs in sorted(groups.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        E = np.array([fr.fit.E for fr in frs if fr.fit is not None])
        err = np.array([fr.fit.E_err for fr in frs if fr.fit is not None])
        n = E.size
        row = {"alpha": a, "alpha_mass": frs[0].entry.alpha_mass,
               "alpha_number": frs[0].entry.alpha_number, "v": v, "n_files": len(frs),
               "n_fitted": n, "n_collapsed": sum(1 for fr in frs
                                                 if fr.curve is not None and fr.curve.collapsed)}
        if n:
            std = float(np.std(E, ddof=1)) if n > 1 else math.nan
            row.update(E_mean=float(E.mean()), E_std=std, E_min=float(E.min()),
                       E_max=float(E.max()),
                       E_sem=std / math.sqrt(n) if n > 1 else float(err[0]),
                       E_fit_err=float(err.mean()))
        else:
            row.update(E_mean=math.nan, E_std=math.nan, E_min=math.nan, E_max=math.nan,
                       E_sem=math.nan, E_fit_err=math.nan)
        rows.append(row)
    return rows


@dataclass
class LabResult:
    """Everything :func:`analyze` computes.

    Attributes:
        files (list of FileResult), summary (list of dict, :func:`aggregate`),
        branches (list of dict, :func:`branch_moduli`), transition (TransitionFit),
        params (LabParams), manifest (Manifest).
    """

    files: list
    summary: list
    branches: list
    transition: TransitionFit
    params: LabParams
    manifest: Manifest


def analyze(manifest: Manifest, folder, params: LabParams = LabParams(), progress=None
            ) -> LabResult:
    """Analyse every recording of ``manifest`` found in ``folder``.

    Args:
        manifest (Manifest): from :func:`gelgrain.labdata.manifest.read_manifest`.
        folder: data folder.
        params (LabParams)
        progress (callable or None): called as ``progress(i, n, file_result)``.

    Returns:
        LabResult
    """
    files = []
    for i, entry in enumerate(manifest.entries):
        fr = analyze_file(entry, folder, params)
        files.append(fr)
        if progress is not None:
            progress(i + 1, len(manifest.entries), fr)
    summary = aggregate(files, params.alpha_basis)
    br = branch_moduli(summary, params.e1_range, params.e2_range)
    d = params.mean_grain_size_mm if params.mean_grain_size_mm is not None else \
        manifest.mean_grain_size_mm
    tr = fit_transition(br, d)
    return LabResult(files=files, summary=summary, branches=br, transition=tr, params=params,
                     manifest=manifest)
