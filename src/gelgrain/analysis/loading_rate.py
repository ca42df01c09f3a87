"""E1 and E2 (the paper's branch moduli) and the transition speed v_t of the loading-rate test:
one fit for the laboratory recordings (:mod:`gelgrain.labdata`) and the simulated tests
(:mod:`gelgrain.mechanics`).

E1 is the mean of the per-alpha mean moduli over ``0.4 <= alpha <= 0.5`` and E2 over
``0.6 <= alpha <= 1.0`` (ranges configurable); the transition speed v_t comes from a sigmoid in
log10 v fitted to E1 and E2 together (shared v_t and width):

.. math::

    E_i(v) = E_{i,lo} + \\frac{E_{i,hi} - E_{i,lo}}{1 + \\exp(-(\\log_{10} v - \\log_{10} v_t)/w)}

and ``tau = <d> / v_t`` for a given mean grain size ``<d>``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

__all__ = ["TransitionFit", "branch_moduli", "fit_transition"]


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
