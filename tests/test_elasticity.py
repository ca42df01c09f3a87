"""Linear elasticity: analytic spring lattices, finite-difference derivatives, FIRE strain test.

Spring lattices (nearest-neighbour springs of stiffness k, rest length = bond length, no
prestress). Every site is an inversion centre, so Xi = 0 and C is the Born term
C_abcd = (1/V) sum_bonds k r_a r_b r_c r_d / r^2.

* simple cubic, lattice constant a: one site per a^3, three bonds per site along x, y, z with
  r = a e_x... Only r_x^4 / r^2 = a^2 is non-zero among the bonds along x, so
  C11 = k a^2 / a^3 = k/a, and C12 = C44 = 0 (no bond has two non-zero components).
  K = (C11 + 2 C12)/3 = k/(3a), G_Voigt = (C11 - C12 + 3 C44)/5 = k/(5a), E_z = 1/S_33 = k/a.
* fcc, cubic cell a (4 sites, 6 bonds per site, 24 per cell), bonds a/2 (+-1, +-1, 0) and
  permutations, r^2 = a^2/2, 8 bonds per family (xy, xz, yz). C11: the xy and xz families give
  x^4/r^2 = (a^4/16)/(a^2/2) = a^2/8 each, 16 bonds -> 2 a^2 -> C11 = 2k/a. C12: only the xy
  family, x^2 y^2 / r^2 = a^2/8, 8 bonds -> a^2 -> C12 = k/a; C44 = C_yzyz = k/a likewise
  (Cauchy relation C12 = C44 of central forces without prestress).
  K = 4k/(3a), G_Voigt = (2 - 1 + 3)/5 k/a = 4k/(5a), E_z = (C11 - C12)(C11 + 2 C12)/(C11 + C12)
  = 4k/(3a).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from gelgrain import Box, Packing
from gelgrain.analysis.elasticity import (
    Elasticity,
    hessian,
    isotropic_moduli,
    newton_relax,
    strain_and_relax,
    stress_strain_coefficients,
    tensor_to_voigt,
    voigt_to_strain,
)
from gelgrain.minimize import fire
from gelgrain.potentials import Harmonic, contact_counts, energy, forces, stress
from gelgrain.protocols import _scale_to_phi, paper_protocol, random_packing


# ----------------------------------------------------------------------------- fixtures
def _lattice(kind: str, a: float, n: int, tilt_cells: int = 0) -> Packing:
    basis = {"sc": [[0, 0, 0]],
             "fcc": [[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]}[kind]
    cells = np.array(np.meshgrid(*[np.arange(n)] * 3, indexing="ij")).reshape(3, -1).T
    pos = (cells[:, None, :] + np.array(basis, float)[None]).reshape(-1, 3) * a
    L = n * a
    box = Box(L, L, L, xy=tilt_cells * a / L)
    nn = a if kind == "sc" else a / np.sqrt(2)
    return Packing(box, pos - L / 2, np.full(len(pos), nn))


@pytest.fixture(scope="module")
def jammed_pair():
    """N = 500 paper-protocol packing compressed to phi = 0.66, relaxed to ftol 1e-13, and its
    Elasticity. A small packing at finite pressure can be unstable to shear (Dagois-Bohy et
    al., PRL 109, 095703 (2012)): its stiffness B then has a negative eigenvalue and E_z, which
    needs B positive definite, is reported 0. Which seed gives such a packing depends on
    FIRE's path, so on the CPU's rounding: the fixture takes the first seed whose packing is
    shear-stable."""
    for seed in range(1, 6):
        p = paper_protocol(n=500, seed=seed)
        q = _scale_to_phi(p, 0.66)
        q, res = fire(q, Harmonic(k_att=0.0), ftol=1e-13)
        assert res.converged
        el = Elasticity(potential=Harmonic(k_att=0.0)).compute(q)
        b = el.stiffness_tensor
        if np.linalg.eigvalsh(0.5 * (b + b.T))[0] > 0:
            return q, el
    raise AssertionError("no shear-stable packing among seeds 1-5")


@pytest.fixture(scope="module")
def jammed(jammed_pair):
    return jammed_pair[0]


@pytest.fixture(scope="module")
def jammed_el(jammed_pair):
    return jammed_pair[1]


def _small_mixture(seed=3, n=40, phi=0.72, tilt=(0.1, -0.05, 0.07)):
    """A small random packing of coated and uncoated grains in a tilted box, not relaxed, so
    it has overlapping contacts and stretched coated bonds."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.8, 1.2, n)
    p = random_packing(d, phi, seed=seed)
    typeid = (rng.random(n) < 0.6).astype(np.int64)
    L = p.box.Lx
    return p.replace(box=Box(L, L, L, *tilt), positions=p.positions, typeid=typeid)


