"""From a manifest and a folder of recordings to moduli per file, per (alpha, v), E1/E2 and v_t.

Conventions (the paper's): E for each (alpha, v) is the mean over trials with the min and max
as error bars (the standard deviation is reported too); E1 is the mean of those means over
``0.4 <= alpha <= 0.5`` and E2 over ``0.6 <= alpha <= 1.0`` (ranges configurable, on the mass
fraction by default); the transition speed v_t comes from a sigmoid in log10 v fitted to E1 and
E2 together (shared v_t and width):

.. math::

    E_i(v) = E_{i,lo} + \\frac{E_{i,hi} - E_{i,lo}}{1 + \\exp(-(\\log_{10} v - \\log_{10} v_t)/w)}

and ``tau = <d> / v_t`` for a given mean grain size ``<d>``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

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


def branch_moduli(summary, e1_range=(0.4, 0.5), e2_range=(0.6, 1.0)) -> list:
    """E1 and E2 for each speed: means of the per-alpha means over the alpha ranges.

    The uncertainty is propagated from the per-alpha standard errors,
    ``sqrt(sum sem^2) / k`` for k alphas; ``E1_min``/``E1_max`` are the extreme per-alpha means.

    Returns:
        list of dict sorted by v with ``v``, ``E1``, ``E1_err``, ``E1_min``, ``E1_max``,
        ``E1_n_alpha`` and the same for E2 (NaN where no alpha falls in the range).
    """
    speeds = sorted({r["v"] for r in summary})
    out = []
    for v in speeds:
        row = {"v": v}
        for name, (lo, hi) in (("E1", e1_range), ("E2", e2_range)):
            sel = [r for r in summary if r["v"] == v and lo - 1e-9 <= r["alpha"] <= hi + 1e-9
                   and r["n_fitted"] > 0]
            if sel:
                m = np.array([r["E_mean"] for r in sel])
                sem = np.array([r["E_sem"] for r in sel])
                row.update({name: float(m.mean()),
                            f"{name}_err": float(np.sqrt(np.sum(sem**2)) / len(sel)),
                            f"{name}_min": float(m.min()), f"{name}_max": float(m.max()),
                            f"{name}_n_alpha": len(sel)})
            else:
                row.update({name: math.nan, f"{name}_err": math.nan, f"{name}_min": math.nan,
                            f"{name}_max": math.nan, f"{name}_n_alpha": 0})
        out.append(row)
    return out


@dataclass(frozen=True)
class TransitionFit:
    """Sigmoid fit of E1 and E2 against log10 v (shared v_t and width).

    Attributes:
        ok (bool): the fit converged.
        message (str): why not, or notes.
        v_t (float): transition speed [mm/s]; v_t_err its 1-sigma uncertainty [mm/s].
        log10_v_t, log10_v_t_err (float): the same in decades.
        width, width_err (float): sigmoid width [decades].
        branches (dict): ``{"E1": (E_lo, E_hi, E_lo_err, E_hi_err), "E2": ...}`` [Pa].
        bracket (pair of float): the two measured speeds around v_t [mm/s].
        tau, tau_err (float or None): <d>/v_t [s] when a grain size is given.
    """

    ok: bool
    message: str = ""
    v_t: float = math.nan
    v_t_err: float = math.nan
    log10_v_t: float = math.nan
    log10_v_t_err: float = math.nan
    width: float = math.nan
    width_err: float = math.nan
    branches: dict = field(default_factory=dict)
    bracket: tuple = (math.nan, math.nan)
    tau: float | None = None
    tau_err: float | None = None

    def predict(self, v, branch: str = "E1"):
        """Fitted E of ``branch`` at speeds ``v`` [mm/s] -> [Pa]."""
        lo, hi = self.branches[branch][:2]
        x = (np.log10(np.asarray(v, dtype=np.float64)) - self.log10_v_t) / self.width
        return lo + (hi - lo) / (1.0 + np.exp(-x))


def fit_transition(branches, mean_grain_size_mm: float | None = None) -> TransitionFit:
    """Fit the sigmoid to E1 and E2 against v (see the module docstring).

    Args:
        branches (list of dict): output of :func:`branch_moduli`.
        mean_grain_size_mm (float or None): <d> [mm] for tau = <d>/v_t [s].

    Returns:
        TransitionFit (``ok = False`` with a message when there are too few speeds).
    """
    from scipy.optimize import OptimizeWarning, curve_fit

    names = [nm for nm in ("E1", "E2")
             if sum(np.isfinite(r[nm]) for r in branches) >= 4]
    if not names:
        return TransitionFit(ok=False, message="fewer than 4 speeds with E1 or E2: no "
                             "sigmoid fit")
    lv, y, s, which = [], [], [], []
    for k, nm in enumerate(names):
        for r in branches:
            if np.isfinite(r[nm]):
                lv.append(math.log10(r["v"]))
                y.append(r[nm])
                e = r[f"{nm}_err"]
                s.append(e if np.isfinite(e) and e > 0 else math.nan)
                which.append(k)
    lv, y, s, which = map(np.asarray, (lv, y, s, which))
    if np.any(~np.isfinite(s)):
        s = None
    nb = len(names)

    def model(x, lvt, w, *p):
        idx = x[1].astype(int)
        lo = np.asarray(p[0::2])[idx]
        hi = np.asarray(p[1::2])[idx]
        return lo + (hi - lo) / (1.0 + np.exp(-(x[0] - lvt) / w))

    # initial guess: the largest normalised rise between consecutive speeds
    speeds = np.unique(lv)
    rise = np.zeros(max(speeds.size - 1, 1))
    p0 = []
    for k in range(nb):
        m = which == k
        order = np.argsort(lv[m])
        yy = y[m][order]
        p0 += [float(yy[: max(1, yy.size // 3)].mean()), float(yy[-max(1, yy.size // 3):].mean())]
        interp = np.interp(speeds, lv[m][order], yy)
        rise += np.diff(interp) / max(np.ptp(yy), 1e-300)
    j = int(np.argmax(rise))
    lvt0 = 0.5 * (speeds[j] + speeds[j + 1]) if speeds.size > 1 else speeds[0]
    w0 = max(0.1 * (speeds[-1] - speeds[0]) / max(speeds.size - 1, 1), 0.05)
    lo_b = [speeds[0] - 1.0, 1e-3] + [-np.inf] * (2 * nb)
    hi_b = [speeds[-1] + 1.0, 5.0] + [np.inf] * (2 * nb)
    try:
        # an undetermined covariance (a step-like transition) is reported in the result's
        # message below, not as SciPy's OptimizeWarning on the user's terminal
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OptimizeWarning)
            popt, pcov = curve_fit(model, np.vstack([lv, which]), y, p0=[lvt0, w0, *p0],
                                   sigma=s, absolute_sigma=False, bounds=(lo_b, hi_b),
                                   maxfev=20000)
    except (RuntimeError, ValueError) as exc:
        return TransitionFit(ok=False, message=f"sigmoid fit failed: {exc}")
    perr = np.sqrt(np.clip(np.diag(pcov), 0, None)) if np.all(np.isfinite(pcov)) else \
        np.full(popt.size, math.nan)
    lvt, w = float(popt[0]), float(popt[1])
    v_t = 10.0**lvt
    v_t_err = v_t * math.log(10.0) * float(perr[0])
    below = speeds[speeds <= lvt]
    above = speeds[speeds > lvt]
    bracket = (10.0 ** below[-1] if below.size else math.nan,
               10.0 ** above[0] if above.size else math.nan)
    msg = ""
    if not np.isfinite(perr[0]):
        msg = "covariance undetermined (step-like transition): v_t only bracketed"
    if w < 2e-3 or w > 4.9:
        msg = (msg + "; " if msg else "") + f"width at its bound ({w:.3g} decades)"
    br = {nm: (float(popt[2 + 2 * k]), float(popt[3 + 2 * k]), float(perr[2 + 2 * k]),
               float(perr[3 + 2 * k])) for k, nm in enumerate(names)}
    tau = tau_err = None
    if mean_grain_size_mm is not None:
        tau = mean_grain_size_mm / v_t
        tau_err = tau * v_t_err / v_t
    return TransitionFit(ok=True, message=msg, v_t=v_t, v_t_err=v_t_err, log10_v_t=lvt,
                         log10_v_t_err=float(perr[0]), width=w, width_err=float(perr[1]),
                         branches=br, bracket=bracket, tau=tau, tau_err=tau_err)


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
        manifest (Manifest): from :func:`gelgrain.experiment.manifest.read_manifest`.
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
