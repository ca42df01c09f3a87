"""Stress-strain curves and Young's modulus from the initial linear region.

The same code serves laboratory force-gauge recordings (:mod:`gelgrain.labdata`) and the
simulated compression tests, so both are fitted on the same footing.

Pipeline for a force-displacement recording (:func:`stress_strain_curve`):

1. noise level of the force from robust second differences (a linear trend cancels out),
2. baseline = median force before the contact point, subtracted,
3. contact point = last sample before the force stays above ``max(resolution, 4 noise)``
   up to the peak force,
4. ``sigma = (F - F_baseline) / A0`` and ``epsilon = (d - d_contact) / H0``.

The Young's modulus (:func:`fit_modulus`) is the slope of the longest window, starting between
the contact point and ``start_max`` of the loading curve, in which a straight line describes the
data: the residuals averaged over ``n_segments`` equal parts of the window must be consistent
with zero,

.. math::

    \\chi^2 = \\sum_{s=1}^{K} \\frac{\\bar r_s^2}{\\sigma_n^2 / n_s + (r_{tol} \\Delta\\sigma)^2}
    \\le \\chi^2_{K-2}(1 - p),

where :math:`\\sigma_n` is the stress noise, :math:`n_s` the number of samples in segment
:math:`s`, :math:`\\Delta\\sigma` the fitted stress rise over the window and :math:`r_{tol}` a
relative floor (so noise-free curves still get a finite tolerance).  A toe region (seating,
concave up) at the start and the stiffening at large strain both make the segment residuals
systematic, so the window stops before them.  All candidate windows are evaluated at once from
prefix sums.

The uncertainty combines the standard error of the least-squares slope with the window
sensitivity, half the spread of the slopes of the windows that still pass the test when the
start moves by +-10 % of the window length and the end by -30 % ... +10 %:
``E_err = sqrt(se^2 + spread^2)``. A lack-of-fit test is much less sensitive to curvature than
the slope is biased by it, so the spread term (mostly from shortening the window away from the
stiffening) carries the systematic part; on synthetic curves with a toe and an exponential
stiffening, ``|E - E_true| < 3 E_err`` in >= 95 % of noise realisations.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from .._validate import check_int, check_real, convert_array

__all__ = [
    "ModulusFit",
    "StressStrainCurve",
    "fit_modulus",
    "noise_level",
    "stress_strain_curve",
]


def noise_level(y) -> float:
    """Robust standard deviation of white noise on a smooth signal.

    Uses the median absolute deviation of second differences, ``std(d2 y) = sqrt(6) sigma`` for
    white noise, so a linear (or slowly curving) signal does not contribute.

    Args:
        y ((N,) float): samples [any unit].

    Returns:
        float: noise standard deviation [unit of y] (0 for fewer than 5 samples).
    """
    y = np.asarray(y, dtype=np.float64)
    if y.size < 5:
        return 0.0
    d2 = np.diff(y, 2)
    mad = np.median(np.abs(d2 - np.median(d2)))
    return float(1.482602218505602 * mad / np.sqrt(6.0))


@dataclass(frozen=True)
class StressStrainCurve:
    """A loading curve after contact detection and baseline subtraction.

    Attributes:
        strain ((M,) float): engineering strain from the contact point [dimensionless].
        stress ((M,) float): baseline-subtracted nominal stress F/A0 [Pa] (or the input unit).
        contact_index (int): index of the contact point in the input arrays.
        peak_index (int): index of the peak force in the input arrays (the curve ends there).
        baseline (float): force baseline subtracted [N].
        noise (float): noise of the stress [Pa].
        resolution (float): force resolution expressed as stress [Pa].
        collapsed (bool): the force never rose above the resolution / noise threshold.
        flags (tuple of str): notes on the processing.
    """

    strain: np.ndarray
    stress: np.ndarray
    contact_index: int
    peak_index: int
    baseline: float
    noise: float
    resolution: float
    collapsed: bool
    flags: tuple = ()


def stress_strain_curve(displacement, force, area: float, height: float, *,
                        resolution: float = 1e-3, threshold_sigmas: float = 4.0,
                        collapse_sigmas: float = 6.0) -> StressStrainCurve:
    """Contact point, baseline subtraction, stress and strain of a compression recording.

    ``displacement`` must increase (compression positive) and ``force`` be positive in
    compression; :func:`gelgrain.labdata.reader.read_recording` takes care of the signs.

    Args:
        displacement ((N,) float): plate displacement [m], non-decreasing.
        force ((N,) float): force on the plate [N].
        area (float): initial cross-section A0 [m^2], > 0.
        height (float): initial height H0 [m], > 0.
        resolution (float): force resolution of the gauge [N], >= 0.
        threshold_sigmas (float): contact threshold in units of the force noise [dimensionless].
        collapse_sigmas (float): a peak force below ``max(resolution, collapse_sigmas noise)``
            above the baseline means the sample collapsed before loading [dimensionless].

    Returns:
        StressStrainCurve: the loading part, from the contact point to the peak force.
    """
    d = convert_array(displacement, "displacement", (None,))
    f = convert_array(force, "force", (None,))
    if d.size != f.size:
        raise ValueError(f"displacement and force: lengths {d.size} and {f.size}; expected equal")
    if d.size < 5:
        raise ValueError(f"displacement: {d.size} samples; expected at least 5")
    area = check_real(area, "area", low=0.0, low_open=True)
    height = check_real(height, "height", low=0.0, low_open=True)
    resolution = check_real(resolution, "resolution", low=0.0)
    threshold_sigmas = check_real(threshold_sigmas, "threshold_sigmas", low=0.0)
    collapse_sigmas = check_real(collapse_sigmas, "collapse_sigmas", low=0.0)

    n = f.size
    noise = noise_level(f)
    thr = max(resolution, threshold_sigmas * noise)
    m0 = int(np.clip(n // 20, 3, 50))
    base = float(np.median(f[:m0]))
    peak = int(np.argmax(f))
    contact = 0
    for _ in range(2):  # second pass with the baseline measured before the contact point
        below = np.nonzero(f[: peak + 1] - base <= thr)[0]
        contact = int(below[-1]) if below.size else 0
        if contact >= 3:
            base = float(np.median(f[:contact]))
    flags = []
    collapsed = bool(f[peak] - base <= max(resolution, collapse_sigmas * noise))
    if collapsed:
        flags.append("collapsed")
    if contact == 0 and not collapsed:
        flags.append("loaded_from_start")
    strain = (d[contact: peak + 1] - d[contact]) / height
    stress = (f[contact: peak + 1] - base) / area
    return StressStrainCurve(strain=strain, stress=stress, contact_index=contact,
                             peak_index=peak, baseline=base, noise=noise / area,
                             resolution=resolution / area, collapsed=collapsed,
                             flags=tuple(flags))


@dataclass(frozen=True)
class ModulusFit:
    """Result of :func:`fit_modulus`.

    Attributes:
        E (float): Young's modulus, slope of the linear window [stress unit].
        E_err (float): total uncertainty, ``sqrt(E_se^2 + E_window^2)`` [stress unit].
        E_se (float): standard error of the least-squares slope [stress unit].
        E_window (float): window sensitivity, half the spread of the slopes of the passing
            windows with start +-10 % and end -30 % ... +10 % of the length [stress unit].
        intercept (float): stress at zero strain of the fitted line [stress unit].
        start, stop (int): the window is ``strain[start:stop]`` (indices of the input arrays).
        strain_start, strain_end (float): strain at the first and last sample of the window.
        rms (float): rms residual of the fit in the window [stress unit].
        noise (float): noise level used in the linearity test [stress unit].
        chi2 (float): segment-residual statistic of the chosen window [dimensionless].
        flags (tuple of str): notes, e.g. ``"window_at_end"`` (the linear window reaches the
            end of the data: no stiffening seen).
    """

    E: float
    E_err: float
    E_se: float
    E_window: float
    intercept: float
    start: int
    stop: int
    strain_start: float
    strain_end: float
    rms: float
    noise: float
    chi2: float
    flags: tuple = field(default=())

    @property
    def n_points(self) -> int:
        """Number of samples in the window."""
        return self.stop - self.start

    def line(self, strain):
        """Fitted stress at ``strain`` [stress unit]."""
        return self.intercept + self.E * np.asarray(strain, dtype=np.float64)


def _window_stats(P, i0, i1):
    """Least-squares line over samples [i0, i1) from prefix sums P (6, n+1), broadcasting."""
    s0 = P[0][i1] - P[0][i0]
    sx = P[1][i1] - P[1][i0]
    sy = P[2][i1] - P[2][i0]
    sxx = P[3][i1] - P[3][i0]
    sxy = P[4][i1] - P[4][i0]
    syy = P[5][i1] - P[5][i0]
    with np.errstate(invalid="ignore", divide="ignore"):
        cxx = sxx - sx * sx / s0
        cxy = sxy - sx * sy / s0
        cyy = syy - sy * sy / s0
        b = cxy / cxx
        a = (sy - b * sx) / s0
        rss = np.maximum(cyy - b * cxy, 0.0)
    return s0, a, b, rss, cxx


def fit_modulus(strain, stress, *, noise: float | None = None, resolution: float = 0.0,
                rtol: float = 1e-4, p_value: float = 0.05, n_segments: int = 5,
                min_points: int = 10, start_max: float = 0.4, max_candidates: int = 200
                ) -> ModulusFit:
    """Young's modulus from the longest linear window of a loading curve.

    Args:
        strain ((N,) float): strain, non-decreasing, starting at the contact point
            [dimensionless].
        stress ((N,) float): stress (baseline subtracted) [stress unit, e.g. Pa or reduced].
        noise (float): stress noise standard deviation [stress unit]; ``None`` estimates it
            from second differences (:func:`noise_level`).
        resolution (float): stress resolution; adds ``resolution^2 / 12`` (quantisation) to the
            noise variance [stress unit].
        rtol (float): relative tolerance floor of the segment residuals, as a fraction of the
            stress rise over the window [dimensionless], >= 0.
        p_value (float): false-rejection probability of the linearity test [dimensionless].
        n_segments (int): number of segments of the linearity test, >= 3.
        min_points (int): minimum samples in a window, >= 3.
        start_max (float): the window starts within the first ``start_max`` of the samples
            (to skip a toe region) [dimensionless], in [0, 1).
        max_candidates (int): at most this many candidate starts and ends are tried (evenly
            spread); the best window is then refined at full resolution.

    Returns:
        ModulusFit

    Raises:
        ValueError: too few samples, or no window passes the linearity test.
    """
    x = convert_array(strain, "strain", (None,))
    y = convert_array(stress, "stress", (None,))
    if x.size != y.size:
        raise ValueError(f"strain and stress: lengths {x.size} and {y.size}; expected equal")
    min_points = check_int(min_points, "min_points", low=3)
    n_segments = check_int(n_segments, "n_segments", low=3)
    max_candidates = check_int(max_candidates, "max_candidates", low=10)
    rtol = check_real(rtol, "rtol", low=0.0)
    p_value = check_real(p_value, "p_value", low=0.0, high=1.0, low_open=True, high_open=True)
    start_max = check_real(start_max, "start_max", low=0.0, high=1.0, high_open=True)
    resolution = check_real(resolution, "resolution", low=0.0)
    n = x.size
    need = max(min_points, 2 * n_segments)
    if n < need:
        raise ValueError(f"strain: {n} samples; expected at least {need} to fit a modulus")
    if np.any(np.diff(x) < 0):
        raise ValueError("strain: not non-decreasing; expected a loading curve sorted by strain")
    sig = noise_level(y) if noise is None else check_real(noise, "noise", low=0.0)
    sig2 = sig * sig + resolution * resolution / 12.0
    sig2 = max(sig2, (1e-12 * float(np.max(np.abs(y)))) ** 2, 1e-300)  # round-off floor

    x0 = x[0]
    xs = x - x0  # shift for conditioning
    P = np.zeros((6, n + 1))
    np.cumsum(np.ones(n), out=P[0, 1:])
    np.cumsum(xs, out=P[1, 1:])
    np.cumsum(y, out=P[2, 1:])
    np.cumsum(xs * xs, out=P[3, 1:])
    np.cumsum(xs * y, out=P[4, 1:])
    np.cumsum(y * y, out=P[5, 1:])
    crit = float(stats.chi2.ppf(1.0 - p_value, n_segments - 2))

    def evaluate(i0, i1):
        """chi2 statistic and slope for broadcast index arrays (invalid windows -> inf)."""
        _, a, b, _, cxx = _window_stats(P, i0, i1)
        with np.errstate(invalid="ignore"):
            span = np.abs(b) * (xs[np.clip(i1 - 1, 0, n - 1)] - xs[np.clip(i0, 0, n - 1)])
        tau2 = (rtol * span) ** 2
        chi2 = np.zeros(np.broadcast(i0, i1).shape)
        for k in range(n_segments):
            j0 = i0 + ((i1 - i0) * k) // n_segments
            j1 = i0 + ((i1 - i0) * (k + 1)) // n_segments
            ns = j1 - j0
            with np.errstate(invalid="ignore", divide="ignore"):
                r = (P[2][j1] - P[2][j0] - a * ns - b * (P[1][j1] - P[1][j0])) / ns
                chi2 = chi2 + r * r / (sig2 / ns + tau2)
        bad = (i1 - i0 < need) | ~(cxx > 0) | ~np.isfinite(chi2)
        chi2 = np.where(bad, np.inf, chi2)
        return chi2, b

    # coarse search over a grid of starts and ends
    last_start = max(int(start_max * n), 0)
    starts = np.unique(np.linspace(0, last_start, min(max_candidates, last_start + 1)).astype(int))
    ends = np.unique(np.linspace(need, n, min(max_candidates, n - need + 1)).astype(int))
    I0, I1 = np.meshgrid(starts, ends, indexing="ij")
    chi2, _ = evaluate(I0, I1)
    ok = chi2 <= crit
    if not np.any(ok):
        raise ValueError(f"no linear window of >= {need} samples found (best chi2 = "
                         f"{np.min(chi2):.3g} > {crit:.3g}); the curve is not linear anywhere "
                         "at this noise level: check the data or raise rtol")
    length = np.where(ok, I1 - I0, -1)
    k = int(np.argmax(length))  # first maximum: earliest start among the longest
    b0, b1 = int(I0.flat[k]), int(I1.flat[k])

    # refine at full resolution around the coarse optimum
    step0 = int(starts[1] - starts[0]) if starts.size > 1 else 1
    step1 = int(ends[1] - ends[0]) if ends.size > 1 else 1
    r0 = np.arange(max(b0 - step0, 0), min(b0 + step0, last_start) + 1)
    r1 = np.arange(max(b1 - step1, need), min(b1 + step1, n) + 1)
    R0, R1 = np.meshgrid(r0, r1, indexing="ij")
    chi2r, _ = evaluate(R0, R1)
    okr = chi2r <= crit
    if np.any(okr):
        lr = np.where(okr, R1 - R0, -1)
        kr = int(np.argmax(lr))
        if lr.flat[kr] > b1 - b0:
            b0, b1 = int(R0.flat[kr]), int(R1.flat[kr])

    _, a, b, rss, cxx = _window_stats(P, np.array(b0), np.array(b1))
    nw = b1 - b0
    E = float(b)
    rms = float(np.sqrt(rss / nw))
    se = float(np.sqrt(rss / (nw - 2) / cxx))
    chi2_best = float(evaluate(np.array(b0), np.array(b1))[0])

    # window sensitivity: shift the start by +-10 %, the end by -30 % ... +10 % of the length
    delta = max(2, nw // 10)
    s_alt = np.array([b0 - delta, b0, b0 + delta])
    e_alt = np.array([b1 - 3 * delta, b1 - 2 * delta, b1 - delta, b1, b1 + delta])
    S, T = np.meshgrid(s_alt, e_alt, indexing="ij")
    valid = (S >= 0) & (T <= n) & (T - S >= need)
    S, T = np.clip(S, 0, n), np.clip(T, 0, n)
    chi2_alt, b_alt = evaluate(S, T)
    b_alt = b_alt[valid & (chi2_alt <= crit) & np.isfinite(b_alt)]
    spread = 0.5 * float(np.ptp(b_alt)) if b_alt.size > 1 else 0.0
    flags = []
    if b1 == n:
        flags.append("window_at_end")
    intercept = float(a - b * x0)
    return ModulusFit(E=E, E_err=float(np.hypot(se, spread)), E_se=se, E_window=spread,
                      intercept=intercept, start=b0, stop=b1, strain_start=float(x[b0]),
                      strain_end=float(x[b1 - 1]), rms=rms, noise=float(np.sqrt(sig2)),
                      chi2=chi2_best, flags=tuple(flags))