# ----------------------------------------------------------------------------- lattices
@pytest.mark.parametrize("tilt", [0, 1])
def test_simple_cubic_spring_lattice(tilt):
    k, a = 2.5, 1.3
    p = _lattice("sc", a, 4, tilt_cells=tilt)
    el = Elasticity("network", bonds="contacts", bond_factor=1.01, stiffness=k).compute(p)
    assert el.info["n_pairs"] == 3 * p.n
    want = np.zeros((6, 6))
    want[0, 0] = want[1, 1] = want[2, 2] = k / a
    np.testing.assert_allclose(el.elastic_tensor, want, atol=1e-10)
    np.testing.assert_allclose(el.stiffness_tensor, want, atol=1e-10)
    np.testing.assert_allclose(el.nonaffine_tensor, 0.0, atol=1e-10)
    assert el.bulk_modulus == pytest.approx(k / (3 * a), rel=1e-10)
    assert el.shear_modulus == pytest.approx(k / (5 * a), rel=1e-10)
    assert el.youngs_modulus_z == pytest.approx(k / a, rel=1e-8)


def test_fcc_spring_lattice():
    k, a = 0.7, 1.6
    p = _lattice("fcc", a, 3)
    el = Elasticity("network", bonds="contacts", bond_factor=1.01, stiffness=k).compute(p)
    assert el.info["n_pairs"] == 6 * p.n
    c11, c12 = 2 * k / a, k / a
    want = np.zeros((6, 6))
    want[:3, :3] = c12
    want[[0, 1, 2], [0, 1, 2]] = c11
    want[[3, 4, 5], [3, 4, 5]] = k / a
    np.testing.assert_allclose(el.elastic_tensor, want, atol=1e-10)
    assert el.bulk_modulus == pytest.approx(4 * k / (3 * a), rel=1e-10)
    assert el.shear_modulus == pytest.approx(4 * k / (5 * a), rel=1e-10)
    assert el.youngs_modulus_z == pytest.approx(4 * k / (3 * a), rel=1e-8)
    kk, gg = 4 * k / (3 * a), 4 * k / (5 * a)
    assert el.youngs_modulus == pytest.approx(9 * kk * gg / (3 * kk + gg), rel=1e-10)
    assert el.poisson_ratio == pytest.approx((3 * kk - 2 * gg) / (2 * (3 * kk + gg)), rel=1e-10)


