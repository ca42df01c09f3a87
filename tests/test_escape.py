"""Escaped particles of FIRE's two-level list (gelgrain._kernels.escape): the fast movers'
pairs come from a side list; checked against brute-force minimum-image searches, and whole
runs with fast movers against a naive all-pairs integration."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from gelgrain import Harmonic, fire
from gelgrain._config import num_threads
from gelgrain._kernels import cells as kc
from gelgrain._kernels import dynamics as kdyn
from gelgrain._kernels import escape as ke
from gelgrain._kernels import pair as kp
from gelgrain._kernels.fire import lists as kfl

from . import reference
from .conftest import make_random

SKIN = 0.3


def _built(p, factor=1.05):
    """The FIRE build of ``p``: (xd, species, start, rows, nbr, gsrc, gshift, nc, cstart,
    h)."""
    h = p.box.to_matrix()
    n = p.n
    nc = kc.cell_grid(h, factor * float(p.diameters.max()) + SKIN)
    assert (nc >= 3).all()
    xd = np.column_stack([p.positions, 0.5 * p.diameters])
    out = kfl._resort_build(xd, n, p.images.copy(), p.typeid.copy(), np.zeros((n, 3)),
                           np.arange(n), h, nc, factor, SKIN, 0)
    xd, _, spec, _, _, start, rows, nbr, gsrc, gshift, st, cstart = out
    assert st == 0 and cstart[-1] == n
    return xd, spec, start, rows, nbr, gsrc, gshift, nc, cstart, h


def _escape(xd, n, gsrc, rng, n_fast, th=0.1, cap=64):
    """Move every particle a little (< 0.02) and ``n_fast`` of them by 0.15-0.25, then escape
    those beyond ``th`` since the build: (elist, ne, mask, ref_o, ref, fast)."""
    ref_o = xd[:n, :3].copy()
    xd[:n, :3] += rng.uniform(-0.01, 0.01, (n, 3))
    fast = np.sort(rng.choice(n, n_fast, replace=False))
    u = rng.normal(size=(n_fast, 3))
    u *= rng.uniform(0.15, 0.25, (n_fast, 1)) / np.linalg.norm(u, axis=1)[:, None]
    xd[fast, :3] = ref_o[fast] + u
    ref = ref_o.copy()
    mask = np.zeros(xd.shape[0], np.uint8)
    elist = np.empty(cap, np.int64)
    ne, b2, u1 = ke.escape_scan(xd, n, ref_o, ref, th**2, 1.0, mask, gsrc, elist, 0)
    return elist, ne, mask, ref_o, ref, fast, b2, u1


@pytest.mark.parametrize("tilt", [(0.0, 0.0, 0.0), (0.3, 0.1, -0.2)])
def test_escape_scan_and_side_list_match_brute_force(tilt):
    """escape_scan escapes exactly the particles beyond the threshold (ghosts flagged too),
    bounds the others' displacements as NumPy does; the side list holds exactly the pairs a
    brute-force minimum-image search finds within factor (r_i + r_j) + sigma, each once,
    with the right image."""
    p = make_random(n=1500, phi=0.62, seed=3, tilt=tilt)
    factor, sigma = 1.05, 0.1
    xd, *_, gsrc, _, nc, cstart, h = _built(p, factor)
    n = p.n
    rng = np.random.default_rng(0)
    elist, ne, mask, ref_o, ref, fast, b2, u1 = _escape(xd, n, gsrc, rng, 25)
    assert ne == 25 and np.array_equal(elist[:ne], fast)
    assert np.isnan(ref_o[fast]).all() and np.isnan(ref[fast]).all()
    rest = np.setdiff1d(np.arange(n), fast)
    d = np.linalg.norm(xd[rest, :3] - ref_o[rest], axis=1)
    top = np.sort(d)[-2:]
    assert u1 == pytest.approx(top[1], rel=1e-12)
    assert np.sqrt(b2) == pytest.approx(top.sum(), rel=1e-12)
    flagged = np.zeros(n, bool)
    flagged[fast] = True
    assert np.array_equal(mask[:n] == 1, flagged)
    assert np.array_equal(mask[n:n + gsrc.shape[0]] == 1, flagged[gsrc])
    assert len(gsrc) > 0 and flagged[gsrc].any()

    cap = 4096
    sa, sb = np.empty(cap, np.int64), np.empty(cap, np.int64)
    ssh = np.empty((cap, 3))
    xs = np.empty((ne, 3))
    m = ke.side_build(xd, h, kc.shift_table(h), nc, cstart, mask, elist, ne, xs, factor, sigma,
                      sa, sb, ssh)
    assert 0 < m < cap
    assert np.array_equal(xs, xd[fast, :3])
    got = {}
    for a, b, s in zip(sa[:m], sb[:m], ssh[:m], strict=True):
        key = (int(a), int(b))
        assert key not in got and (int(b), int(a)) not in got
        got[key] = xd[b, :3] + s - xd[a, :3]
    # brute force: every (escaped, other) and (escaped, escaped) pair, minimum image
    want = {}
    x = xd[:n, :3]
    for ai, e in enumerate(fast):
        vec = reference.min_image(x - x[e], h)
        r = np.linalg.norm(vec, axis=1)
        cut = factor * (xd[e, 3] + xd[:n, 3]) + sigma
        for j in np.flatnonzero(r < cut):
            if j == e or (flagged[j] and j in fast[:ai]):
                continue
            want[(int(e), int(j))] = vec[j]
    assert {tuple(sorted(k)) for k in got} == {tuple(sorted(k)) for k in want}
    for (a, b), v in got.items():
        ref_v = want[(a, b)] if (a, b) in want else -want[(b, a)]
        np.testing.assert_allclose(v, ref_v, atol=1e-12)

    # a cap below the candidates: none escaped, the bound over all of them
    mask2 = np.zeros_like(mask)
    ref2 = ref_o.copy()
    ref2[fast] = xd[fast, :3] - 0.2  # fresh references, the 25 beyond 0.1 again
    ne2, b22, u12 = ke.escape_scan(xd, n, ref2, ref2.copy(), 0.01, 1.0, mask2,
                                   gsrc, np.empty(10, np.int64), 0)
    assert ne2 == 0 and not mask2.any() and not np.isnan(ref2).any()
    assert u12 == pytest.approx(np.sqrt(3) * 0.2, rel=1e-9)
    assert np.sqrt(b22) == pytest.approx(2 * np.sqrt(3) * 0.2, rel=1e-9)


def test_masked_filter_and_forces_leave_out_escaped_pairs():
    """The fused filter-and-force pass with the mask keeps filter_pairs' pairs without a
    flagged particle, and its forces are those of the kept pairs alone; side_forces equals the
    naive pair forces over its pairs."""
    p = make_random(n=1200, phi=0.64, seed=5, frac_coated=0.5)
    pot = Harmonic()
    kmat, kamat, rcmat = pot.matrices(p.types)
    factor = pot.cutoff_factor(p)
    xd, spec, start, rows, nbr, gsrc, gshift, nc, cstart, h = _built(p, factor)
    n = p.n
    rng = np.random.default_rng(2)
    elist, ne, mask, *_ = _escape(xd, n, gsrc, rng, 30)
    kp.update_ghosts(xd, n, gsrc, gshift)  # ghosts follow their sources, as in FIRE
    b = kp.chunk_bounds(start, 2)
    m = nbr.shape[0]
    r1, n1 = np.empty_like(rows), np.empty_like(nbr)
    g1 = np.empty((2, 2), np.int64)
    kc.filter_pairs(xd, start, rows, nbr, factor, 0.05, b, r1, n1, g1)

    def pairs(r, nb, g):
        return {(int(r[q]), int(nb[q])) for c in range(2) for q in range(g[c, 0], g[c, 1])}

    plain = pairs(r1, n1, g1)
    kept = {(i, j) for i, j in plain if mask[i] == 0 and mask[j] == 0}
    assert len(kept) < len(plain)
    ku = kp.uniform_repulsion(kmat, kamat, spec)
    f3 = np.zeros((xd.shape[0], 3))
    fb3 = np.zeros((1, xd.shape[0], 3))
    r3, n3 = np.empty_like(rows), np.empty_like(nbr)
    g3 = np.empty((2, 2), np.int64)
    heads = kp.chunk_heads(start, nbr, b, n, gsrc.shape[0])
    e3 = kp.forces_filter_acc(xd, spec, kmat, kamat, rcmat, False, rows, nbr,
                              kp.pair_ranges(start, b),
                              kp.head_splits(rows, kp.pair_ranges(start, b), heads), fb3, f3, ku,
                              factor, 0.05, r3, n3, g3, mask)
    assert pairs(r3, n3, g3) == kept
    f4 = np.zeros_like(f3)
    fb4 = np.zeros_like(fb3)
    e4 = kp.forces_ranges_acc(xd, spec, kmat, kamat, rcmat, False, r3, n3, g3,
                              kp.head_splits(r3, g3, heads), fb4, f4, ku)
    np.testing.assert_allclose(f3 + fb3[0], f4 + fb4[0], atol=1e-12)
    assert e3 == pytest.approx(e4, rel=1e-12)
    assert m > len(plain)

    # side forces against the naive pair terms of the same pairs
    cap = 4096
    sa, sb = np.empty(cap, np.int64), np.empty(cap, np.int64)
    ssh = np.empty((cap, 3))
    ns = ke.side_build(xd, h, kc.shift_table(h), nc, cstart, mask, elist, ne,
                       np.empty((ne, 3)), factor, 0.1, sa, sb, ssh)
    tab = kp._pair_table(kmat, kamat, rcmat, False)
    f5 = np.zeros((n, 3))
    e5 = ke.side_forces(xd, f5, sa, sb, ssh, ns, spec, np.uint64(kmat.shape[0]), tab, -1.0)
    sub = np.unique(np.concatenate([sa[:ns], sb[:ns]]))
    e_ref = 0.0
    f_ref = np.zeros((n, 3))
    for a, bb, s in zip(sa[:ns], sb[:ns], ssh[:ns], strict=True):
        pos = np.array([xd[a, :3], xd[bb, :3] + s])
        e_ab, f_ab, _ = reference.energy_forces(pos, 2 * xd[[a, bb], 3], spec[[a, bb]],
                                                h * 100.0)
        e_ref += e_ab
        f_ref[a] += f_ab[0]
        f_ref[bb] += f_ab[1]
    assert e5 == pytest.approx(e_ref, rel=1e-12) and e_ref > 0.0
    np.testing.assert_allclose(f5[sub], f_ref[sub], atol=1e-12)


def _intruders(n, seed, relax=0):
    """A random packing (after ``relax`` FIRE steps) with a few grains driven hard through it
    (the fast movers) and small random forces on the others."""
    p = make_random(n=n, phi=0.62, seed=seed, frac_coated=0.5)
    if relax:
        p, _ = fire(p, Harmonic(), ftol=0.0, max_steps=relax)
    rng = np.random.default_rng(seed)
    ext = rng.normal(0.0, 0.01, (p.n, 3))
    drive = rng.choice(p.n, 6, replace=False)
    ext[drive] = rng.normal(0.0, 1.0, (6, 3))
    ext[drive] *= 0.3 / np.linalg.norm(ext[drive], axis=1)[:, None]
    return p, ext


@pytest.fixture(scope="module")
def naive_intruders():
    """The intruder system of 900 grains and its naive all-pairs Euler trajectory (200 steps
    of dt 0.05, gamma 1: ~20 s, computed once for both engine paths)."""
    p, ext = _intruders(900, 7)
    dt, steps, gamma = 0.05, 200, 1.0
    x, e_ref = reference.overdamped_euler(p.positions, p.diameters, p.typeid, p.box.to_matrix(),
                                          ext, dt, gamma, steps)
    return p, ext, dt, steps, gamma, x, e_ref


@pytest.mark.parametrize(("team", "wave"), [(0, 0), (0, 3), (2, 0), (2, 3)])
def test_overdamped_with_fast_movers_follows_naive_integration(naive_intruders, team, wave):
    """Grains driven through a packing escape the two-level list (their pairs from the side
    list); the trajectory still follows a naive all-pairs Euler integration to rounding, and
    the energy too: on the serial passes, and in the persistent two-thread region (team 2,
    the side list's forces added by its first member); as plain passes (wave 0) and as
    wavefront sweeps at every step (wave 3: the side list's forces after the sweep, the
    sweeps before a list event thrown away)."""
    if team and numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 numba threads")
    p, ext, dt, steps, gamma, x, e_ref = naive_intruders
    pot = Harmonic()
    h = p.box.to_matrix()
    kmat, kamat, rcmat = pot.matrices(p.types)
    pos, img = p.positions.copy(), p.images.copy()
    with num_threads(2 if team else 1):
        e, rebuilds, filters, status, escaped = kdyn.overdamped_run(
            pos, img, p.diameters, p.typeid, kmat, kamat, rcmat, False, h,
            pot.cutoff_factor(p), SKIN, 0.05, dt, gamma, steps, ext, 2, not team, team, wave)
    assert status == 0 and escaped > 0 and filters > rebuilds
    unwrapped = pos + img @ h.T
    assert np.abs(unwrapped - x).max() < 1e-9
    assert e == pytest.approx(e_ref, rel=1e-10)


def test_fire_with_escapes_is_bitwise_the_same_on_one_and_two_threads():
    """The side list's forces are added in a fixed order after the parallel kernel: runs with
    escaped particles agree bitwise whatever the thread count (serial twins or not, a
    parallel region per pass or the persistent two-thread region; on one thread a team of 2
    cannot start, and the run falls back to the regions), and whether the steps run as
    plain passes or as wavefront sweeps (wave 1 and 2, and 3: every step, the sweeps before
    a list event thrown away)."""
    p, ext = _intruders(3000, 9, relax=300)  # relaxed: only the driven grains move fast
    pot = Harmonic()
    kmat, kamat, rcmat = pot.matrices(p.types)
    outs = []
    threads2 = min(2, numba.config.NUMBA_NUM_THREADS)
    for threads, serial, team, wave in ((1, True, 0, 0), (threads2, False, 0, 0),
                                        (1, False, 0, 0), (threads2, False, 2, 0),
                                        (1, False, 2, 0), (1, True, 0, 1), (1, True, 0, 3),
                                        (threads2, False, 2, 2), (threads2, False, 2, 3)):
        pos, img = p.positions.copy(), p.images.copy()
        with num_threads(threads):
            out = kdyn.overdamped_run(pos, img, p.diameters, p.typeid, kmat, kamat, rcmat,
                                      False, p.box.to_matrix(), pot.cutoff_factor(p), SKIN,
                                      0.05, 0.05, 1.0, 150, ext, 2, serial, team, wave)
        outs.append((pos, img, out))
    assert outs[0][2][4] > 0
    for pos, img, out in outs[1:]:
        assert np.array_equal(pos, outs[0][0]) and np.array_equal(img, outs[0][1])
        assert out == outs[0][2]
