"""Newman-Ziff sweep vs the direct method, face-to-face spanning, and a generated packing."""

from __future__ import annotations

import numpy as np
import pytest

from gelgrain.analysis.clusters import Clusters
from gelgrain.analysis.percolation import NewmanZiff, Percolation, default_alphas, direct
from gelgrain.analysis.proxy import RigidClusters
from gelgrain.box import Box
from gelgrain.mixture import coat, coated_mask, replacement_order
from gelgrain.neighbors import pairs
from gelgrain.packing import Packing
from gelgrain.protocols import random_packing


def dense_random(seed, n=600, phi=0.6):
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.8, 1.2, n)
    return random_packing(d / d.mean(), phi, seed=seed)


def test_default_alphas_grid():
    a = default_alphas()
    assert a.size == 20 and a[0] == 0.05 and a[-1] == 1.0
    assert np.allclose(np.diff(a), 0.05)


@pytest.mark.parametrize("seed", [0, 1])
def test_newman_ziff_equals_direct_on_grid(seed):
    p = dense_random(seed)
    order = replacement_order(p.n, seed + 10)
    pr = pairs(p, factor=1.05)
    nz = NewmanZiff(alphas=default_alphas()).compute(p, order=order, neighbors=pr)
    ref = direct(p, default_alphas(), order, neighbors=pr)
    assert np.allclose(nz.beta_c, ref["beta_c"], rtol=0, atol=1e-15)
    assert np.allclose(nz.z_cluster, ref["z_cluster"], rtol=0, atol=1e-12)
    assert np.array_equal(nz.dimension_c, ref["dimension_c"])
    assert np.allclose(nz.beta_r, ref["beta_r"], rtol=0, atol=1e-15)
    assert np.array_equal(nz.dimension_r, ref["dimension_r"])
    assert np.array_equal(nz.num_rigid, ref["num_rigid"])
    # not vacuous: the sweep goes through both transitions
    assert nz.beta_c[0] < 0.5 < nz.beta_c[-1]
    assert nz.dimension_c[-1] == 3 and nz.beta_r[0] < 0.05 and nz.beta_r[-1] > 0.2


def test_newman_ziff_largest_size_at_every_k():
    p = dense_random(3, n=150)
    order = replacement_order(p.n, 4)
    pr = pairs(p, factor=1.05)
    nz = NewmanZiff(alphas=[0.5]).compute(p, order=order, neighbors=pr)
    for k in range(p.n + 1):
        m = np.zeros(p.n, bool)
        m[order[:k]] = True
        c = Clusters().compute(p, mask=m, neighbors=pr)
        r = RigidClusters().compute(p, mask=m, neighbors=pr)
        assert nz.largest_sizes[k] == c.largest_size, k
        assert nz.largest_rigid_sizes[k] == r.largest_size, k
    a, b = nz.beta_c_curve
    assert a.size == p.n and b[-1] == nz.largest_sizes[-1] / p.n


def test_newman_ziff_seed_and_unordered_alphas():
    p = dense_random(5, n=300)
    a = [0.6, 0.2, 0.4]
    nz = NewmanZiff(alphas=a).compute(p, seed=7)
    nz2 = NewmanZiff(alphas=sorted(a)).compute(p, seed=7)
    assert np.array_equal(nz.order, replacement_order(p.n, 7))
    assert np.allclose(nz.beta_c, nz2.beta_c[[2, 0, 1]])
    # direct computation with coat() using the same seed
    for s, alpha in enumerate(a):
        q = coat(p, alpha, seed=7)
        assert Clusters().compute(q).beta_c == pytest.approx(nz.beta_c[s])
        assert RigidClusters().compute(q).beta_r == pytest.approx(nz.beta_r[s])


def test_wrap_axes_on_lattice_sweep():
    g = np.arange(4.0) - 1.5
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    p = Packing(Box.cube(4.0), pos, np.ones(64))
    nz = NewmanZiff(alphas=[0.0, 1.0]).compute(p, seed=0)
    assert nz.beta_c.tolist() == [0.0, 1.0]
    assert nz.z_cluster.tolist() == [0.0, 6.0]
    assert nz.wrap_axes_c[1].all() and not nz.wrap_axes_c[0].any()
    assert nz.dimension_r.tolist() == [0, 3] and nz.wrap_r.tolist() == [False, True]