def test_explicit_bonds_match_named_set_and_per_bond_stiffness():
    p = _lattice("fcc", 1.0, 3)
    from gelgrain.neighbors import pairs

    pr = pairs(p, factor=1.01)
    bonds = np.stack([pr.i, pr.j], axis=1)
    e1 = Elasticity("network", bonds=bonds, stiffness=np.full(len(pr), 2.0)).compute(p)
    e2 = Elasticity("network", bonds="contacts", bond_factor=1.01, stiffness=2.0).compute(p)
    np.testing.assert_allclose(e1.elastic_tensor, e2.elastic_tensor, atol=1e-12)
    # halving every other family's stiffness breaks cubic symmetry: C11 != C22
    fam_xy = np.abs(pr.vectors[:, 2]) < 1e-9
    e3 = Elasticity("network", bonds=bonds, stiffness=np.where(fam_xy, 1.0, 3.0)).compute(p)
    c = e3.elastic_tensor
    assert c[2, 2] == pytest.approx(2 * 3.0, rel=1e-10)  # z^4/r^2 only from xz, yz (k = 3)
    assert c[0, 0] == pytest.approx(1.0 + 3.0, rel=1e-10)


def test_floppy_network_modes_do_not_leak():
    """Removing the z bonds of the sc lattice leaves decoupled planes (floppy along z):
    C33 = 0, C11 = C22 = k/a, and the solve stays finite."""
    p = _lattice("sc", 1.0, 4)
    from gelgrain.neighbors import pairs

    pr = pairs(p, factor=1.01)
    keep = np.abs(pr.vectors[:, 2]) < 1e-9
    el = Elasticity("network", bonds=np.stack([pr.i[keep], pr.j[keep]], 1)).compute(p)
    want = np.diag([1.0, 1.0, 0, 0, 0, 0])
    np.testing.assert_allclose(el.elastic_tensor, want, atol=1e-9)


# ----------------------------------------------------------------------------- derivatives
@pytest.mark.parametrize("shift", [False, True])
def test_hessian_matches_finite_differences_of_forces(shift):
    p = _small_mixture()
    pot = Harmonic(k_att=0.2, rc=1.1, shift_well=shift)
    h = hessian(p, pot)
    assert sp.issparse(h)
    dense = h.toarray()
    np.testing.assert_allclose(dense, dense.T, atol=1e-12)
    n = p.n
    fd = np.zeros((3 * n, 3 * n))
    dx = 1e-6
    for col in range(3 * n):
        i, a = divmod(col, 3)
        pp = p.positions.copy()
        pp[i, a] += dx
        fp = forces(p.replace(positions=pp), pot)
        pp[i, a] -= 2 * dx
        fm = forces(p.replace(positions=pp), pot)
        fd[:, col] = -(fp - fm).ravel() / (2 * dx)
    assert np.abs(dense).max() > 0.5
    np.testing.assert_allclose(dense, fd, atol=1e-6)
    # translations are zero modes
    t = np.tile([1.0, 0.0, 0.0], n)
    assert np.abs(h @ t).max() < 1e-12


def _strained(p, e):
    """Affinely strained packing and the rotation that maps it back to F = I + e."""
    r = strain_and_relax(p, e, relax=False)
    return r.packing, r.rotation


def test_mixed_derivative_and_affine_term_match_finite_differences():
    p = _small_mixture(seed=5)
    pot = Harmonic(k_att=0.2, rc=1.1, shift_well=True)
    # Xi = dF/de at fixed fractional coordinates; A = d2U/de2
    from gelgrain._kernels import hessian as kh
    from gelgrain.analysis.elasticity import _interaction_pairs

    d = _interaction_pairs(p, pot)
    *_, xi, affine, w = kh.assemble(p.n, d.i, d.j, d.vec, d.dist, d.du, d.d2u)
    np.testing.assert_allclose(w / p.box.volume, -stress(p, pot), atol=1e-13)
    de = 1e-6
    for col in range(6):
        e = np.zeros(6)
        e[col] = de
        qp, rp = _strained(p, e)
        qm, rm = _strained(p, -e)
        fp = forces(qp, pot) @ rp.T
        fm = forces(qm, pot) @ rm.T
        np.testing.assert_allclose(xi[:, col], ((fp - fm) / (2 * de)).ravel(), atol=2e-6)
    de = 1e-4
    u0 = energy(p, pot)
    for a in range(6):
        for b in range(a, 6):
            vals = {}
            for sa in (-1, 1):
                for sb in (-1, 1):
                    e = np.zeros(6)
                    e[a] += sa * de
                    e[b] += sb * de
                    vals[sa, sb] = energy(_strained(p, e)[0], pot)
            fd = (vals[1, 1] - vals[1, -1] - vals[-1, 1] + vals[-1, -1]) / (4 * de * de)
            if a == b:
                e = np.zeros(6)
                e[a] = de
                up = energy(_strained(p, e)[0], pot)
                um = energy(_strained(p, -e)[0], pot)
                fd = (up - 2 * u0 + um) / (de * de)
            assert fd == pytest.approx(affine[a, b], rel=1e-5, abs=1e-6)


