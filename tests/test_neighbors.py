import numpy as np
import pytest
from scipy.spatial import KDTree

from gelgrain import NeighborList, pairs
from gelgrain.errors import NeighborListError

from .conftest import make_random
from .reference import all_pairs, pair_set


@pytest.mark.parametrize("n", [60, 800])  # brute-force fallback and cell list
@pytest.mark.parametrize("tilt", [(0, 0, 0), (0.25, -0.1, 0.2)], ids=["ortho", "triclinic"])
@pytest.mark.parametrize("factor", [1.0, 1.05])
def test_pairs_match_naive(n, tilt, factor):
    p = make_random(n=n, phi=0.55, seed=n, tilt=tilt, aspect=(1.0, 1.3, 0.9))
    pr = pairs(p, factor=factor)
    got = set(zip(pr.i.tolist(), pr.j.tolist(), strict=True))
    want = pair_set(p.positions, p.diameters, p.box.to_matrix(), factor)
    assert got == want
    # stored images reproduce the minimum-image vectors
    vec = p.positions[pr.j] + pr.images @ p.box.to_matrix().T - p.positions[pr.i]
    assert np.allclose(vec, pr.vectors)
    assert np.all(pr.distances < factor * pr.contact_distances)


def test_full_list_is_symmetric_and_contains_skin_pairs():
    p = make_random(n=500, seed=3)
    nl = NeighborList.build(p, factor=1.0, skin=0.3)
    assert nl.num_pairs % 2 == 0
    half = NeighborList.build(p, factor=1.0, skin=0.3, half=True)
    assert 2 * half.num_pairs == nl.num_pairs
    ii = np.repeat(np.arange(p.n), nl.counts)
    fwd = set(zip(ii.tolist(), nl.nbr.tolist(), strict=True))
    assert all((j, i) in fwd for i, j in fwd)


def test_against_scipy_kdtree():
    p = make_random(n=1000, seed=4)
    L = p.box.Lx
    tree = KDTree(p.positions + L / 2, boxsize=L)
    dmax = p.diameters.max()
    cand = tree.query_pairs(dmax, output_type="ndarray")
    i, j = cand[:, 0], cand[:, 1]
    vec = p.box.wrap(p.positions[j] - p.positions[i])
    r = np.linalg.norm(vec, axis=1)
    keep = r < 0.5 * (p.diameters[i] + p.diameters[j])
    want = {(min(a, b), max(a, b)) for a, b in zip(i[keep], j[keep], strict=True)}
    pr = pairs(p)
    assert set(zip(pr.i.tolist(), pr.j.tolist(), strict=True)) == want


def test_box_too_small_raises():
    p = make_random(n=5, phi=0.3, seed=1)
    with pytest.raises(NeighborListError, match="half the box"):
        NeighborList.build(p, factor=1.0, skin=3.0)


def _sorted_half(p, factor, skin, cap_hint=0):
    from gelgrain._kernels import cells as kc

    h = p.box.to_matrix()
    nc = kc.cell_grid(h, factor * p.diameters.max() + skin)
    xd = np.column_stack([p.positions, 0.5 * p.diameters])
    _cell, cstart, order = kc._bin_particles(xd, h, nc)
    xd = np.ascontiguousarray(xd[order])
    start, mid, nbr, code = kc.build_sorted_half(xd, h, nc, cstart, factor, skin, cap_hint)
    return order, nc, cstart, start, mid, nbr, code


