"""Simulated laboratory tests: dynamics with walls/gravity/bond lifetime, compression modulus,
slump verdicts and input checks."""

import math

import numpy as np
import pytest

from gelgrain import Box, Packing
from gelgrain.mechanics import MechanicsParams, Sample, Simulation, compress, slump
from gelgrain.mechanics.samples import carve, make_sample, sample_dimensions
from gelgrain.mechanics.shear import largest_cluster
from gelgrain.mechanics.walls import floor_forces, grain_weights, plate_forces
from gelgrain.protocols import paper_protocol


def lattice_sample(nx, ny, nz, a=1.0, typeid=1, lateral=1.0):
    """Simple-cubic lattice of unit grains standing on the floor, spacing a (lateral * a in x
    and y)."""
    g = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"),
                 -1).reshape(-1, 3).astype(float) * a
    g[:, :2] *= lateral
    g[:, 0] -= g[:, 0].mean()
    g[:, 1] -= g[:, 1].mean()
    g[:, 2] += 0.5
    n = len(g)
    pk = Packing(Box(30.0, 30.0, 40.0), g, np.ones(n), typeid=np.full(n, typeid))
    return Sample(pk, "block", (nz - 1) * a + 1.0, nx * ny * a * a, (nx * a, ny * a))


@pytest.fixture(scope="module")
def bulk():
    return paper_protocol(520, seed=3)


def test_two_grains_overdamped_analytic():
    """Two grains relax along their axis: the gap x obeys dx/dt = -2 k x / gamma (each grain
    moves with the pair force), so x_n = x_0 (1 - 2 k dt / gamma)^n for Euler and
    x(t) = x_0 exp(-2 k t / gamma) in continuous time."""
    box = Box.cube(20.0)
    dt, n = 0.01, 1500
    for r0, tid, k in ((1.03, 1, 0.1), (0.9, 0, 1.0)):  # coated well, uncoated overlap
        p = Packing(box, [[0, 0, 5], [r0, 0, 5]], [1.0, 1.0], typeid=[tid, tid])
        sim = Simulation(p, MechanicsParams(gravity=0.0, dt=dt))
        sim.run(n)
        x = sim.positions()
        gap = x[1, 0] - x[0, 0] - 1.0
        assert gap == pytest.approx((r0 - 1) * (1 - 2 * k * dt) ** n, rel=1e-9)
        assert gap == pytest.approx((r0 - 1) * math.exp(-2 * k * dt * n), rel=2e-2)
        assert np.allclose(x[:, 1:], [[0, 5], [0, 5]])  # no motion off the axis


def test_grain_on_floor_overlap():
    """A grain resting on the floor sinks by m g / k_wall."""
    for kw, G, d in ((1.0, 1.0, 1.0), (5.0, 3.0, 1.3)):
        p = Packing(Box.cube(20.0), [[0, 0, 0.5 * d + 0.1]], [d], typeid=[1])
        prm = MechanicsParams(gravity=G, k_wall=kw, dt=0.1)
        sim = Simulation(p, prm)
        sim.run(20000)
        w = G * 0.1 * 0.05 * d**3
        assert 0.5 * d - sim.positions()[0, 2] == pytest.approx(w / kw, rel=1e-8)
        assert grain_weights([d], G, 0.1, 1.05)[0] == pytest.approx(w)


def test_plate_force_balances_floor_and_weight():
    """Static columns pressed by a fixed plate: F_plate = sum of its contact forces, and
    F_floor = F_plate + total weight (separate columns: an sc block is floppy in shear)."""
    s = lattice_sample(3, 3, 3, lateral=3.0)
    prm = MechanicsParams(gravity=2.0, dt=0.1)
    sim = Simulation(s.packing, prm)
    zp = s.height - 0.2  # plate pressing the top layer
    rec = sim.run(30000, plate_z=zp, plate_v=0.0, rec_every=1000)
    x = sim.positions()
    fp_ref = plate_forces(x[:, 2], sim.diam, zp, prm.k_wall).sum()
    ff_ref = floor_forces(x[:, 2], sim.diam, prm.k_wall).sum()
    assert rec[-1, 2] == pytest.approx(fp_ref, rel=1e-6)
    assert rec[-1, 3] == pytest.approx(ff_ref, rel=1e-6)
    assert rec[-1, 2] > 0.005
    assert rec[-1, 3] == pytest.approx(rec[-1, 2] + sim.weight.sum(), rel=1e-6)
    assert sim.fmax < 1e-9