# ----------------------------------------------------------------------------- jammed packing
def test_elastic_tensor_symmetric_and_positive(jammed, jammed_el):
    """C is symmetric. Without prestress (the contact network) it is the Schur complement of the
    positive semidefinite Hessian in (R, e), hence PSD. With prestress only the R block must be
    PSD at a fixed-box minimum: a finite packing can be unstable to some box shear (Dagois-Bohy
    et al., PRL 109, 095703 (2012)), so the interaction C and B may have one negative
    direction, a shear, no larger than the shear moduli; the FIRE strain test checks every
    direction's response. (Over seeds 1-8 of this fixture the lowest eigenvalue ranged from
    -23 p to +8 p, p the pressure, with the same spread before and after the engine's escaped
    particles changed the relaxations at rounding level; its eigenvector had under 5% of
    dilation.)"""
    c = jammed_el.elastic_tensor
    np.testing.assert_allclose(c, c.T, atol=1e-14)
    net = Elasticity("network", bonds="contacts").compute(jammed)
    assert np.linalg.eigvalsh(net.elastic_tensor).min() > 0.0
    lam, vec = np.linalg.eigh(c)
    assert np.sum(lam < 0) <= 1
    if lam[0] < 0.0:
        assert abs(vec[:3, 0].sum()) / np.sqrt(3) < 0.1  # a shear (Voigt xx, yy, zz first)
        assert -lam[0] < lam[-2]  # no larger than the largest shear eigenvalue
    assert lam.max() > 0.5  # the bulk direction
    assert jammed_el.info["max_force"] < 1e-12
    assert max(jammed_el.info["residuals"]) < 1e-9
    # the prestress is the (negated) virial pressure tensor of the engine
    np.testing.assert_allclose(jammed_el.prestress, -stress(jammed, Harmonic(k_att=0.0)),
                               atol=1e-15)


def test_moduli_are_physical(jammed_el):
    el = jammed_el
    assert 0 < el.shear_modulus < el.bulk_modulus
    assert 0 < el.youngs_modulus < 3 * el.bulk_modulus
    assert -1 < el.poisson_ratio < 0.5
    assert el.youngs_modulus_z > 0
    assert el.youngs_modulus_z == pytest.approx(1.0 / np.linalg.inv(el.stiffness_tensor)[2, 2])
    m = isotropic_moduli(el.stiffness_tensor)
    assert m["shear_modulus"] == el.shear_modulus
    # B - C is the prestress term, of the order of the pressure
    p = -np.trace(el.prestress) / 3
    assert np.abs(el.stiffness_tensor - el.elastic_tensor).max() < 3 * p
    # the affine shear modulus bounds the relaxed one from above (H^+ is PSD)
    assert np.all(np.diag(el.affine_tensor) >= np.diag(el.elastic_tensor) - 1e-14)


def test_solvers_and_rattler_handling_agree(jammed, jammed_el):
    pot = Harmonic(k_att=0.0)
    direct = Elasticity(potential=pot, solver="direct").compute(jammed)
    strip = Elasticity(potential=pot, rattlers="remove").compute(jammed)
    np.testing.assert_allclose(direct.elastic_tensor, jammed_el.elastic_tensor, atol=1e-8)
    np.testing.assert_allclose(strip.elastic_tensor, jammed_el.elastic_tensor, atol=1e-8)
    assert 0 < jammed_el.rattler_mask.sum() <= strip.rattler_mask.sum()
    assert np.all(strip.nonaffine_displacements[strip.rattler_mask] == 0)


