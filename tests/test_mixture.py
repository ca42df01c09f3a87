"""Coated/uncoated mixtures: replacement draws and mass <-> number fraction conversion."""

from __future__ import annotations

import numpy as np
import pytest

from gelgrain.box import Box
from gelgrain.mixture import (
    DENSITY_COATED,
    DENSITY_UNCOATED,
    coat,
    coated_mask,
    convert_fraction,
    n_coated,
    replacement_order,
    replacement_seeds,
)
from gelgrain.packing import Packing


@pytest.fixture
def packing():
    rng = np.random.default_rng(0)
    n = 101
    return Packing(Box.cube(8.0), (rng.random((n, 3)) - 0.5) * 8, rng.uniform(0.8, 1.2, n))


@pytest.mark.parametrize("alpha", [0.0, 0.05, 0.3, 0.5, 0.77, 1.0])
def test_exact_number_of_coated_grains(packing, alpha):
    q = coat(packing, alpha, seed=3)
    assert int(q.coated.sum()) == round(alpha * packing.n) == n_coated(packing.n, alpha)
    names = np.array(q.types)[q.typeid]
    assert np.count_nonzero(names == "coated") == round(alpha * packing.n)
    assert np.count_nonzero(names == "uncoated") == packing.n - round(alpha * packing.n)
    # only types change
    assert np.array_equal(q.positions, packing.positions)
    assert np.array_equal(q.diameters, packing.diameters)
    assert q.metadata["mixture"]["alpha"] == alpha
    assert not packing.coated.any()  # input untouched


def test_draws_reproducible_independent_and_nested(packing):
    a = coat(packing, 0.4, seed=1).coated
    b = coat(packing, 0.4, seed=1).coated
    c = coat(packing, 0.4, seed=2).coated
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    small = coated_mask(packing.n, 0.2, seed=1)
    assert np.all(a[small])  # nested: same order, more grains
    s1, s2 = replacement_seeds(5, 2)
    assert not np.array_equal(replacement_order(50, s1), replacement_order(50, s2))
    again = replacement_seeds(5, 2)
    assert np.array_equal(replacement_order(50, s1), replacement_order(50, again[0]))


def test_each_grain_equally_likely_to_be_coated():
    n, alpha, draws = 20, 0.3, 4000
    counts = np.zeros(n)
    for s in replacement_seeds(123, draws):
        counts += coated_mask(n, alpha, seed=s)
    freq = counts / draws
    # binomial standard error sqrt(0.3*0.7/4000) = 0.0072; allow 5 sigma
    assert np.all(np.abs(freq - alpha) < 0.037)


def test_order_argument(packing):
    order = np.arange(packing.n)[::-1].copy()
    m = coated_mask(packing.n, 0.1, order=order)
    assert np.array_equal(np.flatnonzero(m), np.arange(packing.n - 10, packing.n))
    with pytest.raises(ValueError, match="permutation"):
        coated_mask(packing.n, 0.1, order=np.zeros(packing.n, int))


def test_types_added_when_missing():
    p = Packing(Box.cube(5.0), np.zeros((4, 3)), np.ones(4), types=("A",))
    q = coat(p, 0.5, seed=0)
    assert "coated" in q.types and "uncoated" in q.types
    assert int(q.coated.sum()) == 2


# --------------------------------------------------------------------------- mass fractions
def test_equal_sizes_reduce_to_density_ratio():
    w = np.linspace(0, 1, 11)
    x = convert_fraction(w, "mass", "number")
    ref = (w / DENSITY_COATED) / (w / DENSITY_COATED + (1 - w) / DENSITY_UNCOATED)
    assert np.allclose(x, ref)
    assert convert_fraction(0.5, "mass", "number") == pytest.approx(2.62 / (2.62 + 2.26))
    # lighter coated grains: more of them per unit mass
    assert np.all(x[1:-1] > w[1:-1])
    assert convert_fraction(0.0) == 0.0 and convert_fraction(1.0) == 1.0
    # equal densities and volumes: every basis is the same fraction
    for frm in ("number", "volume", "mass"):
        for to in ("number", "volume", "mass"):
            assert convert_fraction(0.4, frm, to, density_coated=2.0,
                                    density_uncoated=2.0) == pytest.approx(0.4)