def test_sc_lattice_youngs_modulus():
    """Compression of a fully bonded simple-cubic spring lattice.

    Every nearest-neighbour pair (spacing a = d = 1) is a spring of stiffness k_eff = k_att in
    tension and compression (the coated pair's k is set to k_att); next-nearest neighbours at
    sqrt(2) a are out of range. A column of n_z grains is n_z - 1 springs in series plus the two
    wall contacts (stiffness k_w), and each column carries the load on an area a^2, so

        sigma = F / a^2,  eps = delta / H0,  delta = F ((n_z - 1)/k_eff + 2/k_w),
        E = H0 / (a^2 ((n_z - 1)/k_eff + 2/k_w))  ->  k_eff / a  for n_z -> inf, k_w -> inf,

    with H0 = n_z a. No lateral coupling (NN-only sc is uniaxial): Poisson ratio 0, no bulging.
    """
    nx, ny, nz, kw = 4, 4, 8, 10.0
    s = lattice_sample(nx, ny, nz)
    prm = MechanicsParams(gravity=0.0, k_wall=kw, dt=0.05,
                          pair_params={("coated", "coated"): {"k": 0.1}})
    r = compress(s, prm, v=1e-4, max_strain=0.04, relax_steps=0, n_records=100, n_chunks=4)
    E_th = nz / ((nz - 1) / 0.1 + 2 / kw)
    assert r.fit is not None
    assert r.E == pytest.approx(E_th, rel=5e-3)
    assert np.allclose(r.bulge, 1.0, atol=1e-6)
    assert r.H0 == pytest.approx(nz)