def _linear_strain_responses(packing, pot, amp=1e-6):
    """The 6 Voigt strains of amplitude ``amp`` applied to the box and relaxed with FIRE (ftol
    1e-12): measured -d(stress)/amp columns, and whether each kept every pair on its side of
    the potential's kinks (the per-grain counts of overlaps r < s and of bonds r < r_c s)."""
    c0 = contact_counts(packing, pot)
    p0 = stress(packing, pot)
    cols, same = [], []
    for col in range(6):
        e = np.zeros(6)
        e[col] = amp
        r = strain_and_relax(packing, e, pot, ftol=1e-12)
        assert r.result.converged
        cols.append(-tensor_to_voigt(r.stress - p0) / amp)
        c1 = contact_counts(r.packing, pot)
        same.append(all(np.array_equal(a, b) for a, b in zip(c0, c1, strict=True)))
    return np.array(cols).T, same


def test_finite_strain_with_fire_matches_linear_response(jammed, jammed_el):
    """Each of the 6 Voigt strains (1e-6) applied to the box, relaxed with FIRE (ftol 1e-12):
    the Cauchy stress change equals B e to a relative error < 1e-3.

    Linear response holds only while no contact opens or closes; near jamming a packing often
    has a pair within 1e-8 of touching, so the check runs on the first packing (seeds 1, 2, ...)
    whose contact network all six strains keep, and asserts that a strain which does change
    it is the only reason for a miss."""
    pot = Harmonic(k_att=0.0)
    packing, el = jammed, jammed_el
    for seed in range(2, 8):
        meas, same = _linear_strain_responses(packing, pot)
        b = el.stiffness_tensor
        err = np.abs(meas - b).max(axis=0) / np.abs(b).max(axis=0)
        for col in range(6):
            if same[col]:
                assert err[col] < 1e-3, (seed - 1, col, err[col])
        if all(same):
            break
        q = _scale_to_phi(paper_protocol(n=500, seed=seed), 0.66)
        packing, res = fire(q, pot, ftol=1e-13)
        assert res.converged
        el = Elasticity(potential=pot).compute(packing)
    else:
        pytest.fail("no packing among seeds 1-7 kept its contacts under all six strains")
    c = el.elastic_tensor
    # the energy tensor C alone (without the prestress terms) misses the measured shear stress
    assert abs(c[5, 5] - b[5, 5]) / b[5, 5] > 1e-3


def test_finite_strain_with_attraction_matches_linear_response(jammed):
    """Half the backbone grains coated (k_att = 0.1, r_c = 1.05): tensile bonds in the well
    give prestress of both signs; the FIRE strain test still matches B e to < 1e-3.

    A pair's stiffness jumps at r = s (k inside, k_att in the well) and at r = r_c s, and
    linear response exists only for pairs off those kinks. A coated rattler of the jammed
    packing bonded to one coated neighbour relaxes to the bottom of that bond, r = s to
    rounding: there the responses to +e and -e differ at any amplitude (2e-3 and 2e-2 for
    e_xx with rattlers coated), and which side a strain puts it on depends on the CPU's
    rounding. So only grains with >= 4 contacts in the jammed packing are coated, and the
    check runs on the first coating draw whose contacts and bonds all six strains keep."""
    pot = Harmonic(k_att=0.1, rc=1.05, shift_well=True)
    backbone = contact_counts(jammed, Harmonic(k_att=0.0))[0] >= 4
    assert 0.9 * jammed.n < backbone.sum() < jammed.n
    for draw in range(5):
        rng = np.random.default_rng(draw)
        coated = (rng.random(jammed.n) < 0.5) & backbone
        p = jammed.replace(typeid=coated.astype(np.int64))
        q, res = fire(p, pot, ftol=1e-13)
        assert res.converged
        el = Elasticity(potential=pot).compute(q)
        assert el.info["n_pairs"] > Elasticity(potential=Harmonic(k_att=0.0)).compute(
            q).info["n_pairs"]
        b = el.stiffness_tensor
        meas, same = _linear_strain_responses(q, pot)
        err = np.abs(meas - b).max(axis=0) / np.abs(b).max(axis=0)
        for col in range(6):
            if same[col]:
                assert err[col] < 1e-3, (draw, col, err[col])
        if all(same):
            break
    else:
        pytest.fail("no coating draw among 0-4 kept its contacts and bonds under all strains")
    # tensile bonds carry prestress: some pair of the relaxed packing sits in the well
    assert (contact_counts(q, pot)[1] > contact_counts(q, pot)[0]).any()


