"""Stress-strain fitting: contact point, baseline, linear window and its uncertainty."""

import numpy as np
import pytest

from gelgrain.analysis.stress_strain import fit_modulus, noise_level, stress_strain_curve
from gelgrain.labdata.manifest import Geometry
from gelgrain.labdata.synthetic import model_stress, synthetic_recording

GEO = Geometry()  # the paper's 74.0 x 42.0 mm cylinder


def _fit_recording(E, seed, **kw):
    _t, d_mm, f = synthetic_recording(E, seed=seed, **kw)
    c = stress_strain_curve(d_mm * 1e-3, f, GEO.area_m2, GEO.height_m)
    return c, fit_modulus(c.strain, c.stress, noise=c.noise, resolution=c.resolution)


def test_noise_level_white_noise_on_a_trend():
    rng = np.random.default_rng(1)
    x = np.linspace(0, 1, 20000)
    y = 5.0 + 300.0 * x + 0.7 * rng.standard_normal(x.size)
    assert noise_level(y) == pytest.approx(0.7, rel=0.03)
    assert noise_level(3.0 * x + 1.0) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize(("E", "noise_N"), [(20e3, 0.01), (50e3, 0.002), (300e3, 0.002),
                                            (20e3, 0.05)])
def test_modulus_recovered_within_stated_uncertainty(E, noise_N):
    """Toe + linear + exponential stiffening, noise and 1 mN quantisation: |E - E_true| <
    3 E_err for >= 90 % of seeds, and the stated error stays small (< 4 %)."""
    z, rel = [], []
    for seed in range(25):
        _, fit = _fit_recording(E, seed, noise_N=noise_N)
        z.append((fit.E - E) / fit.E_err)
        rel.append(fit.E_err / E)
        assert abs(fit.E - E) / E < 0.05
    z = np.abs(np.array(z))
    assert np.mean(z < 3.0) >= 0.9, z
    assert np.median(rel) < 0.04
    assert np.all(np.array(rel) > 0)


def test_window_stops_before_stiffening_and_after_toe():
    _c, fit = _fit_recording(50e3, 3, noise_N=0.002, toe_strain=0.004, stiff_strain=0.02)
    # the fitted window lies in the linear region (with a margin of a few samples)
    assert fit.strain_end < 0.0225
    assert fit.strain_end > 0.012
    assert fit.strain_start > 0.001
    assert fit.E == pytest.approx(50e3, rel=0.01)


def test_exact_piecewise_linear_finds_the_kink():
    x = np.linspace(0.0, 0.05, 501)
    y = np.where(x < 0.03, 1e4 * x, 1e4 * 0.03 + 5e4 * (x - 0.03))
    fit = fit_modulus(x, y, noise=0.0, rtol=0.0)
    assert fit.E == pytest.approx(1e4, rel=1e-9)
    assert fit.start == 0
    assert 0.029 <= fit.strain_end <= 0.0301
    assert fit.E_se == pytest.approx(0.0, abs=1e-6 * 1e4)
    # with the default relative floor (rtol = 1e-4) the window may run a few samples past
    # the kink, and the stated uncertainty covers the bias
    fit = fit_modulus(x, y, noise=0.0)
    assert abs(fit.E - 1e4) < 3 * fit.E_err
    assert abs(fit.E - 1e4) < 0.02 * 1e4
    assert 0.029 <= fit.strain_end <= 0.032
    # starts are limited to the first start_max of the samples: the steeper (but shorter)
    # second segment cannot win even when it is longer, if it starts too late
    y2 = np.where(x < 0.02, 1e4 * x, 1e4 * 0.02 + 5e4 * (x - 0.02))
    assert fit_modulus(x, y2, noise=0.0, rtol=0.0, start_max=0.3).E == pytest.approx(1e4,
                                                                                rel=1e-9)