def test_bond_lifetime_breaks_at_rate():
    """Held stretched coated pairs break at rate 1/tau: surviving fraction exp(-t/tau)."""
    m, tau, dt = 300, 50.0, 0.1
    pos = []
    for k in range(m):
        x, y = (k % 20) * 3.0 - 30, (k // 20) * 3.0 - 30
        pos += [[x, y, 10.0], [x + 1.03, y, 10.0]]
    p = Packing(Box(70.0, 70.0, 40.0), pos, np.ones(2 * m), typeid=np.ones(2 * m, int))
    sim = Simulation(p, MechanicsParams(gravity=0.0, tau=tau, dt=dt, seed=7),
                     mobile=np.zeros(2 * m, bool))
    assert sim.num_bonds() == m
    sim.run(int(tau / dt))
    alive = sim.num_bonds() / m
    assert abs(alive - math.exp(-1)) < 4 * math.sqrt(math.exp(-1) * (1 - math.exp(-1)) / m)
    # one list entry per pair (half list, i < j): the bond state is the pair's
    i = np.repeat(np.arange(sim.n), np.diff(sim.start))
    assert np.all(i < sim.nbr)
    assert len(set(zip(i.tolist(), sim.nbr.tolist(), strict=True))) == len(i)
    # a broken bond of a free pair does not re-form while stretched: the pair stays apart
    free = Simulation(p, MechanicsParams(gravity=0.0, tau=1e-9, dt=dt))
    free.run(200)
    assert free.num_bonds() == 0
    x = free.positions()
    assert np.allclose(x[1::2, 0] - x[0::2, 0], 1.03)
    # touching again re-forms it
    q = Packing(Box.cube(20.0), [[0, 0, 5], [0.99, 0, 5]], [1.0, 1.0], typeid=[1, 1])
    sim2 = Simulation(q, MechanicsParams(gravity=0.0, tau=1e9, dt=dt))
    sim2.bond[:] = 0
    sim2.run(1)
    assert sim2.num_bonds() == 1


def _pair_rule_reference(sim, start, nbr, code, t, bond, p_break, seed, step):
    """The pair rule of :mod:`gelgrain._kernels.mechanics` entry by entry, in numpy: forces
    (N, 3) and the updated bond states of the list entries ``bond``."""
    from gelgrain._kernels.mechanics import pair_uniform

    i = np.repeat(np.arange(sim.n), np.diff(start))
    j = nbr.astype(np.int64)
    vec = sim.pos[j] + t[code] - sim.pos[i]
    r = np.linalg.norm(vec, axis=1)
    ti, tj = sim.typeid[i], sim.typeid[j]
    s = 0.5 * (sim.diam[i] + sim.diam[j])
    ext = r - s
    ka = sim.kamat[ti, tj]
    inwell = r < sim.rcmat[ti, tj] * s
    b = bond.copy()
    if sim.use_bonds:
        for p in np.flatnonzero(ka > 0.0):
            if ext[p] < 0.0:  # touching: bonded
                b[p] = 1
            elif not inwell[p]:  # beyond the well: the bond is lost
                b[p] = 0
            elif b[p] == 1 and p_break > 0.0:  # stretched: breaks with probability p_break
                lo, hi = min(i[p], j[p]), max(i[p], j[p])
                if pair_uniform(seed, step, lo, hi) < p_break:
                    b[p] = 0
        inwell &= (ka <= 0.0) | (b == 1)
    coef = np.where(ext < 0.0, sim.kmat[ti, tj], np.where(inwell, ka, 0.0))
    g = (coef * ext / r)[:, None] * vec
    f = np.zeros((sim.n, 3))
    np.add.at(f, i, g)
    np.add.at(f, j, -g)
    return f, b


def test_half_list_forces_match_pair_rule_reference(bulk):
    """The Newton-3 half-list kernel (chunked buffers) gives the forces and bond updates of
    the pair rule evaluated entry by entry, with and without bond states, for 1 and 3
    chunks."""
    from gelgrain._kernels import mechanics as km
    from gelgrain._kernels.cells import build_list, shift_table

    s = make_sample(300, alpha=0.6, bulk=bulk)
    for tau in (None, 5.0):
        sim = Simulation(s.packing, MechanicsParams(tau=tau, gravity=0.0))
        sim.run(50)
        t = shift_table(sim.h)
        sh, nh, ch, _ = build_list(sim.pos, sim.diam, sim.h, sim.factor, 0.3, True)
        args = (sim.pos, sim.diam, sim.typeid, sim.kmat, sim.kamat, sim.rcmat)
        b0 = km.init_bonds(*args[:3], sim.kamat, sim.rcmat, sh, nh, ch, t)
        f_ref, b_ref = _pair_rule_reference(sim, sh, nh, ch, t, b0, 0.3, 11, 7)
        assert np.abs(f_ref).max() > 1e-4
        if tau is not None:  # some pairs bonded, some not, and some bonds broken by the draw
            nb = int(b_ref.sum())
            assert 0 < nb < len(b_ref) and np.any((b0 == 1) & (b_ref == 0))
        for nch in (1, 3):
            bh = b0.copy()
            f = np.zeros((sim.n, 3))
            km.pair_forces_half(*args, sh, nh, ch, t, bh, sim.use_bonds, 0.3,
                                11, 7, np.zeros((nch, sim.n, 3)), f)
            assert np.allclose(f, f_ref, rtol=0, atol=1e-13)
            assert abs(f.sum(axis=0)).max() < 1e-13  # Newton's third law
            assert np.array_equal(bh, b_ref)


def test_carve_cylinder_dimensions(bulk):
    s = carve(bulk, "cylinder", sample_dimensions(300, "cylinder", bulk.n / bulk.box.volume))
    x = s.packing.unwrapped_positions
    D, H = s.info["dims"]
    assert D / H == pytest.approx(74.0 / 42.0)
    assert 250 < s.n < 350
    assert np.all(x[:, 0] ** 2 + x[:, 1] ** 2 < (D / 2) ** 2)
    assert np.min(x[:, 2] - 0.5 * s.packing.diameters) == pytest.approx(0.0, abs=1e-12)
    b = make_sample(300, "block", alpha=0.4, bulk=bulk)
    assert int(b.packing.coated.sum()) == round(0.4 * b.n)
    lx, ly, h = b.info["dims"]
    assert lx == ly and lx / h == pytest.approx(67.8 / 42.5)


def test_largest_cluster_scipy():
    pairs = [[0, 1], [1, 2], [4, 5]]
    nodes = np.array([1, 1, 1, 1, 1, 1], bool)
    assert largest_cluster(6, pairs, nodes) == 3
    assert largest_cluster(6, [], nodes) == 1


@pytest.mark.slow
def test_slump_uncoated_collapses_coated_keeps_shape(bulk):
    s = make_sample(400, alpha=0.0, bulk=bulk, room=3.0)
    r0 = slump(s, MechanicsParams(), n_records=5)
    assert r0.ratio < 0.5 and r0.verdict == "collapsed"
    s1 = make_sample(400, alpha=1.0, bulk=bulk, room=3.0)
    r1 = slump(s1, MechanicsParams(), n_records=5)
    assert r1.ratio > 0.9 and r1.verdict == "keeps shape"


def test_bad_input(bulk):
    s = lattice_sample(5, 5, 5)
    with pytest.raises(ValueError, match="v:"):
        compress(s, MechanicsParams(gravity=0.0), v=-1e-3)
    for eps in (0.0, 1.0, 1.5):
        with pytest.raises(ValueError, match="max_strain"):
            compress(s, MechanicsParams(gravity=0.0), max_strain=eps)
    small = lattice_sample(4, 4, 4)
    with pytest.raises(ValueError, match="at least 100"):
        compress(small, MechanicsParams(gravity=0.0))
    with pytest.raises(ValueError, match="n:"):
        make_sample(50, bulk=bulk)
    with pytest.raises(ValueError, match="shape"):
        make_sample(200, "sphere", bulk=bulk)
    with pytest.raises(ValueError, match="tau"):
        MechanicsParams(tau=-1.0)