def test_newton_relax_polishes_a_fire_state():
    pot = Harmonic(k_att=0.0)
    p = random_packing(np.random.default_rng(4).uniform(0.8, 1.2, 200), 0.68, seed=4)
    p, _ = fire(p, pot, ftol=1e-7)
    q, res = newton_relax(p, pot, ftol=1e-13)
    assert res.converged and res.iterations <= 6
    assert np.abs(forces(q, pot)).max() < 1e-13
    r, _ = fire(p, pot, ftol=1e-13)  # the same minimum as FIRE's
    assert np.abs(q.box.wrap(q.positions - r.positions)).max() < 1e-8


def test_strain_and_relax_rotation_and_affine_stress(jammed):
    pot = Harmonic(k_att=0.0)
    e = np.array([0, 0, 0, 2e-3, -1e-3, 3e-3])
    r = strain_and_relax(jammed, e, pot, relax=False)
    q = r.rotation
    np.testing.assert_allclose(q @ q.T, np.eye(3), atol=1e-14)
    f = np.eye(3) + voigt_to_strain(e)
    np.testing.assert_allclose(f @ jammed.box.to_matrix(), q @ r.packing.box.to_matrix(),
                               atol=1e-12)
    assert r.result is None
    np.testing.assert_allclose(r.stress, r.stress.T, atol=1e-14)


@pytest.mark.slow
def test_jax_md_athermal_moduli_agree(jammed, jammed_el):
    jax = pytest.importorskip("jax")
    pytest.importorskip("jax_md")
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    from jax_md import elasticity as jel

    from gelgrain.neighbors import pairs

    pr = pairs(jammed, factor=1.2)  # a fixed list with margin: strains are infinitesimal
    h = jnp.asarray(jammed.box.to_matrix())
    frac = jnp.asarray(jammed.box.make_fractional(jammed.positions))
    ii, jj, s = jnp.asarray(pr.i), jnp.asarray(pr.j), jnp.asarray(pr.contact_distances)

    def energy_fn(r, perturbation=None, **kw):
        hh = h if perturbation is None else perturbation @ h
        ds = r[jj] - r[ii]
        ds = ds - jnp.round(ds)
        dr = ds @ hh.T
        dist = jnp.sqrt(jnp.sum(dr * dr, axis=1))
        return jnp.sum(jnp.where(dist < s, 0.5 * (s - dist) ** 2, 0.0))

    cten, ok = jel.athermal_moduli(energy_fn, cg_tol=1e-10, check_convergence=True)(frac, h)
    assert bool(ok)
    cten = np.asarray(cten)
    idx = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
    cv = np.array([[cten[a, b, c, d] for (c, d) in idx] for (a, b) in idx])
    np.testing.assert_allclose(jammed_el.elastic_tensor, cv, atol=1e-7)


