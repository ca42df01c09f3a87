"""Connectivity clusters, exact periodic wrapping and the rigid proxy on known graphs."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from gelgrain.analysis.clusters import Clusters, CoatedContacts
from gelgrain.analysis.proxy import RigidClusters
from gelgrain.box import Box
from gelgrain.neighbors import pairs
from gelgrain.packing import Packing


def coated(box, pos, d=None):
    pos = np.asarray(pos, float)
    d = np.ones(len(pos)) if d is None else np.asarray(d, float)
    return Packing(box, pos, d, typeid=np.ones(len(pos), np.int64))


def sc_lattice(m, a=1.0):
    g = (np.arange(m) - m / 2 + 0.5) * a
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    return pos, Box.cube(m * a)


# --------------------------------------------------------------------------- naive references
def naive_edges(p: Packing, rc: float, mask):
    """All pairs by brute force under the minimum image (orthorhombic), with image vectors."""
    h = p.box.to_matrix()
    hinv = np.linalg.inv(h)
    n = p.n
    out_i, out_j, out_img = [], [], []
    for a in range(n):
        for b in range(a + 1, n):
            if not (mask[a] and mask[b]):
                continue
            dr = p.positions[b] - p.positions[a]
            s = hinv @ dr
            img = -np.rint(s).astype(np.int64)
            v = dr + h @ img
            if np.linalg.norm(v) < rc * 0.5 * (p.diameters[a] + p.diameters[b]):
                out_i.append(a)
                out_j.append(b)
                out_img.append(img)
    return np.array(out_i, int), np.array(out_j, int), np.array(out_img, int).reshape(-1, 3)


def naive_wrap_rank(n, i, j, img, members):
    """BFS unwrapping of one cluster; rank of the loop displacements (np.linalg.matrix_rank)."""
    adj = {x: [] for x in members}
    for a, b, v in zip(i, j, img, strict=True):
        if a in adj and b in adj:
            adj[a].append((b, v))
            adj[b].append((a, -v))
    start = members[0]
    cell = {start: np.zeros(3, int)}
    q = deque([start])
    loops = []
    while q:
        x = q.popleft()
        for y, v in adj[x]:
            c = cell[x] + v
            if y not in cell:
                cell[y] = c
                q.append(y)
            else:
                w = c - cell[y]
                if np.any(w):
                    loops.append(w)
    if not loops:
        return 0, np.zeros(3, bool)
    L = np.array(loops)
    return int(np.linalg.matrix_rank(L)), np.any(L != 0, axis=0)


# --------------------------------------------------------------------------- hand-made graphs
def test_chain_wraps_in_x():
    n = 6
    p = coated(Box(float(n), 10.0, 10.0), [[x - 2.5, 0.0, 0.0] for x in range(n)])
    c = Clusters().compute(p)
    assert c.num_clusters == 1
    assert c.largest_size == n
    assert c.largest_dimension == 1
    assert c.cluster_wraps[0].tolist() == [True, False, False]
    assert c.z_largest == pytest.approx(2.0)
    assert c.beta_c == 1.0


def test_ring_does_not_wrap():
    n = 12
    R = 1.0 / (2 * np.sin(np.pi / n))  # neighbours at distance exactly 1
    t = 2 * np.pi * np.arange(n) / n
    p = coated(Box.cube(20.0), np.c_[R * np.cos(t), R * np.sin(t), np.zeros(n)])
    c = Clusters().compute(p)
    assert c.num_clusters == 1 and c.largest_size == n
    assert c.cluster_contacts[0] == n        # a closed loop: n contacts
    assert c.z_largest == pytest.approx(2.0)
    assert c.largest_dimension == 0 and not c.cluster_wraps.any()


def test_cluster_connected_through_image_but_not_wrapping():
    # 4.5 and -4.5 touch only through the periodic boundary of a box of length 10
    p = coated(Box(10.0, 10.0, 10.0), [[3.5, 0, 0], [4.5, 0, 0], [-4.5, 0, 0], [-3.5, 0, 0]])
    c = Clusters().compute(p)
    assert c.num_clusters == 1
    assert c.largest_dimension == 0
    # unwrapped positions r + h @ offsets form a straight chain of unit spacing
    un = p.positions + c.image_offsets @ p.box.to_matrix().T
    xs = np.sort(un[:, 0])
    assert np.allclose(np.diff(xs), 1.0)


def test_diagonal_chain_wraps_only_through_images_in_two_axes_rank_one():
    # chain along (1, 1, 0) in a square box: it wraps with the single wrap vector (1, 1, 0)
    L = 6.0
    m = 6
    step = L / m
    pos = np.array([[k * step - L / 2 + 0.3, k * step - L / 2 + 0.3, 0.0] for k in range(m)])
    d = np.full(m, step * np.sqrt(2))
    c = Clusters().compute(coated(Box(L, L, 20.0), pos, d))
    assert c.num_clusters == 1
    assert c.largest_dimension == 1
    assert c.cluster_wraps[0].tolist() == [True, True, False]
    w = c.wrap_vectors[0, 0]
    assert abs(w[0]) == 1 and abs(w[1]) == 1 and w[2] == 0 and w[0] == w[1]


def test_two_crossing_chains_rank_two():
    n = 6
    x = [[k - 3.0, 0.0, 0.0] for k in range(n)]
    y = [[0.0, k - 3.0, 0.0] for k in range(n) if k != 3]  # shares the grain at the origin
    pos = np.array(x + y)
    p = coated(Box(float(n), float(n), 10.0), pos)
    c = Clusters().compute(p)
    assert c.num_clusters == 1
    assert c.largest_dimension == 2
    assert c.cluster_wraps[0].tolist() == [True, True, False]


def test_simple_cubic_fully_coated_wraps_three_ways_z6():
    pos, box = sc_lattice(4)
    p = coated(box, pos)
    c = Clusters().compute(p)
    assert c.num_clusters == 1 and c.largest_size == 64
    assert c.largest_dimension == 3
    assert c.cluster_wraps[0].all()
    assert c.z_largest == pytest.approx(6.0)
    r = RigidClusters().compute(p)
    assert r.num_rigid == 64 and r.beta_r == 1.0 and r.largest_dimension == 3
    assert RigidClusters(threshold=7).compute(p).num_rigid == 0


def test_simple_cubic_with_uncoated_plane_wraps_in_two_directions():
    pos, box = sc_lattice(4)
    p = coated(box, pos)
    mask = ~np.isclose(pos[:, 2], pos[:, 2].min())
    c = Clusters().compute(p, mask=mask)
    assert c.num_coated == 48
    assert c.largest_dimension == 2
    assert c.cluster_wraps[0].tolist() == [True, True, False]
    # the three planes are stacked: interior grains have 5 or 4 coated contacts
    assert c.z_largest == pytest.approx(2 * (48 * 2 + 32) / 48)
    # only the middle plane has 4 + 2 = 6 coated contacts: a rigid sheet wrapping in x and y
    r = RigidClusters().compute(p, mask=mask)
    assert r.num_rigid == 16 and r.num_clusters == 1
    assert r.beta_r == pytest.approx(16 / 48)
    assert r.largest_dimension == 2 and r.cluster_wraps[0].tolist() == [True, True, False]


def test_triclinic_box_chain_along_first_vector():
    n = 5
    box = Box(float(n), 6.0, 6.0, xy=0.3, xz=0.1, yz=0.2)
    p = coated(box, [[k - 2.0, 0.0, 0.0] for k in range(n)])
    c = Clusters().compute(p)
    assert c.largest_dimension == 1
    assert c.cluster_wraps[0].tolist() == [True, False, False]


# --------------------------------------------------------------------------- oracles
def random_system(seed, n=300, L=7.0, frac=0.6):
    rng = np.random.default_rng(seed)
    pos = (rng.random((n, 3)) - 0.5) * L
    d = rng.uniform(0.8, 1.2, n)
    typeid = (rng.random(n) < frac).astype(np.int64)
    return Packing(Box.cube(L), pos, d, typeid=typeid)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_labels_and_sizes_match_scipy_and_wraps_match_bfs(seed):
    p = random_system(seed)
    rc = 1.05
    mask = p.coated
    c = Clusters(rc).compute(p)
    i, j, img = naive_edges(p, rc, mask)
    assert c.network.num_contacts == len(i)
    g = coo_matrix((np.ones(len(i)), (i, j)), shape=(p.n, p.n))
    _, lab = connected_components(g, directed=False)
    lab_c = lab[mask]
    comps = np.unique(lab_c)
    ref_sizes = np.sort(np.bincount(lab_c)[comps])[::-1]
    assert np.array_equal(c.cluster_sizes, ref_sizes)
    # same partition: a bijection between labels
    pairs_ = set(zip(c.cluster_idx[mask].tolist(), lab_c.tolist(), strict=True))
    assert len(pairs_) == c.num_clusters == comps.size
    assert np.all(c.cluster_idx[~mask] == -1)
    # wrapping of every cluster against a BFS unwrapping
    for k in range(c.num_clusters):
        members = np.flatnonzero(c.cluster_idx == k).tolist()
        rank, axes = naive_wrap_rank(p.n, i, j, img, members)
        assert c.cluster_dimension[k] == rank
        assert np.array_equal(c.cluster_wraps[k], axes)
    # Z of the largest cluster = 2 E / N from the naive edges
    big = c.cluster_idx == 0
    e = np.count_nonzero(big[i] & big[j])
    assert c.z_largest == pytest.approx(2 * e / big.sum())
    s, ns = c.size_distribution
    assert int(np.sum(s * ns)) == mask.sum()


def test_dense_random_system_has_wrapping_cluster():
    # check the oracle test above is not vacuous: a dense system wraps in 3D
    p = random_system(7, n=500, L=7.0, frac=0.9)
    c = Clusters(1.1).compute(p)
    assert c.largest_dimension == 3


def test_invariant_under_relabelling_and_translation():
    p = random_system(11, n=400, L=7.0, frac=0.7)
    base = Clusters().compute(p)
    rb = RigidClusters(threshold=3).compute(p)
    rng = np.random.default_rng(5)
    perm = rng.permutation(p.n)
    q = Packing(p.box, p.positions[perm], p.diameters[perm], typeid=p.typeid[perm])
    c = Clusters().compute(q)
    assert np.array_equal(c.cluster_sizes, base.cluster_sizes)
    assert np.array_equal(np.sort(c.cluster_dimension), np.sort(base.cluster_dimension))
    assert c.z_largest == pytest.approx(base.z_largest)
    # same partition after undoing the permutation
    pairs_ = set(zip(c.cluster_idx.tolist(), base.cluster_idx[perm].tolist(), strict=True))
    assert len(pairs_) == base.num_clusters + 1  # + the (-1, -1) pair of uncoated grains
    assert RigidClusters(threshold=3).compute(q).num_rigid == rb.num_rigid
    shift = rng.uniform(-10, 10, 3)
    t = Packing(p.box, p.positions + shift, p.diameters, typeid=p.typeid)
    c2 = Clusters().compute(t)
    assert np.array_equal(c2.cluster_idx, base.cluster_idx)
    assert np.array_equal(c2.cluster_dimension, base.cluster_dimension)
    assert np.array_equal(c2.cluster_wraps, base.cluster_wraps)
    r2 = RigidClusters(threshold=3).compute(t)
    assert np.array_equal(r2.cluster_idx, rb.cluster_idx)


def test_rigid_matches_naive_degree_rule():
    p = random_system(4, n=400, L=7.0, frac=0.8)
    i, j, _ = naive_edges(p, 1.05, p.coated)
    deg = np.bincount(i, minlength=p.n) + np.bincount(j, minlength=p.n)
    for thr in (3, 4, 6):
        r = RigidClusters(threshold=thr).compute(p)
        rigid = p.coated & (deg >= thr)
        assert np.array_equal(r.rigid, rigid)
        keep = rigid[i] & rigid[j]
        g = coo_matrix((np.ones(keep.sum()), (i[keep], j[keep])), shape=(p.n, p.n))
        _, lab = connected_components(g, directed=False)
        sizes = np.sort(np.bincount(lab[rigid]))[::-1] if rigid.any() else np.array([], int)
        sizes = sizes[sizes > 0]
        assert np.array_equal(r.cluster_sizes, sizes)
        assert r.beta_r == pytest.approx(sizes[0] / p.coated.sum() if sizes.size else 0.0)


def test_precomputed_neighbors_with_larger_factor_give_same_result():
    p = random_system(9, n=300)
    pr = pairs(p, factor=1.2)
    a = Clusters(1.05).compute(p)
    b = Clusters(1.05).compute(p, neighbors=pr)
    assert np.array_equal(a.cluster_idx, b.cluster_idx)
    assert CoatedContacts(1.05).compute(p, neighbors=pr).num_contacts == a.network.num_contacts


# --------------------------------------------------------------------------- errors
def test_results_before_compute_raise_attribute_error():
    with pytest.raises(AttributeError, match="compute"):
        _ = Clusters().beta_c
    with pytest.raises(AttributeError, match="compute"):
        _ = RigidClusters().beta_r
    with pytest.raises(AttributeError, match="compute"):
        _ = CoatedContacts().degrees


@pytest.mark.parametrize("rc", [0.99, 0.5, -1.0, float("nan")])
def test_rc_below_one_is_rejected(rc):
    with pytest.raises(ValueError, match="rc"):
        Clusters(rc)
    with pytest.raises(ValueError, match="rc"):
        RigidClusters(rc)


def test_bad_mask_and_threshold():
    p = random_system(0, n=50)
    with pytest.raises(TypeError, match="mask"):
        Clusters().compute(p, mask=np.ones(p.n, int))
    with pytest.raises(ValueError, match="mask"):
        Clusters().compute(p, mask=np.ones(p.n + 1, bool))
    with pytest.raises(ValueError, match="threshold"):
        RigidClusters(threshold=-1)
    with pytest.raises(TypeError, match="neighbors"):
        Clusters().compute(p, neighbors=[1, 2])


def test_nothing_coated_gives_zeros():
    p = random_system(0, n=50, frac=0.0)
    c = Clusters().compute(p)
    assert c.num_clusters == 0 and c.beta_c == 0.0 and c.z_largest == 0.0
    assert c.largest_dimension == 0
    assert RigidClusters().compute(p).beta_r == 0.0
