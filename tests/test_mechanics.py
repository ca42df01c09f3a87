"""Simulated laboratory tests on the frictional granular engine: walls and gravity, the plate's
force against Hooke's law, a lattice's Young's modulus, bond lifetimes, slump verdicts with and
without friction, and input checks."""

import math

import numpy as np
import pytest

from gelgrain import Box, Packing
from gelgrain._kernels.granular import KA, MU, MUR
from gelgrain.granular import DEFAULT_MU, DEFAULT_MU_ROLL, TimeStepError
from gelgrain.mechanics import MechanicsParams, Sample, Simulation, compress, slump
from gelgrain.mechanics.samples import carve, make_sample, sample_dimensions
from gelgrain.mechanics.shear import largest_cluster
from gelgrain.mechanics.simulation import inertial_number
from gelgrain.mechanics.slump import heap_ratio
from gelgrain.mechanics.walls import grain_weights, plate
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


def test_params_model_friction_factor():
    """The repose calibration by default, scaled by ``friction`` on grains and walls (0:
    frictionless), the well on the coated pair only."""
    m = MechanicsParams().model(("uncoated", "coated"))
    assert m.mu == DEFAULT_MU and m.mu_roll == DEFAULT_MU_ROLL
    pair, wall = m.tables(("uncoated", "coated"), np.array([0.5, 0.5]))
    ka = pair[:, KA]
    assert ka[3] == 0.1 and np.all(ka[:3] == 0.0)
    m0 = MechanicsParams(friction=0.0).model(("uncoated", "coated"))
    pair0, wall0 = m0.tables(("uncoated", "coated"), np.array([0.5, 0.5]))
    assert np.all(pair0[:, MU] == 0) and np.all(pair0[:, MUR] == 0)
    assert np.all(wall0[:, MU] == 0) and np.all(wall0[:, MUR] == 0)
    assert np.all(wall[:, MU] == 1.0)  # the rough floor
    assert m.bond_lifetime is None
    assert MechanicsParams(tau=5.0).model(("uncoated", "coated"), 5.0).bond_lifetime == 5.0


def test_grain_on_floor_overlap_and_weight():
    """A grain resting on the frictional floor sinks by its weight m g / k_wall, and the
    weight of a grain of the mean mass is G k_att (r_c - 1) <d>."""
    for kw, G, d in ((1.0, 1.0, 1.0), (5.0, 3.0, 1.3)):
        p = Packing(Box.cube(20.0), [[0, 0, 0.5 * d + 0.05]], [d], typeid=[1])
        prm = MechanicsParams(gravity=G, k_wall=kw)
        sim = Simulation(p, prm)
        sim.relax(ftol=1e-14, max_steps=40000)
        w = G * 0.1 * 0.05  # one grain: its mass is the mean
        assert sim.weight[0] == pytest.approx(w, rel=1e-12)
        assert 0.5 * d - sim.positions()[0, 2] == pytest.approx(w / kw, rel=1e-6)
        assert grain_weights([2.0], G, 0.1, 1.05)[0] == pytest.approx(w)


def test_species_densities_set_masses_and_gravity():
    """Each type's density gives its masses; g makes the mean grain's weight G k_att (r_c -
    1) <d>, so the total weight is N times it whatever the densities."""
    pos = [[x, 0.0, 0.5] for x in range(-4, 5)]
    tid = [0, 1] * 4 + [0]
    p = Packing(Box.cube(20.0), pos, np.ones(9), typeid=tid)
    sim = Simulation(p, MechanicsParams(density={"uncoated": 1.0, "coated": 0.5}))
    m = sim.state.masses
    assert m[1] == pytest.approx(0.5 * m[0]) and m[0] == pytest.approx(math.pi / 6)
    assert sim.weight.sum() == pytest.approx(9 * 0.05 * 0.1 * 0.05, rel=1e-12)
    with pytest.raises(ValueError, match="density"):
        Simulation(p, MechanicsParams(density={"sand": 2.0}))