@pytest.mark.parametrize("tilt", [(0, 0, 0), (0.25, -0.1, 0.2)], ids=["ortho", "triclinic"])
@pytest.mark.parametrize("cap_hint", [0, 10, 100_000])  # count pass, overflow retry, one pass
def test_sorted_half_shell_list_matches_naive(tilt, cap_hint):
    """The engine's list (cell-sorted particles, 13 + 1 cell stencil, rows split into unshifted
    and shifted pairs) holds every pair of the naive O(N^2) search exactly once, with images
    that reproduce the minimum-image vectors."""
    from gelgrain._kernels import cells as kc

    p = make_random(n=800, phi=0.55, seed=9, tilt=tilt, aspect=(1.0, 1.3, 0.9))
    factor, skin = 1.05, 0.2
    order, nc, cstart, start, mid, nbr, code = _sorted_half(p, factor, skin, cap_hint)
    assert min(nc) >= 3
    # particles are in cell order: cstart partitions them and cell indices do not decrease
    assert np.array_equal(np.sort(order), np.arange(p.n)) and cstart[-1] == p.n
    assert nbr.dtype == np.int32 and code.dtype == np.int8
    ii = np.repeat(np.arange(p.n), np.diff(start))
    # unshifted pairs first in every row
    pos_in_row = np.arange(len(nbr)) - start[ii]
    assert np.all((code == kc.IMAGE_NONE) == (pos_in_row < (mid - start[:-1])[ii]))
    a, b = order[ii], order[nbr]
    got = [(min(x, y), max(x, y)) for x, y in zip(a.tolist(), b.tolist(), strict=True)]
    assert len(got) == len(set(got))
    i, j, v = all_pairs(p.positions, p.box.to_matrix())
    keep = np.linalg.norm(v, axis=1) < factor * 0.5 * (p.diameters[i] + p.diameters[j]) + skin
    assert set(got) == set(zip(i[keep].tolist(), j[keep].tolist(), strict=True))
    h = p.box.to_matrix()
    img = np.stack([code // 9 - 1, (code // 3) % 3 - 1, code % 3 - 1], axis=1)
    vec = p.positions[b] + img @ h.T - p.positions[a]
    ref = p.box.wrap(p.positions[b] - p.positions[a])
    assert np.allclose(vec, ref)


@pytest.mark.parametrize("tilt", [(0, 0, 0), (0.25, -0.1, 0.2)], ids=["ortho", "triclinic"])
@pytest.mark.parametrize("factor,skin", [(1.0, 0.3), (1.05, 0.05), (1.0, 1.0)])
def test_half_pairs_estimate_is_the_ideal_gas_count(tilt, factor, skin):
    """The first build's capacity hint, N/2 rho (4 pi/3) <s^3> with s = factor (r_i + r_j) +
    skin over independent radii, is the expected number of pairs of uniform random positions
    (ideal gas): against the exact count of the naive search, mean over 8 configurations within
    2% (the spread of one count is about 1.5%; a missing factor 2 or a wrong moment is off by
    10% or more); polydisperse radii 0.4..0.6, box with aspect and tilt."""
    from gelgrain._kernels import cells as kc

    ratio = []
    for seed in range(8):
        p = make_random(n=1500, phi=0.4, seed=seed, tilt=tilt, aspect=(1.0, 1.2, 0.9))
        xd = np.column_stack([p.positions, 0.5 * p.diameters])
        est = kc.half_pairs_estimate(xd, p.n, p.box.to_matrix(), factor, skin)
        i, j, v = all_pairs(p.positions, p.box.to_matrix())
        cut = factor * 0.5 * (p.diameters[i] + p.diameters[j]) + skin
        ratio.append(np.count_nonzero(np.linalg.norm(v, axis=1) < cut) / est)
    assert abs(np.mean(ratio) - 1.0) < 0.02, ratio


def test_split_rows_of_small_box_list():
    """Boxes with < 3 cells use build_list + split_rows: same pairs, unshifted first."""
    from gelgrain._kernels import cells as kc

    p = make_random(n=60, phi=0.55, seed=2)
    nl = NeighborList.build(p, factor=1.0, skin=0.3, half=True)
    mid, nbr, code = kc.split_rows(nl.start, nl.nbr, nl.code)
    for i in range(p.n):
        a, m, b = nl.start[i], mid[i], nl.start[i + 1]
        assert np.all(code[a:m] == kc.IMAGE_NONE) and np.all(code[m:b] != kc.IMAGE_NONE)
        assert sorted(zip(nbr[a:b].tolist(), code[a:b].tolist(), strict=True)) == sorted(
            zip(nl.nbr[a:b].tolist(), nl.code[a:b].tolist(), strict=True))


@pytest.mark.parametrize("n", [1, 2, 5, 200, 5000])
def test_pair_displacement_bound_is_sum_of_two_largest(n):
    """The rebuild test of FIRE/overdamped/mechanics: (u_1 + u_2)^2 with u_1 >= u_2 the two
    largest displacements (a pair i != j can close by at most u_i + u_j <= u_1 + u_2)."""
    from gelgrain._kernels.cells import pair_displacement_bound2

    rng = np.random.default_rng(n)
    ref = rng.random((n, 3))
    pos = ref + rng.normal(scale=0.1, size=(n, 3))
    if n >= 5:
        pos[1] = ref[1] + [1.0, 0.0, 0.0]  # a tie for the largest counts twice: (1 + 1)^2
        pos[3] = ref[3] + [0.0, 0.0, -1.0]
    u = np.sort(np.linalg.norm(pos - ref, axis=1))[::-1]
    want = (u[0] + (u[1] if n > 1 else 0.0)) ** 2
    assert pair_displacement_bound2(pos, ref) == pytest.approx(want, rel=1e-12)
    if n >= 5:
        assert want == pytest.approx(4.0)


@pytest.mark.parametrize("nchunk", [1, 3])
@pytest.mark.parametrize("factor", [1.0, 1.05])
def test_filtered_inner_list_matches_naive(factor, nchunk):
    """FIRE's inner list (:func:`filter_pairs` of the ghost-row list): after the particles
    moved (at most 0.05 each, so the skin-0.3 list still holds every pair within cutoff +
    0.1), the filtered pairs are exactly those of the naive O(N^2) search within cutoff +
    0.1; each force chunk keeps its pairs in the outer list's order, from its own first
    entry on."""
    from gelgrain._kernels import cells as kc
    from gelgrain._kernels import fire as kf
    from gelgrain._kernels import pair as kp

    p = make_random(n=800, phi=0.55, seed=4, aspect=(1.0, 1.2, 0.9))
    n, h, skin, inner = p.n, p.box.to_matrix(), 0.3, 0.1
    nc = kc.cell_grid(h, factor * p.diameters.max() + skin)
    xd = np.column_stack([p.positions, 0.5 * p.diameters])
    xd, _, _, _, perm, start, rows, nbr, gsrc, gshift, st = kf.resort_and_build(
        xd, n, np.zeros((n, 3), np.int64), np.zeros(n, np.int64), np.zeros((n, 3)),
        np.arange(n), h, nc, factor, skin, 0)
    assert st == 0 and len(gsrc) > 0
    rng = np.random.default_rng(1)
    u = rng.normal(size=(n, 3))
    xd[:n, :3] += u * (0.05 * rng.random((n, 1)) / np.linalg.norm(u, axis=1)[:, None])
    kp.update_ghosts(xd, n, gsrc, gshift)
    bounds = kp.chunk_bounds(start, nchunk)
    rows2, nbr2 = np.full_like(rows, -1), np.full_like(nbr, -1)
    ranges = np.empty((nchunk, 2), np.int64)
    m2 = kc.filter_pairs(xd, start, rows, nbr, factor, inner, bounds, rows2, nbr2, ranges)
    # a numpy filter of each chunk of the outer list, in its order
    d = np.linalg.norm(xd[nbr, :3] - xd[rows, :3], axis=1)
    keep = d < factor * (xd[rows, 3] + xd[nbr, 3]) + inner
    assert m2 == keep.sum() < 0.8 * len(nbr)
    sel = []
    for c in range(nchunk):
        lo, hi = start[bounds[c]], start[bounds[c + 1]]
        k = np.arange(lo, hi)[keep[lo:hi]]
        assert ranges[c, 0] == lo and ranges[c, 1] == lo + len(k)
        assert np.array_equal(rows2[lo:lo + len(k)], rows[k])
        assert np.array_equal(nbr2[lo:lo + len(k)], nbr[k])
        sel.append(np.arange(lo, lo + len(k)))
    sel = np.concatenate(sel)
    # the naive search at the moved positions (original numbering)
    src = nbr2[sel].astype(np.int64)
    src[src >= n] = gsrc[src[src >= n] - n]
    a, b = perm[rows2[sel]], perm[src]
    got = {(min(x, y), max(x, y)) for x, y in zip(a.tolist(), b.tolist(), strict=True)}
    assert len(got) == m2
    pos = np.empty((n, 3))
    pos[perm] = xd[:n, :3]
    i, j, v = all_pairs(pos, h)
    near = np.linalg.norm(v, axis=1) < factor * 0.5 * (p.diameters[i] + p.diameters[j]) + inner
    assert got == set(zip(i[near].tolist(), j[near].tolist(), strict=True))


@pytest.mark.parametrize("n", [1, 5, 63, 64, 200, 3000])
def test_pair_rows_is_the_row_of_every_entry(n):
    """pair_rows (a prefix sum of row-start marks): rows[p] = i for the entries
    start[i]..start[i + 1] of a CSR list, with empty rows anywhere (first, last, runs of
    them, all)."""
    from gelgrain._kernels.cells import pair_rows

    rng = np.random.default_rng(n)
    for p_empty in (0.0, 0.5, 0.95, 1.0):
        counts = np.where(rng.random(n) < p_empty, 0, rng.integers(1, 9, n))
        if n > 2:
            counts[[0, -1]] = 0
        start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        rows = pair_rows(start)
        assert rows.dtype == np.int32
        assert np.array_equal(rows, np.repeat(np.arange(n), counts))