# --------------------------------------------------------------------------- spanning
def test_face_to_face_spanning_vs_wrapping():
    # a chain through the whole box along x: wraps (periodic) and spans (open sample)
    n = 6
    chain = Packing(Box(float(n), 10.0, 10.0), [[k - 2.5, 0.0, 0.0] for k in range(n)],
                    np.ones(n), typeid=np.ones(n, int))
    per = Percolation().compute(chain)
    assert per.percolates and per.dimension == 1 and per.spans.tolist() == [True, False, False]
    opn = Percolation(periodic=False).compute(chain)
    assert opn.percolates and opn.spans.tolist() == [True, False, False]
    # a short chain across the periodic boundary: neither wraps nor spans the open sample
    short = Packing(Box(10.0, 10.0, 10.0), [[3.5, 0, 0], [4.5, 0, 0], [-4.5, 0, 0]],
                    np.ones(3), typeid=np.ones(3, int))
    assert not Percolation().compute(short).percolates
    o = Percolation(periodic=False).compute(short)
    assert not o.percolates and o.clusters.num_clusters == 2  # the image bond is cut


def test_spanning_but_not_wrapping_chain():
    # a chain with a step in y: its ends touch both x faces (0.4 < r_c d / 2 away), but across
    # the boundary they are 1.28 apart (no contact), so it spans the open sample without wrapping
    pos = [[-2.0, 0, 0], [-1.0, 0, 0], [0.0, 0, 0], [1.0, 0, 0], [1.0, 1.0, 0], [2.0, 1.0, 0]]
    p = Packing(Box(4.8, 10.0, 10.0), pos, np.ones(6), typeid=np.ones(6, int))
    per = Percolation().compute(p)
    assert per.clusters.num_clusters == 1 and not per.percolates
    assert Percolation(periodic=False).compute(p).spans.tolist() == [True, False, False]


def test_lattice_spans_three_axes_and_rigid_kind():
    g = np.arange(4.0) - 1.5
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    p = Packing(Box.cube(4.0), pos, np.ones(64), typeid=np.ones(64, int))
    o = Percolation(periodic=False).compute(p)
    assert o.spans.all() and o.dimension == 3
    # open sample: surface grains lose contacts, so nothing has 6 coated contacts except the
    # 8 interior ones (a 2x2x2 rigid block that does not span)
    r = Percolation(kind="rigid", periodic=False).compute(p)
    assert r.clusters.num_rigid == 8 and not r.percolates
    assert Percolation(kind="rigid").compute(p).dimension == 3


# --------------------------------------------------------------------------- generated packing
@pytest.fixture(scope="module")
def packing2000():
    from gelgrain.protocols import paper_protocol

    return paper_protocol(2000, seed=3)


@pytest.mark.slow
def test_generated_packing_beta_c_crosses_half_between_02_and_04(packing2000):
    p = packing2000
    pr = pairs(p, factor=1.05)
    bc = []
    for s in range(3):
        nz = NewmanZiff(alphas=[0.2, 0.4]).compute(p, seed=s, neighbors=pr)
        bc.append(nz.beta_c)
    bc = np.mean(bc, axis=0)
    assert bc[0] < 0.5 < bc[1]
    # and each single draw too (the transition is sharp at N = 2000)
    nz = NewmanZiff(alphas=[0.2, 0.4]).compute(p, seed=99, neighbors=pr)
    assert nz.beta_c[0] < 0.5 < nz.beta_c[1]
    assert nz.wrap_c.tolist() == [False, True]


# --------------------------------------------------------------------------- errors
@pytest.mark.parametrize("alphas", [[-0.1], [1.2], [0.5, float("nan")]])
def test_alpha_outside_unit_interval(alphas):
    with pytest.raises(ValueError, match="alphas"):
        NewmanZiff(alphas=alphas)


def test_bad_arguments():
    p = dense_random(0, n=50)
    with pytest.raises(ValueError, match="rc"):
        NewmanZiff(rc=0.9)
    with pytest.raises(ValueError, match="rc"):
        Percolation(rc=0.95)
    with pytest.raises(ValueError, match="kind"):
        Percolation(kind="rigidity")
    with pytest.raises(ValueError, match="order"):
        NewmanZiff().compute(p, order=np.zeros(p.n, int))
    with pytest.raises(ValueError, match="order"):
        NewmanZiff().compute(p, order=np.arange(p.n + 1))
    with pytest.raises(AttributeError, match="compute"):
        _ = NewmanZiff().beta_c
    with pytest.raises(AttributeError, match="compute"):
        _ = Percolation().percolates
    with pytest.raises(ValueError, match="alpha"):
        coated_mask(10, 1.5, seed=0)
