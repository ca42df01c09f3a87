import numpy as np
import pytest
from scipy.spatial import KDTree

from gelgrain import NeighborList, pairs
from gelgrain.errors import NeighborListError

from .conftest import make_random
from .reference import pair_set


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
