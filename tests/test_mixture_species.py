"""Per-species size distributions, mixtures, fraction conversions and drawn-before-packing
studies (issue 8)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from gelgrain.mixture import (
    Gaussian,
    LogNormal,
    Mixture,
    Sieve,
    Species,
    Spheroid,
    Uniform,
    convert_fraction,
    equivalent_diameter,
    get_mixture,
    preset,
)
from gelgrain.protocols import diameters
from gelgrain.studies.percolation import StudyParams, run_config


def _mix(dc, du, rc=2.26, ru=2.62):
    return Mixture("t", Species("u", ru, du), Species("c", rc, dc))


def test_conversions_by_hand():
    # coated grains uniform on [1, 1] (d = 1), uncoated d = 2: <d^3> = 1 and 8
    m = _mix(Uniform(1.0, 1.0), Uniform(2.0, 2.0), rc=2.0, ru=3.0)
    # number 0.5 -> volume 1 / (1 + 8); mass 2 / (2 + 24)
    assert m.convert(0.5, "number", "volume") == pytest.approx(1 / 9, rel=1e-12)
    assert m.convert(0.5, "number", "mass") == pytest.approx(2 / 26, rel=1e-12)
    # mass 0.5 -> number: (0.5 / 2) / (0.5 / 2 + 0.5 / 24) = 12 / 13
    assert m.convert(0.5, "mass", "number") == pytest.approx(12 / 13, rel=1e-12)
    # volume 0.2 -> mass: 0.2 * 2 / (0.2 * 2 + 0.8 * 3) = 0.4 / 2.8
    assert m.convert(0.2, "volume", "mass") == pytest.approx(0.4 / 2.8, rel=1e-12)
    a = np.linspace(0, 1, 11)
    for f, t in (("mass", "number"), ("volume", "mass"), ("number", "volume")):
        np.testing.assert_allclose(m.convert(m.convert(a, f, t), t, f), a, atol=1e-14)
    # uniform <d^3> on [a, b]: (b^4 - a^4) / (4 (b - a))
    assert Uniform(1.0, 3.0).moment(3) == pytest.approx((81 - 1) / 8)
    # spheroid: <d^3> = <l> <s^2>
    sp = Spheroid((0.1, 0.3), (0.2, 0.6))
    assert sp.moment(3) == pytest.approx(0.4 * (0.3**3 - 0.1**3) / (3 * 0.2), rel=1e-12)
    assert equivalent_diameter(0.2, 0.4) == pytest.approx((0.4 * 0.04) ** (1 / 3))
    # experiment preset, by hand from the axis ranges: <l> <s^2> per species
    def ls2(s, lg):
        return (lg[0] + lg[1]) / 2 * (s[1] ** 3 - s[0] ** 3) / (3 * (s[1] - s[0]))
    mc = 2.26 * ls2((0.09, 0.29), (0.16, 0.41))
    mu = 2.62 * ls2((0.08, 0.35), (0.23, 0.55))
    exp = preset("experiment")
    assert exp.convert(0.6, "mass", "number") == pytest.approx(
        (0.6 / mc) / (0.6 / mc + 0.4 / mu), rel=1e-12)
    assert 0.74 < exp.convert(0.6, "mass", "number") < 0.78  # the "near 0.75"
    # the mixture's conversion is convert_fraction with the mean grain volumes
    assert convert_fraction(0.6, "mass", "number", volume_coated=mc / 2.26,
                            volume_uncoated=mu / 2.62) \
        == pytest.approx(exp.convert(0.6, "mass", "number"), rel=1e-12)
    assert convert_fraction(0.3, "number", "mass") == pytest.approx(
        _mix(Uniform(1, 1), Uniform(1, 1)).convert(0.3, "number", "mass"), rel=1e-12)
    # equal preset: all bases coincide
    eq = preset("equal")
    assert eq.equal and eq.convert(0.37, "mass", "number") == pytest.approx(0.37)


@pytest.mark.parametrize("dist", [
    Gaussian(0.3, 0.2), Uniform(0.1, 0.4), LogNormal(0.25, 0.3),
    Sieve([0.1, 0.2, 0.3, 0.5], [0.0, 0.3, 0.8, 1.0], basis="mass"),
    Sieve([0.1, 0.2, 0.4], [0.0, 0.5, 1.0], basis="number"),
    Spheroid((0.08, 0.35), (0.23, 0.55)),
])
def test_realised_distributions_match_inputs(dist):
    d = dist.sample(2000, np.random.default_rng(5))
    assert stats.kstest(d, dist.cdf).pvalue > 1e-3
    # the moments used by the conversions match the sample
    assert np.mean(d**3) == pytest.approx(dist.moment(3), rel=0.05)
    assert np.mean(d) == pytest.approx(dist.mean, rel=0.02)
    # a wrong distribution is rejected (the test can fail)
    assert stats.kstest(d * 1.15, dist.cdf).pvalue < 1e-3


def test_sieve_and_gaussian_details():
    # a mass-basis sieve table has more small grains by number than its number-basis twin
    sm = Sieve([0.1, 0.2, 0.4], [0.0, 0.5, 1.0], basis="mass")
    sn = Sieve([0.1, 0.2, 0.4], [0.0, 0.5, 1.0], basis="number")
    assert sm.mean < sn.mean and sn.cdf(0.2) == pytest.approx(0.5)
    # mass passing 0.2 recomputed from the number distribution: int_0.1^0.2 d^3 n(d) / <d^3>
    x = np.linspace(0.1, 0.4, 200001)
    pdf = np.gradient(sm.cdf(x), x)
    w = pdf * x**3
    assert np.trapezoid(w[x <= 0.2], x[x <= 0.2]) / np.trapezoid(w, x) == pytest.approx(
        0.5, abs=2e-3)
    # the Gaussian equals the paper protocol's draw for mean 1
    g = Gaussian(1.0, 0.2, 2.5)
    d = g.sample(500, np.random.default_rng(3))
    np.testing.assert_array_equal(d / d.mean(), diameters(500, "gaussian", 0.2, seed=3))
    assert d.min() >= 0.5 and d.max() <= 1.5
    assert g.cv == pytest.approx(np.std(g.sample(200000, np.random.default_rng(1))), rel=0.01)


def test_draw_counts_and_realised_fractions():
    exp = preset("experiment")
    md = exp.draw(2000, 0.6, "mass", size_seed=2, order_seed=4)
    x = exp.convert(0.6, "mass", "number")
    assert md.n_coated == round(x * 2000) and md.coated.sum() == md.n_coated
    assert md.diameters.mean() == pytest.approx(1.0)
    assert md.realised["mass"] == pytest.approx(0.6, abs=0.03)
    assert md.target["mass"] == pytest.approx(0.6)
    # each species has its own distribution (scaled back to mm)
    dc = md.diameters[md.coated] * md.scale
    du = md.diameters[~md.coated] * md.scale
    assert stats.kstest(dc, exp.coated.sizes.cdf).pvalue > 1e-3
    assert stats.kstest(du, exp.uncoated.sizes.cdf).pvalue > 1e-3
    assert dc.mean() < du.mean()
    # nested draws for one order
    order = np.random.default_rng(0).permutation(500)
    a = exp.draw(500, 0.3, "mass", size_seed=1, order=order)
    b = exp.draw(500, 0.6, "mass", size_seed=1, order=order)
    assert np.all(b.coated[a.coated])


def test_bad_presets_give_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="positive"):
        Uniform(-0.1, 0.3)
    with pytest.raises(ValueError, match="positive"):
        Spheroid((-0.1, 0.2), (0.2, 0.3))
    with pytest.raises(ValueError, match="cannot honour"):
        Gaussian(1.0, 0.5, truncation=2.5)
    with pytest.raises(ValueError, match="density"):
        Species("x", 0.0, Uniform(0.1, 0.2))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        preset("experiment").convert(1.2, "mass", "number")
    with pytest.raises(ValueError, match=r"alpha \(mass fraction\).*\[0\.0, 1\.0\]"):
        preset("experiment").draw(100, -0.1, "mass")
    with pytest.raises(ValueError, match="fraction"):
        StudyParams(alphas=[0.3], fraction="weight")
    with pytest.raises(ValueError, match="replace"):
        StudyParams(alphas=[0.3], mixture="experiment", placement="replace")
    with pytest.raises(ValueError, match="not percent"):
        Sieve([0.1, 0.2], [0.0, 100.0])
    with pytest.raises(ValueError, match="fraction"):
        preset("equal").convert(0.3, "weight", "number")
    with pytest.raises(ValueError, match="mixture"):
        get_mixture("nonexistent")
    f = tmp_path / "bad.toml"
    f.write_text('[uncoated]\ndensity = 2.6\nsizes = {kind = "uniform", low = 0.1, '
                 'high = 0.3}\n[coated]\ndensity = 0\nsizes = {kind = "gaussian", mean = 0.2, '
                 'cv = 0.1}\n')
    with pytest.raises(ValueError, match=r"bad\.toml.*density"):
        get_mixture(str(f))
    f.write_text('[uncoated]\ndensity = 2.6\nsizes = {kind = "gaussian", mean = 0.2, cv = 0.6}'
                 '\n[coated]\ndensity = 2.2\nsizes = {kind = "uniform", low = 0.1, high = 0.3}\n')
    with pytest.raises(ValueError, match="cannot honour"):
        get_mixture(str(f))


def test_toml_round_trip(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text('name = "mine"\n[uncoated]\nname = "silica"\ndensity = 2.62\n'
                 'sizes = {kind = "spheroid", short = [0.08, 0.35], long = [0.23, 0.55]}\n'
                 '[coated]\nname = "kinetic"\ndensity = 2.26\n'
                 'sizes = {kind = "spheroid", short = [0.09, 0.29], long = [0.16, 0.41]}\n')
    m = get_mixture(str(f))
    e = preset("experiment")
    assert m.name == "mine" and not m.equal_sizes
    assert m.convert(0.5, "mass", "number") == e.convert(0.5, "mass", "number")
    assert Mixture.from_dict(m.to_dict()) == m


TINY = {"n": 300, "n_configs": 1, "n_replacements": 1, "alphas": [0.4, 0.6], "rcs": [1.05],
        "rigidity": False}


def test_equal_sizes_drawn_before_packing_equal_plain_replacement():
    """The equal mixture with species drawn before packing (one packing per alpha) gives
    exactly the rows of the paper's replacement after packing, for the same seed."""
    plain = run_config(0, TINY, 7)
    drawn = run_config(0, {**TINY, "placement": "draw", "fraction": "mass"}, 7)
    assert StudyParams.from_dict({**TINY, "placement": "draw"}).drawn
    assert len(plain) == len(drawn) == 2
    for a, b in zip(plain, drawn, strict=True):
        for k, v in a.items():
            assert b[k] == v or (isinstance(v, float) and math.isclose(b[k], v)), k
        assert b["alpha_mass"] == pytest.approx(b["alpha_volume"])  # equal densities
        assert b["alpha_number"] == b["n_coated"] / 300
