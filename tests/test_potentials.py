import numpy as np
import pytest

from gelgrain import Harmonic, potentials

from .conftest import make_random
from .reference import energy_forces


@pytest.mark.parametrize("shift", [False, True])
@pytest.mark.parametrize("tilt", [(0, 0, 0), (0.2, 0.1, -0.1)], ids=["ortho", "triclinic"])
def test_energy_forces_virial_match_naive(shift, tilt):
    p = make_random(n=400, phi=0.62, seed=7, tilt=tilt)
    pot = Harmonic(k=1.0, k_att=0.1, rc=1.05, shift_well=shift)
    e, f = potentials.energy_and_forces(p, pot)
    e0, f0, w0 = energy_forces(p.positions, p.diameters, p.typeid, p.box.to_matrix(), shift=shift)
    assert e == pytest.approx(e0, rel=1e-12)
    assert np.allclose(f, f0, atol=1e-12)
    assert np.allclose(potentials.virial(p, pot), w0, atol=1e-10)
    # the attraction really acts on this configuration
    _, f_noatt = potentials.energy_and_forces(p, Harmonic(k_att=0.0))
    assert np.max(np.abs(f - f_noatt)) > 1e-4


def test_forces_are_minus_gradient():
    p = make_random(n=150, phi=0.6, seed=11)
    pot = Harmonic(k=1.0, k_att=0.1, rc=1.05, shift_well=True)
    _, f = potentials.energy_and_forces(p, pot)
    h = 1e-6
    rng = np.random.default_rng(0)
    for idx in rng.choice(p.n, 25, replace=False):
        for a in range(3):
            xp = p.positions.copy()
            xp[idx, a] += h
            xm = p.positions.copy()
            xm[idx, a] -= h
            ep = potentials.energy(p.replace(positions=xp), pot)
            em = potentials.energy(p.replace(positions=xm), pot)
            assert -(ep - em) / (2 * h) == pytest.approx(f[idx, a], abs=1e-6)


def test_newton_third_law_and_invariances():
    p = make_random(n=300, phi=0.63, seed=5)
    pot = Harmonic()
    e, f = potentials.energy_and_forces(p, pot)
    assert np.allclose(f.sum(axis=0), 0.0, atol=1e-12)
    # translation by an arbitrary vector and by a box vector
    shift = np.array([0.37, -1.1, 2.3]) + p.box.to_matrix()[:, 1]
    e2, f2 = potentials.energy_and_forces(p.replace(positions=p.positions + shift), pot)
    assert e2 == pytest.approx(e, rel=1e-12)
    assert np.allclose(f2, f, atol=1e-12)
    perm = np.random.default_rng(1).permutation(p.n)
    q = p.replace(positions=p.positions[perm], diameters=p.diameters[perm], typeid=p.typeid[perm],
                  images=p.images[perm])
    e3, f3 = potentials.energy_and_forces(q, pot)
    assert e3 == pytest.approx(e, rel=1e-12)
    assert np.allclose(f3, f[perm], atol=1e-12)


def test_pair_terms_analytic():
    pot = Harmonic(k=2.0, k_att=0.1, rc=1.05)
    u, du = pot.pair_energy(0.9, 1.0)
    assert u == pytest.approx(0.5 * 2.0 * 0.01) and du == pytest.approx(-0.2)
    u, du = pot.pair_energy(1.03, 1.0, attract=True)
    assert u == pytest.approx(0.5 * 0.1 * 0.03**2) and du == pytest.approx(0.1 * 0.03)
    assert pot.pair_energy(1.03, 1.0, attract=False) == (0.0, 0.0)
    assert pot.pair_energy(1.06, 1.0, attract=True) == (0.0, 0.0)


@pytest.mark.parametrize("tilt", [(0, 0, 0), (0.1, 0.05, -0.1)], ids=["ortho", "triclinic"])
def test_virial_pressure_is_minus_dU_dV(tilt):
    p = make_random(n=300, phi=0.66, seed=9, tilt=tilt)
    pot = Harmonic(k_att=0.1, shift_well=True)
    eps = 1e-6

    def e_scaled(f):
        return potentials.energy(p.replace(box=p.box.scaled(f), positions=p.positions * f), pot)

    v = p.box.volume
    dudv = (e_scaled(1 + eps) - e_scaled(1 - eps)) / (v * ((1 + eps) ** 3 - (1 - eps) ** 3))
    assert potentials.pressure(p, pot) == pytest.approx(-dudv, rel=1e-5)
    s = potentials.stress(p, pot)
    assert np.allclose(s, s.T, atol=1e-12)