def test_fit_matches_polyfit_on_the_chosen_window():
    rng = np.random.default_rng(5)
    x = np.linspace(0, 0.03, 400)
    y = model_stress(x, 4e4) + 2.0 * rng.standard_normal(x.size)
    fit = fit_modulus(x, y)
    xs, ys = x[fit.start:fit.stop], y[fit.start:fit.stop]
    (b, a), cov = np.polyfit(xs, ys, 1, cov="unscaled")
    resid = ys - (a + b * xs)
    se = np.sqrt(resid @ resid / (xs.size - 2) * cov[0, 0])
    assert fit.E == pytest.approx(b, rel=1e-9)
    assert fit.intercept == pytest.approx(a, rel=1e-6, abs=1e-6)
    assert fit.E_se == pytest.approx(se, rel=1e-6)
    assert fit.rms == pytest.approx(np.sqrt(np.mean(resid**2)), rel=1e-6)
    assert fit.n_points == fit.stop - fit.start
    assert np.allclose(fit.line(xs), a + b * xs)


def test_contact_point_and_baseline():
    pre = 0.004
    _t, d_mm, f = synthetic_recording(50e3, seed=2, pre_strain=pre, baseline_N=0.25,
                                     noise_N=0.002, n_samples=1000)
    c = stress_strain_curve(d_mm * 1e-3, f, GEO.area_m2, GEO.height_m)
    assert c.baseline == pytest.approx(0.25, abs=0.002)
    d_contact = d_mm[c.contact_index] * 1e-3
    # the toe starts at pre * H0; the threshold (4 noise) is crossed within a few samples
    step = (d_mm[1] - d_mm[0]) * 1e-3
    assert pre * GEO.height_m - step <= d_contact <= pre * GEO.height_m + 40 * step
    assert c.strain[0] == 0.0
    assert c.stress[0] == pytest.approx(0.0, abs=10 * c.noise + c.resolution)
    assert c.peak_index == int(np.argmax(f))
    assert not c.collapsed


def test_collapsed_sample_is_flagged():
    _t, d_mm, f = synthetic_recording(0.0, seed=4, noise_N=0.0004)
    c = stress_strain_curve(d_mm * 1e-3, f, GEO.area_m2, GEO.height_m, resolution=1e-3)
    assert c.collapsed
    assert "collapsed" in c.flags


def test_units_scale_the_modulus_linearly():
    """Stress in kPa instead of Pa gives E / 1000 with the same window."""
    rng = np.random.default_rng(8)
    x = np.linspace(0, 0.03, 300)
    y = model_stress(x, 3e4) + 1.0 * rng.standard_normal(x.size)
    a = fit_modulus(x, y)
    b = fit_modulus(x, y * 1e-3)
    assert (a.start, a.stop) == (b.start, b.stop)
    assert b.E == pytest.approx(a.E * 1e-3, rel=1e-9)


def test_bad_inputs():
    x = np.linspace(0, 0.01, 50)
    with pytest.raises(ValueError, match="lengths"):
        fit_modulus(x, x[:-1])
    with pytest.raises(ValueError, match="at least"):
        fit_modulus(x[:5], x[:5])
    with pytest.raises(ValueError, match="non-decreasing"):
        fit_modulus(x[::-1], x)
    with pytest.raises(ValueError, match="non-finite"):
        fit_modulus(x, np.where(x > 0.005, np.nan, x))
    with pytest.raises(ValueError, match="p_value"):
        fit_modulus(x, x, p_value=1.5)
    with pytest.raises(ValueError, match="area"):
        stress_strain_curve(x, x, 0.0, 1.0)
    with pytest.raises(ValueError, match="lengths"):
        stress_strain_curve(x, x[:-2], 1.0, 1.0)
    # a curve that is nowhere linear at this noise level
    xx = np.linspace(0, 1, 200)
    with pytest.raises(ValueError, match="no linear window"):
        fit_modulus(xx, np.exp(8 * xx), noise=1e-6, rtol=0.0, min_points=150)