def test_plate_force_hooke_and_balance():
    """Columns pressed by a fixed plate come to rest: the plate's force is Hooke's k_wall
    times the top grains' overlaps and that of springs in series, and the floor carries the
    plate's force plus the weight (separate columns: no load through the sides)."""
    s = lattice_sample(3, 3, 3, lateral=3.0)
    kw = 2.0
    prm = MechanicsParams(gravity=2.0, k_wall=kw)
    sim = Simulation(s.packing, prm)
    zp = s.height - 0.05
    sim.walls = (plate(zp),)
    sim.relax(ftol=1e-13, max_steps=60000)
    wf = sim.run(1, record=True)
    fp = -sim.wall_force(wf, sim.walls[0])
    ff = sim.wall_force(wf, None)
    x = sim.positions()
    top = np.maximum(x[:, 2] + 0.5 - zp, 0.0)
    assert np.count_nonzero(top) == 9
    assert fp == pytest.approx(prm.k_wall * top.sum(), rel=1e-6)
    # springs in series: the column of 3 grains of weight w is shortened by 0.05 =
    # (F + 3w)/k_w + (F + 2w)/k + (F + w)/k + F/k_w, so F = (0.05 - 3w (1/k_w + 1/k)) /
    # (2/k_w + 2/k) per column
    w, k = sim.weight[0], prm.k
    col = (0.05 - 3 * w * (1 / kw + 1 / k)) / (2 / kw + 2 / k)
    assert col > 1e-3
    assert fp == pytest.approx(9 * col, rel=1e-6)
    assert ff == pytest.approx(fp + sim.weight.sum(), rel=1e-6)


def test_sc_lattice_youngs_modulus():
    """Compression of a fully coated simple-cubic lattice at a quasi-static speed.

    Every nearest-neighbour contact (spacing a = d = 1) is a Hooke spring k_n (the coated
    pair's k_n set to 0.1); next-nearest neighbours at sqrt(2) a are out of range. A column
    of n_z grains is n_z - 1 springs in series plus the two wall contacts (stiffness k_w),
    and each column carries the load on an area a^2, so

        sigma = F / a^2,  eps = delta / H0,  delta = F ((n_z - 1)/k_n + 2/k_w),
        E = H0 / (a^2 ((n_z - 1)/k_n + 2/k_w)),

    with H0 = n_z a. No lateral coupling (the uniaxial sc lattice): no bulging. The loading
    is quasi-static (the sound crosses a column in ~20 time units, the test takes 3000), so
    the inertial plate force follows the elastic one.
    """
    nx, ny, nz, kw = 4, 4, 8, 10.0
    s = lattice_sample(nx, ny, nz)
    prm = MechanicsParams(gravity=0.0, k_wall=kw,
                          pair_params={("coated", "coated"): {"k": 0.1}})
    r = compress(s, prm, v=1e-4, max_strain=0.04, relax_steps=0, n_records=100, n_chunks=4)
    E_th = nz / ((nz - 1) / 0.1 + 2 / kw)
    assert r.fit is not None
    assert r.E == pytest.approx(E_th, rel=1e-2)
    assert np.allclose(r.bulge, 1.0, atol=1e-6)
    assert r.H0 == pytest.approx(nz)
    # the floor carries the plate's load (no gravity) once the loading is under way
    late = r.strain > 0.02
    assert np.allclose(r.floor_force[late], r.plate_force[late], rtol=2e-2)
    # no gravity: I at the largest stress reached
    assert r.params["inertial_number"] == pytest.approx(1e-4 / nz / math.sqrt(r.stress.max()))