def test_contact_counts():
    p = make_random(n=300, phi=0.62, seed=2)
    nc, nb = potentials.contact_counts(p, Harmonic())
    from gelgrain import pairs

    pr = pairs(p, 1.0)
    deg = np.bincount(pr.i, minlength=p.n) + np.bincount(pr.j, minlength=p.n)
    assert np.array_equal(nc, deg)
    pb = pairs(p, 1.05)
    both = p.coated[pb.i] & p.coated[pb.j]
    degb = np.bincount(pb.i[both], minlength=p.n) + np.bincount(pb.j[both], minlength=p.n)
    assert np.array_equal(nb, degb)


def test_bad_parameters():
    with pytest.raises(ValueError, match="rc"):
        Harmonic(rc=0.9)
    with pytest.raises(ValueError, match="k_att"):
        Harmonic(k_att=-1)
    with pytest.raises(ValueError, match="unknown keys"):
        Harmonic(pair_params={("coated", "coated"): {"eps": 1}}).matrices(("uncoated", "coated"))


@pytest.mark.parametrize("frac_coated", [0.0, 0.5])
@pytest.mark.parametrize("n", [700, 60])
def test_engine_kernel_matches_full_list(frac_coated, n):
    """The engine's force kernel (cell-sorted half-shell list, ghost rows for the pairs across
    the boundary, chunk 0 in f) gives the forces and energy of the reference full-list kernel,
    for 1 and 3 chunks and both pair loops, in a tilted box, reduced as FIRE does (the dot
    pass); n = 60 has fewer than 3 cells per direction (the build_list path)."""
    from gelgrain._kernels import cells as kc
    from gelgrain._kernels import fire as kf
    from gelgrain._kernels import pair as kp
    from gelgrain._kernels.fire import passes as kpass

    p = make_random(n=n, phi=0.63 if n > 60 else 0.5, seed=5, frac_coated=frac_coated,
                    tilt=(0.2, 0.0, -0.1))
    pot = Harmonic(k_att=0.1 if frac_coated else 0.0, shift_well=True)
    e0, f0 = potentials.energy_and_forces(p, pot)
    kmat, kamat, rcmat = pot.matrices(p.types)
    h = p.box.to_matrix()
    factor = pot.cutoff_factor(p)
    nc = kc.cell_grid(h, factor * p.diameters.max() + 0.3)
    assert (nc.min() >= 3) == (n > 60)
    xd = np.column_stack([p.positions, 0.5 * p.diameters])
    xd, _img, spec, _, perm, start, rows, nbr, gsrc, gshift, status = kf.resort_and_build(
        xd, p.n, np.zeros((p.n, 3), np.int64), p.typeid.copy(), np.zeros((p.n, 3)),
        np.arange(p.n), h, nc, factor, 0.3, 0)
    assert status == 0
    ng = gsrc.shape[0]
    assert ng > 0 and xd.shape == (p.n + ng, 4) and spec.shape == (p.n + ng,)
    # the row of every pair, for the kernels' flat pair loop
    assert np.array_equal(rows, np.repeat(np.arange(p.n), np.diff(start)))
    # every ghost is its source's periodic image
    d = xd[p.n:, :3] - xd[gsrc, :3]
    assert np.allclose(d, gshift) and not np.allclose(gshift, 0.0, atol=1e-9)
    assert np.allclose(p.box.wrap(d), 0.0, atol=1e-9)
    # one ghost per periodic image (source, shift), numbered by source
    assert np.unique(np.column_stack([gsrc, np.round(gshift, 9)]), axis=0).shape[0] == ng
    assert np.all(np.diff(gsrc) >= 0)
    ku = kp.uniform_repulsion(kmat, kamat, spec)
    for nch in (1, 3):
        b = kp.chunk_bounds(start, nch)
        for k_uniform in ((ku, -1.0) if ku > 0 else (-1.0,)):
            # FIRE's path: buffers zeroed only in their chunks' reach (NaN elsewhere must not
            # leak in), the force kernel, then the dot pass folds the ghosts and the buffers
            f = np.zeros((p.n + ng, 3))
            fbuf = np.full((nch - 1, p.n + ng, 3), np.nan)
            _heads, splits, reach = kp.chunk_layout(start, rows, nbr, b, p.n, ng)
            kpass.zero_reach(fbuf, reach, p.n)
            e = kp.forces_ranges_acc(xd, spec, kmat, kamat, rcmat, True, rows, nbr,
                                     kp.pair_ranges(start, b), splits, fbuf, f, k_uniform)
            kpass._half_kick_dots(np.zeros((p.n, 3)), f, fbuf, 0.0, 1.0, False, gsrc, reach)
            assert e == pytest.approx(e0, rel=1e-12)
            assert np.allclose(f[: p.n], f0[perm], atol=1e-12)
            assert np.all(f[p.n:] == 0.0)
