"""Thresholds on an alpha grid: where an order parameter crosses a level, where a modulus
departs from ~0, where it jumps."""

from __future__ import annotations

import numpy as np

#: level of beta_c defining the connectivity threshold of the reports
BETA_C_LEVEL = 0.5
#: level of beta_r (proxy, pebble games) defining the rigid thresholds of the reports
BETA_R_LEVEL = 0.15
#: a modulus "departs from ~0" where it has risen by this fraction of its range on the grid
MODULUS_LEVEL = 0.05


def crossing(alphas, values, level: float):
    """First alpha where ``values`` reaches ``level`` (linear interpolation; None if never).

    NaN values are holes of the grid: leading ones are skipped, and a crossing right after a
    hole cannot be located (None)."""
    a = np.asarray(alphas, float)
    v = np.asarray(values, float)
    ok = np.isfinite(v)
    if not ok.any():
        return None
    k0 = int(np.argmax(ok))
    for k in range(k0, len(a)):
        if ok[k] and v[k] >= level:
            if k == k0:
                return float(a[k])
            if not ok[k - 1]:
                return None
            return float(a[k - 1] + (level - v[k - 1]) * (a[k] - a[k - 1]) / (v[k] - v[k - 1]))
    return None


def modulus_onset(alphas, values, level: float = MODULUS_LEVEL):
    """Alpha where a modulus departs from its low-alpha value (~0 for the coated network):
    where (M - M_0) / (M_max - M_0) first reaches ``level``, M_0 the value at the smallest
    alpha with one and M_max the largest (linear interpolation between neighbouring grid
    points). NaN (a state without moduli, e.g. an unconverged relaxation) is a hole, not a 0:
    None if the crossing falls next to a hole (it cannot be located), or if M_max - M_0 < 1e-8
    (a modulus that does not rise on the grid)."""
    v = np.asarray(values, float)
    ok = np.isfinite(v)
    if not ok.any():
        return None
    base, top = float(v[ok][0]), float(v[ok].max())
    if top - base < 1e-8:
        return None
    return crossing(alphas, (v - base) / (top - base), level)


def modulus_jump(alphas, values):
    """Midpoint of the grid interval with the largest rise of log10 of a modulus (values
    floored at 1e-8 x the largest); None with fewer than two values, a modulus ~0 everywhere,
    or when the largest rise spans a hole (NaN) of the grid."""
    a, v = np.asarray(alphas, float), np.asarray(values, float)
    ok = np.isfinite(v)
    if a.size < 2 or not ok.any() or v[ok].max() < 1e-8:
        return None
    f = np.flatnonzero(ok)
    if f.size < 2:
        return None
    lv = np.log10(np.maximum(v[f], 1e-8 * v[f].max()))
    k = int(np.argmax(np.diff(lv)))
    if f[k + 1] - f[k] > 1:  # the largest rise spans a hole: not located
        return None
    return float(0.5 * (a[f[k]] + a[f[k + 1]]))