def test_bond_lifetime_breaks_at_rate():
    """Stretched coated pairs bonded when the lifetime starts break at rate 1/tau: the
    surviving fraction after tau is exp(-1) (binomial tolerance). Heavy grains: the well
    barely moves them over tau."""
    m, tau, dt = 300, 50.0, 0.1
    pos = []
    for k in range(m):
        x, y = (k % 20) * 3.0 - 30, (k // 20) * 3.0 - 30
        pos += [[x, y, 10.0], [x + 1.03, y, 10.0]]
    p = Packing(Box(70.0, 70.0, 40.0), pos, np.ones(2 * m), typeid=np.ones(2 * m, int))
    prm = MechanicsParams(gravity=0.0, dt=dt, seed=7, density={"coated": 1e6})
    sim = Simulation(p, prm)
    assert sim.num_bonds() == m  # the paper's rule: within the well
    sim.start_bond_lifetime(tau)
    assert sim.num_bonds() == m  # all bonded when the lifetime starts
    sim.run(int(tau / dt))
    alive = sim.num_bonds() / m
    assert abs(alive - math.exp(-1)) < 4 * math.sqrt(math.exp(-1) * (1 - math.exp(-1)) / m)
    x = sim.positions()
    assert np.allclose(x[1::2, 0] - x[0::2, 0], 1.03, atol=1e-4)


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


def test_slump_friction_and_coating(bulk):
    """Released under gravity, a fully coated sample keeps its shape; an uncoated one
    slumps and spreads, and less with the calibrated friction than without (frictionless
    grains flow out flat)."""
    kw = {"n_records": 5, "duration": 30.0, "relax_steps": 1000}
    s1 = make_sample(400, alpha=1.0, bulk=bulk, room=3.0)
    r1 = slump(s1, MechanicsParams(), **kw)
    assert r1.ratio > 0.9 and r1.verdict == "keeps shape"
    s0 = make_sample(400, alpha=0.0, bulk=bulk, room=3.0)
    rf = slump(s0, MechanicsParams(), **kw)
    r0 = slump(s0, MechanicsParams(friction=0.0), **kw)
    assert rf.ratio < 0.9 and rf.spread[-1] > 1.1 * rf.spread[0]
    assert r0.ratio < rf.ratio and r0.spread[-1] > rf.spread[-1]
    assert r0.verdict == "collapsed"
    # the frictional heap is no taller than the sample as a cone at the repose angle
    assert rf.collapse_level == pytest.approx(heap_ratio(s0)) and rf.verdict == "collapsed"
    assert r1.params["dt"] < r1.params["t_contact"] / 10


def test_heap_ratio_is_the_cone_of_the_same_volume():
    """A cylinder of radius R and height H as a cone at 45 degrees: the cone's height h
    solves pi R^2 H = pi h^3 / 3, so h / H = (3 R^2 / H^2)^(1/3); a squat sample flatter
    than its heap stays at 1."""
    r, h = 2.0, 10.0
    tall = Sample(None, "cylinder", h, math.pi * r * r, (2 * r,))
    assert heap_ratio(tall, 45.0) == pytest.approx((3 * r * r / h**2) ** (1 / 3), rel=1e-12)
    a = heap_ratio(tall, 20.0)
    assert a < heap_ratio(tall, 25.0) < heap_ratio(tall, 45.0)
    flat = Sample(None, "cylinder", 1.0, math.pi * 100.0, (20.0,))
    assert heap_ratio(flat, 25.0) == 1.0


def test_time_step_and_inertial_number():
    """A time step above a tenth of the contact time is refused by the engine; the inertial
    number is gdot <d> sqrt(rho / P)."""
    s = lattice_sample(5, 5, 5)
    with pytest.raises(TimeStepError, match="dt"):
        compress(s, MechanicsParams(gravity=0.0, dt=1.0), v=1e-3, max_strain=0.01,
                 relax_steps=0)
    assert inertial_number(1e-4, 4e-4, 1.0) == pytest.approx(1e-4 / 0.02)
    assert inertial_number(1e-4, 0.0) == math.inf
    r = compress(s, MechanicsParams(), v=1e-3, max_strain=0.02, relax_steps=0,
                 settle_steps=2000, n_records=20, n_chunks=2)
    P = r.weight / (2 * r.A0)
    assert r.params["pressure"] == pytest.approx(P)
    assert r.inertial_number == pytest.approx(1e-3 / r.H0 * math.sqrt(1.0 / P))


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
    with pytest.raises(ValueError, match="friction"):
        MechanicsParams(friction=-0.5)
    with pytest.raises(ValueError, match="restitution"):
        MechanicsParams(restitution=0.0)


def test_modulus_is_rate_independent_and_a_bond_lifetime_makes_it_rate_dependent():
    """A fully coated cylinder with permanent bonds: E the same within 10% at v = 1e-4
    (quasi-static, I < 1e-3) and ten times faster (measured 0.0595 and 0.0581). With a bond
    lifetime tau = 1000, E rises across v ~ <d> / tau = 1e-3: a loading 5 tau long (v = 1e-4)
    leaves a network of about exp(-5) of its bonds, E about a third of the permanent one
    (measured 0.35; with NUMBA_CPU_NAME=haswell and 3 force chunks no linear window at all);
    one of 0.17 tau (v = 3e-3) keeps it (0.97)."""
    s = make_sample(300, alpha=1.0, seed=1, bulk=paper_protocol(500, seed=3))
    slow = compress(s, MechanicsParams(seed=1), v=1e-4, max_strain=0.1)
    fast = compress(s, MechanicsParams(seed=1), v=1e-3, max_strain=0.1)
    assert slow.inertial_number < 1e-3 and slow.fit is not None and fast.fit is not None
    assert abs(fast.E - slow.E) < 0.1 * slow.E
    aged = compress(s, MechanicsParams(seed=1, tau=1000.0), v=1e-4, max_strain=0.1)
    brief = compress(s, MechanicsParams(seed=1, tau=1000.0), v=3e-3, max_strain=0.1)
    # no modulus at all (the curve lost its linear window with the network) counts as 0
    assert (aged.E if math.isfinite(aged.E) else 0.0) < 0.5 * slow.E
    assert brief.E > 0.9 * slow.E
