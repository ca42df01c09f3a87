"""The angle of repose of a heap: its surface profile and a linear fit over each flank.

For a 2D-like heap (a ridge along y in a thin periodic box, the flanks facing -x and +x): the
surface height h(x) is the top z + d/2 of the highest grain in each x bin above the floor; each
flank is the run of bins on one side of the crest whose height lies between ``lo`` and ``hi``
times the crest height (the toe, where single grains roll out, and the rounded crest are
left out), fitted by least squares h = a + b x. The angle is atan |b| and its standard error
se_b / (1 + b^2) (the slope's, by the fit's residuals, carried through the arctangent).

Example::

    fit = fit_ridge(positions, diameters, floor=0.0)
    fit.angle_deg, fit.angle_err_deg      # the mean of the two flanks and its standard error
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import check_real, convert_array


@dataclass(frozen=True)
class FlankFit:
    """A linear fit h = intercept + slope x over one flank.

    Attributes:
        side (str): "left" (rising towards +x) or "right".
        slope, slope_err (float): b and its standard error [dimensionless].
        intercept (float): a [length].
        angle_deg, angle_err_deg (float): atan |b| and its standard error [degrees].
        x (ndarray): the bins' centres used [length]; ``h`` their heights [length].
    """

    side: str
    slope: float
    slope_err: float
    intercept: float
    angle_deg: float
    angle_err_deg: float
    x: np.ndarray
    h: np.ndarray


@dataclass(frozen=True)
class RidgeFit:
    """The two flanks of a ridge and their mean angle.

    Attributes:
        left, right (FlankFit): the flanks.
        angle_deg (float): the mean of the two flanks' angles [degrees].
        angle_err_deg (float): its standard error from the two fits [degrees].
        crest (float): the crest height above the floor [length].
        x_bins, h_bins (ndarray): the surface profile (bin centres, heights above the floor;
            NaN in empty bins) [length].
    """

    left: FlankFit
    right: FlankFit
    angle_deg: float
    angle_err_deg: float
    crest: float
    x_bins: np.ndarray
    h_bins: np.ndarray


def surface_profile(x, top, x_range, bin_width: float = 1.0):
    """The highest ``top`` in each bin of ``x`` over ``x_range`` = (lo, hi): (centres,
    heights), NaN in empty bins."""
    lo, hi = float(x_range[0]), float(x_range[1])
    nb = max(1, math.floor((hi - lo) / bin_width))
    edges = lo + bin_width * np.arange(nb + 1)
    idx = np.floor((np.asarray(x) - lo) / bin_width).astype(np.int64)
    ok = (idx >= 0) & (idx < nb)
    h = np.full(nb, -np.inf)
    np.maximum.at(h, idx[ok], np.asarray(top)[ok])
    h[~np.isfinite(h)] = np.nan
    return 0.5 * (edges[:-1] + edges[1:]), h


def fit_line(x, y):
    """Least squares y = a + b x: (a, b, standard error of b) with the residuals' variance
    on n - 2 degrees of freedom (NaN for fewer than 3 points)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    n = x.size
    if n < 2:
        return math.nan, math.nan, math.nan
    xm, ym = x.mean(), y.mean()
    sxx = float(np.sum((x - xm) ** 2))
    b = float(np.sum((x - xm) * (y - ym)) / sxx)
    a = float(ym - b * xm)
    if n < 3:
        return a, b, math.nan
    res = y - a - b * x
    se = math.sqrt(float(np.sum(res * res)) / (n - 2) / sxx)
    return a, b, se


def _flank(side, xc, h, sel):
    a, b, se = fit_line(xc[sel], h[sel])
    ang = math.degrees(math.atan(abs(b)))
    err = math.degrees(se / (1.0 + b * b))
    return FlankFit(side, b, se, a, ang, err, xc[sel].copy(), h[sel].copy())


def fit_ridge(positions, diameters, floor: float = 0.0, bin_width: float = 1.0,
              lo: float = 0.2, hi: float = 0.8, x_range=None) -> RidgeFit:
    """Fit the angle of repose to both flanks of a ridge along y (see the module's text).

    Args:
        positions (N, 3): grain centres [length] (x not wrapped across the heap).
        diameters (N,): [length].
        floor (float): z of the floor [length].
        bin_width (float): width of the x bins of the surface profile [length] (about a
            diameter: each bin then holds a surface grain).
        lo, hi (float): the flanks' band of heights, fractions of the crest height,
            0 <= lo < hi <= 1.
        x_range (lo, hi): the x span of the profile (default: the grains' extent).
    """
    pos = convert_array(positions, "positions", (None, 3))
    d = convert_array(diameters, "diameters", (pos.shape[0],))
    bin_width = check_real(bin_width, "bin_width", low=0.0, low_open=True)
    lo = check_real(lo, "lo", low=0.0, high=1.0)
    hi = check_real(hi, "hi", low=0.0, high=1.0)
    if not lo < hi:
        raise ValueError(f"lo, hi: got {lo}, {hi}; expected lo < hi")
    if pos.shape[0] < 3:
        raise ValueError(f"positions: got {pos.shape[0]} grains; expected a heap")
    if x_range is None:
        x_range = (float(pos[:, 0].min()) - 0.5 * bin_width,
                   float(pos[:, 0].max()) + 0.5 * bin_width)
    xc, h = surface_profile(pos[:, 0], pos[:, 2] + 0.5 * d - floor, x_range, bin_width)
    crest = float(np.nanmax(h))
    # the crest's x: the middle of the bins at its top band (a flat top has several)
    top = np.nan_to_num(h, nan=-np.inf) >= hi * crest
    xcrest = float(np.mean(xc[top]))
    band = np.nan_to_num(h, nan=-np.inf) >= lo * crest
    band &= np.nan_to_num(h, nan=np.inf) <= hi * crest
    left = _flank("left", xc, h, band & (xc < xcrest))
    right = _flank("right", xc, h, band & (xc > xcrest))
    for f in (left, right):
        if f.x.size < 3:
            raise ValueError(f"fit_ridge: the {f.side} flank has {f.x.size} bins between "
                             f"{lo} and {hi} of the crest height; expected at least 3 (a "
                             "larger heap, or narrower bins)")
    ang = 0.5 * (left.angle_deg + right.angle_deg)
    err = 0.5 * math.hypot(left.angle_err_deg, right.angle_err_deg)
    return RidgeFit(left, right, ang, err, crest, xc, h)


__all__ = ["FlankFit", "RidgeFit", "fit_line", "fit_ridge", "surface_profile"]
