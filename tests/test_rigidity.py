"""Pebble games (central-force 3D and body-bar) against known frameworks and the numerical
rigidity matrix (ground truth)."""

from __future__ import annotations

import numpy as np
import pytest

from gelgrain.analysis.rigidity import PebbleGame, coated_bonds
from gelgrain.analysis.rigidity_matrix import (
    NumericalRigidity,
    compare_labels,
    frictional_rigidity_matrix,
    numerical_rank,
    rigidity_matrix,
)
from gelgrain.box import Box
from gelgrain.packing import Packing

TET = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]


def game(n, bonds, kind="central"):
    return PebbleGame(kind).compute((n, np.asarray(bonds, np.int64).reshape(-1, 2)))


def numeric(n, bonds, pos):
    b = np.asarray(bonds, np.int64)
    return NumericalRigidity().compute(n, b, pos[b[:, 1]] - pos[b[:, 0]])


def test_tetrahedron_and_octahedron_rigid():
    g = game(4, TET)
    assert g.num_floppy_modes == 0 and g.num_redundant == 0
    assert g.largest_cluster_size == 4 and np.all(g.cluster_idx == 0)
    octa = [(a, b) for a in range(6) for b in range(a + 1, 6) if a // 2 != b // 2]
    g = game(6, octa)
    assert len(octa) == 12 and g.num_floppy_modes == 0 and g.largest_cluster_size == 6
    assert not g.stressed_bonds.any()


def test_two_tetrahedra_sharing_a_vertex():
    bonds = TET + [(a + 3, b + 3) for a, b in TET]
    g = game(7, bonds)
    assert g.num_floppy_modes == 3  # 21 - 12 - 6: rotations about the shared vertex
    assert sorted(g.cluster_sizes.tolist()) == [4, 4]
    lab = g.bond_cluster_idx
    assert len(set(lab[:6])) == 1 and len(set(lab[6:])) == 1 and lab[0] != lab[6]


def test_prism_k5_and_duplicate_bond():
    prism = [(0, 1), (1, 2), (0, 2), (3, 4), (4, 5), (3, 5), (0, 3), (1, 4), (2, 5)]
    g = game(6, prism)
    assert g.num_floppy_modes == 3 and g.largest_cluster_size == 3
    k5 = [(a, b) for a in range(5) for b in range(a + 1, 5)]
    g = game(5, k5)
    assert g.num_redundant == 1 and g.stressed_bonds.all() and g.num_floppy_modes == 0
    g = game(4, [*TET, (0, 1)])
    assert g.num_redundant == 1
    assert g.stressed_bonds.tolist() == [True, False, False, False, False, False, True]


def test_floppy_counts_match_rigidity_matrix_rank():
    rng = np.random.default_rng(1)
    # open chain, square, cube edges: floppy modes from 3n - rank - 6
    for n, bonds in [(4, [(0, 1), (1, 2), (2, 3)]), (4, [(0, 1), (1, 2), (2, 3), (3, 0)]),
                     (8, [(a, b) for a in range(8) for b in range(a + 1, 8)
                          if bin(a ^ b).count("1") == 1])]:
        pos = rng.normal(size=(n, 3))
        rank = numerical_rank(rigidity_matrix(n, bonds, pos[[b for _, b in bonds]]
                                              - pos[[a for a, _ in bonds]]))
        assert game(n, bonds).num_dof == 3 * n - rank


def test_double_banana_is_the_known_limit():
    """Two 'bananas' (two tetrahedra glued on a triangle, minus that triangle's role as a
    bond... here: poles 0, 1 joined to two triangles) share the hinge 0-1 without a bond: 18
    bonds on 8 nodes pass Maxwell counting, so the 3D game calls it rigid, while it has one
    floppy mode (rotation of one banana about the 0-1 axis)."""
    db = [(2, 3), (3, 4), (2, 4)] + [(p, t) for p in (0, 1) for t in (2, 3, 4)]
    db += [(5, 6), (6, 7), (5, 7)] + [(p, t) for p in (0, 1) for t in (5, 6, 7)]
    g = game(8, db)
    assert g.num_floppy_modes == 0 and g.largest_cluster_size == 8  # the game's answer
    pos = np.random.default_rng(3).normal(size=(8, 3))
    nr = numeric(8, db, pos)
    assert nr.num_dof - 6 == 1  # the truth: one floppy mode, two rigid bananas
    assert sorted(nr.cluster_sizes.tolist()) == [5, 5]


@pytest.mark.parametrize("seed", range(6))
def test_random_graphs_agree_with_null_space(seed):
    rng = np.random.default_rng(seed)
    n = 40
    pos = rng.normal(size=(n, 3))
    m = int(rng.integers(60, 130))
    bonds = set()
    while len(bonds) < m:  # geometric-ish graph: nearest neighbours are likelier
        a = int(rng.integers(n))
        d = np.linalg.norm(pos - pos[a], axis=1)
        b = int(np.argsort(d)[int(rng.integers(1, 9))])
        bonds.add((min(a, b), max(a, b)))
    bonds = sorted(bonds)
    g = game(n, bonds)
    nr = numeric(n, bonds, pos)
    assert g.num_dof == nr.num_dof
    # the failed-search regions contain every self-stressed bond; they may hold a few more
    assert np.all(g.stressed_bonds[nr.stressed_bonds])
    assert np.mean(g.stressed_bonds != nr.stressed_bonds) < 0.1
    # small dense random graphs have more hinge-induced clusters than packings (where the
    # bound is 0.5 %, test_packing_clusters_match_null_space)
    assert compare_labels(g.bond_cluster_idx, nr.bond_cluster_idx) < 0.05


def _fcc(cells):
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    g = np.stack(np.meshgrid(*[np.arange(cells)] * 3, indexing="ij"), -1).reshape(-1, 3)
    a = np.sqrt(2.0)  # nearest-neighbour distance 1
    pos = ((g[:, None, :] + base[None]) * a).reshape(-1, 3)
    box = Box.cube(cells * a)
    return Packing(box, pos - box.Lx / 2, np.ones(len(pos)), typeid=np.ones(len(pos), np.int64))


def test_fcc_lattice_rigid_and_wrapping():
    p = _fcc(3)
    g = PebbleGame().compute(p)
    assert len(g.bonds) == 6 * p.n
    assert g.beta_r == 1.0 and g.wrap_dimension == 3 and g.percolates
    assert g.num_redundant == 6 * p.n - (3 * p.n - 6)
    f = PebbleGame("frictional").compute(p)
    assert f.beta_r == 1.0 and f.num_floppy_modes == 0 and f.percolates
    # half coated: the largest cluster is normalised by the number of coated grains
    q = p.replace(typeid=(np.arange(p.n) % 2).astype(np.int64))
    g = PebbleGame().compute(q)
    assert g.largest_cluster_size <= q.coated.sum()
    assert g.beta_r == g.largest_cluster_size / q.coated.sum()


def _plucker_matrix(n, bars, rng):
    """Generic body-bar rigidity matrix: a bar (i, j) along a random line."""
    rows = []
    for i, j in bars:
        pt, d = rng.normal(size=3), rng.normal(size=3)
        r = np.zeros(6 * n)
        r[6 * i:6 * i + 6] = np.r_[d, np.cross(pt, d)]
        r[6 * j:6 * j + 6] = -np.r_[d, np.cross(pt, d)]
        rows.append(r)
    return np.array(rows)


@pytest.mark.parametrize("seed", range(4))
def test_body_bar_game_exact_on_generic_frameworks(seed):
    rng = np.random.default_rng(seed)
    n = 12
    contacts = {tuple(sorted(rng.choice(n, 2, replace=False))) for _ in range(28)}
    # the game reduces two-contact grains (concurrent bars); generic bars need none of them
    while np.any((deg := np.bincount(np.ravel(sorted(contacts)), minlength=n)) == 2):
        a = int(np.flatnonzero(deg == 2)[0])
        b = int(rng.choice([x for x in range(n) if x != a]))
        contacts.add((min(a, b), max(a, b)))
    contacts = sorted(contacts)
    g = game(n, contacts, "frictional")
    rank = numerical_rank(_plucker_matrix(n, [c for c in contacts for _ in range(3)], rng))
    assert g.num_independent == rank


def test_frictional_spheres_known_cases():
    # three mutually touching grains: 9 constraints, 3 spins floppy (18 - 9 - 6)
    pos = np.array([[0, 0, 0], [1, 0, 0], [0.5, np.sqrt(0.75), 0]])
    b = np.array([(0, 1), (1, 2), (0, 2)])
    rank = numerical_rank(frictional_rigidity_matrix(3, b, pos[b[:, 1]] - pos[b[:, 0]]))
    g = game(3, b, "frictional")
    assert rank == 9 and g.num_independent == 9 and g.num_floppy_modes == 3
    # a grain with two contacts spins about the axis through them: 2-contact reduction
    pos = np.array([[0, 0, 0], [1, 0, 0], [0.5, 0.8, 0], [0.5, 0.3, 0.9]])
    b = np.array([*TET[:3], (1, 2), (1, 3), (2, 3)])  # tetrahedron of contacts (all deg 3)
    rank = numerical_rank(frictional_rigidity_matrix(4, b, pos[b[:, 1]] - pos[b[:, 0]]))
    assert game(4, b, "frictional").num_independent == rank == 18


@pytest.fixture(scope="module")
def packing():
    from gelgrain.protocols import paper_protocol

    return paper_protocol(400, seed=3)


@pytest.mark.slow
@pytest.mark.parametrize("alpha", [0.8, 1.0])
def test_packing_clusters_match_null_space(packing, alpha):
    rng = np.random.default_rng(7)
    q = packing.replace(typeid=(rng.random(packing.n) < alpha).astype(np.int64))
    g = PebbleGame().compute(q)
    pr = coated_bonds(q)
    nr = NumericalRigidity().compute(q.n, np.stack([pr.i, pr.j], 1), pr.vectors)
    frac = compare_labels(g.bond_cluster_idx, nr.bond_cluster_idx)
    print(f"alpha={alpha}: bonds {len(pr)}, bonds in different clusters: {frac:.4%}")
    assert frac < 0.005
    # periodic box: a wrapping cluster cannot rotate, up to 3 more independent bonds
    assert 0 <= g.num_dof - nr.num_dof <= 3


@pytest.mark.slow
def test_packing_frictional_rank(packing):
    rng = np.random.default_rng(8)
    q = packing.replace(typeid=(rng.random(packing.n) < 0.6).astype(np.int64))
    g = PebbleGame("frictional").compute(q)
    pr = coated_bonds(q)
    used = np.unique(np.r_[pr.i, pr.j])
    remap = -np.ones(q.n, np.int64)
    remap[used] = np.arange(used.size)
    b = remap[np.stack([pr.i, pr.j], 1)]
    rank = numerical_rank(frictional_rigidity_matrix(used.size, b, pr.vectors,
                                                     q.diameters[used]))
    print(f"frictional: game {g.num_independent} independent bars, rank {rank}")
    assert abs(g.num_independent - rank) <= 3


def test_bad_input():
    with pytest.raises(ValueError, match="kind"):
        PebbleGame("bending")
    with pytest.raises(ValueError, match="network"):
        PebbleGame(network="sand")
    with pytest.raises(ValueError, match="r_c"):
        PebbleGame(r_c=-1.0)
    with pytest.raises(ValueError, match="bonds"):
        game(3, [(0, 3)])
    with pytest.raises(ValueError, match="itself"):
        game(3, [(1, 1)])
    with pytest.raises(AttributeError, match="compute"):
        _ = PebbleGame().cluster_idx
    with pytest.raises(ValueError, match="vectors"):
        rigidity_matrix(2, [(0, 1)], [(0.0, 0.0, 0.0)])
    with pytest.raises(ValueError, match="shapes"):
        compare_labels([0, 1], [0])


def test_largest_cluster_without_bonds_does_not_wrap():
    """Sparse frictional network: the largest rigid 'cluster' can be a lone grain (no bond)."""
    from gelgrain import Box, Packing
    from gelgrain.analysis.rigidity import PebbleGame

    pos = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [3.0, 3.0, 3.0]]
    pk = Packing(Box.cube(8.0), pos, [1.02, 1.02, 1.0], typeid=[1, 1, 1])
    for kind in ("central", "frictional"):
        g = PebbleGame(kind=kind).compute(pk)
        assert g.wrap_dimension == 0 and not g.percolates