def test_mass_number_conversion_by_hand():
    # equal grain volumes: n_c/n = (m_c/rho_c) / (m_c/rho_c + m_u/rho_u)
    # alpha_m = 0.6: (0.6/2.26) / (0.6/2.26 + 0.4/2.62) = 0.265487 / (0.265487 + 0.152672)
    hand = (0.6 / 2.26) / (0.6 / 2.26 + 0.4 / 2.62)
    assert convert_fraction(0.6, "mass", "number") == pytest.approx(hand, rel=1e-12)
    assert hand == pytest.approx(0.634895, abs=1e-6)  # 0.265487 / 0.418159
    # coated grains half the volume: (1/(2.26*0.5)) / (1/1.13 + 1/2.62) = 2.62/(2.62+1.13)
    assert convert_fraction(0.5, "mass", "number", volume_coated=0.5) == pytest.approx(
        2.62 / 3.75)
    # volume fraction of half-volume coated grains at number fraction 1/2: 0.5 / 1.5
    assert convert_fraction(0.5, "number", "volume", volume_coated=0.5) == pytest.approx(1 / 3)


def test_general_size_distributions_by_explicit_masses():
    rng = np.random.default_rng(2)
    du = rng.uniform(0.23, 0.55, 5000)  # mm, ordinary sand long diameters
    dc = rng.uniform(0.16, 0.41, 3000)  # mm, coated sand long diameters
    mu = DENSITY_UNCOATED * np.pi / 6 * du**3
    mc = DENSITY_COATED * np.pi / 6 * dc**3
    # a mixture of these grains with a known composition
    w = mc.sum() / (mc.sum() + mu.sum())
    x_true = dc.size / (dc.size + du.size)
    vols = {"volume_uncoated": np.mean(np.pi / 6 * du**3),
            "volume_coated": np.mean(np.pi / 6 * dc**3)}
    assert convert_fraction(w, "mass", "number", **vols) == pytest.approx(x_true)
    assert convert_fraction(x_true, "number", "mass", **vols) == pytest.approx(w)
    vc, vu = np.pi / 6 * dc**3, np.pi / 6 * du**3
    assert convert_fraction(x_true, "number", "volume", **vols) == pytest.approx(
        vc.sum() / (vc.sum() + vu.sum()))


def test_round_trip():
    w = np.array([0.0, 0.1, 0.23, 0.6, 0.9, 1.0])
    kw = {"density_coated": 3.0, "density_uncoated": 2.0, "volume_coated": 0.9**3,
          "volume_uncoated": 1.1**3}
    for frm, to in (("mass", "number"), ("volume", "mass"), ("number", "volume")):
        x = convert_fraction(w, frm, to, **kw)
        np.testing.assert_allclose(convert_fraction(x, to, frm, **kw), w, atol=1e-14)


# --------------------------------------------------------------------------- errors
@pytest.mark.parametrize("alpha", [-0.01, 1.01, float("nan"), float("inf")])
def test_alpha_outside_unit_interval(packing, alpha):
    with pytest.raises(ValueError, match="alpha"):
        coat(packing, alpha, seed=0)


def test_bad_inputs():
    with pytest.raises(TypeError, match="alpha"):
        n_coated(10, "0.3")
    with pytest.raises(ValueError, match="alpha_mass"):
        convert_fraction(1.5, "mass", "number")
    with pytest.raises(ValueError, match="alpha_number"):
        convert_fraction([-0.1, 0.2], "number", "mass")
    with pytest.raises(ValueError, match="density_coated"):
        convert_fraction(0.3, density_coated=0.0)
    with pytest.raises(ValueError, match="volume_coated"):
        convert_fraction(0.3, volume_coated=-1.0)
    with pytest.raises(ValueError, match="frm"):
        convert_fraction(0.3, "weight", "number")
    with pytest.raises(ValueError, match="n_draws"):
        replacement_seeds(0, 0)