@pytest.mark.slow
def test_shear_modulus_scales_as_sqrt_pressure():
    """G ~ p^(1/2) and K ~ p^0 for harmonic spheres above jamming (O'Hern et al. 2003).

    G of one N = 500 packing fluctuates by a factor ~2 near jamming, so the exponents are fitted
    to the means over three packings; K keeps a weak finite-pressure rise (K = K0 (1 + a p)),
    so its exponent is only required to be well below G's."""
    pot = Harmonic(k_att=0.0)
    phis = (0.655, 0.67, 0.72)
    ps, gs, ks = np.zeros(3), np.zeros(3), np.zeros(3)
    for seed in (1, 2, 3):
        base = paper_protocol(n=500, seed=seed)
        for m, phi in enumerate(phis):
            q, res = fire(_scale_to_phi(base, phi), pot, ftol=1e-12)
            assert res.converged
            el = Elasticity(potential=pot).compute(q)
            ps[m] += -np.trace(el.prestress) / 3
            gs[m] += el.shear_modulus
            ks[m] += el.bulk_modulus
    slope = np.polyfit(np.log(ps), np.log(gs), 1)[0]
    kslope = np.polyfit(np.log(ps), np.log(ks), 1)[0]
    assert 0.35 < slope < 0.7, slope
    assert -0.1 < kslope < 0.3 and kslope < slope - 0.2, (kslope, slope)


# ----------------------------------------------------------------------------- API
def test_results_before_compute_raise():
    el = Elasticity()
    with pytest.raises(AttributeError, match="compute"):
        _ = el.shear_modulus
    with pytest.raises(AttributeError):
        _ = el.elastic_tensor
    assert "Elasticity(mode='interactions'" in repr(el)


def test_bad_arguments():
    with pytest.raises(ValueError, match="mode"):
        Elasticity("springs")
    with pytest.raises(ValueError, match="bonds"):
        Elasticity("network", bonds="all")
    with pytest.raises(ValueError, match="rattlers"):
        Elasticity(rattlers="drop")
    with pytest.raises(ValueError, match="solver"):
        Elasticity(solver="amg")
    with pytest.raises(ValueError, match="tether"):
        Elasticity(tether=-1.0)
    with pytest.raises(TypeError, match="potential"):
        Elasticity(potential="harmonic")
    p = _lattice("sc", 1.0, 3)
    with pytest.raises(ValueError, match="bonds"):
        Elasticity("network", bonds=np.array([[0, 999]])).compute(p)
    with pytest.raises(ValueError, match="stiffness"):
        Elasticity("network", bonds=np.array([[0, 1]]), stiffness=[1.0, 2.0]).compute(p)
    with pytest.raises(ValueError, match="strain_voigt"):
        strain_and_relax(p, np.zeros(5))


def test_stress_strain_coefficients_isotropic_pressure():
    """For sigma0 = -p I: B = C + p (d_ab d_cd - (d_ac d_bd + d_ad d_bc)/2)."""
    c = np.zeros((6, 6))
    b = stress_strain_coefficients(c, -0.3 * np.eye(3))
    want = np.zeros((6, 6))
    want[:3, :3] = 0.3
    want[[0, 1, 2], [0, 1, 2]] = 0.3 - 0.3
    want[[3, 4, 5], [3, 4, 5]] = -0.3 / 2
    np.testing.assert_allclose(b, want, atol=1e-15)


def test_cli_elasticity_writes_moduli(tmp_path, jammed, jammed_el):
    import json

    from gelgrain.cli import main
    from gelgrain.io.gsd import write_packing

    src = tmp_path / "p.gsd"
    write_packing(src, jammed)
    out = tmp_path / "el.json"
    assert main(["elasticity", str(src), "--k-att", "0", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["shear_modulus"] == pytest.approx(jammed_el.shear_modulus, rel=1e-8)
    assert data["n"] == jammed.n and data["mode"] == "interactions"
    assert "gelgrain_version" in data
