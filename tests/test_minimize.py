import numpy as np
import pytest

from gelgrain import FireParams, Harmonic, Packing, fire, potentials
from gelgrain.dynamics import overdamped

from .conftest import make_random


@pytest.mark.parametrize("variant", ["fire", "fire2"])
def test_fire_lowers_energy_and_converges(variant):
    p = make_random(n=300, phi=0.5, seed=1, frac_coated=0.0)
    pot = Harmonic(k_att=0.0)
    e0 = potentials.energy(p, pot)
    q, res = fire(p, pot, ftol=1e-10, variant=variant)
    assert res.converged and res.reason in ("force", "energy")
    e1, f = potentials.energy_and_forces(q, pot)
    assert e1 < e0
    assert res.energy == pytest.approx(e1, abs=1e-14)
    if res.reason == "force":
        assert np.max(np.linalg.norm(f, axis=1)) < 1e-10
    # input not modified
    assert potentials.energy(p, pot) == pytest.approx(e0)


@pytest.mark.parametrize("inner_skin", [0.0, 0.05])
@pytest.mark.parametrize("n", [400, 3000])
def test_fire_reported_forces_match_recomputed_in_a_dilute_run(n, inner_skin):
    """A dilute, fast-moving start (many rebuilds, rows that gain and lose their pairs; with
    the inner list, intervals too short to filter, so FIRE falls back on the outer list): the
    energy and max |F_i| FIRE reports after a fixed number of steps are those recomputed
    from scratch at the returned positions (the engine's force buffers and row totals carry
    nothing stale across rebuilds)."""
    p = make_random(n=n, phi=0.35, seed=11, frac_coated=0.0)
    rng = np.random.default_rng(2)
    p = Packing(p.box, p.positions, p.diameters * rng.uniform(1.0, 1.9, n) ** (1 / 3))
    pot = Harmonic(k_att=0.0)
    q, res = fire(p, pot, ftol=0.0, max_steps=150, inner_skin=inner_skin)
    assert res.reason == "max_steps" and res.rebuilds > 3
    # with the inner list: filtered at the start, then mostly handed over to the outer list
    assert (res.filters > 0) == (inner_skin > 0) and res.filters < res.rebuilds
    e1, f = potentials.energy_and_forces(q, pot)
    assert res.energy == pytest.approx(e1, rel=1e-10)
    assert res.fmax == pytest.approx(np.max(np.linalg.norm(f, axis=1)), rel=1e-8)


@pytest.mark.parametrize("frac_coated", [0.0, 0.5])
def test_inner_list_gives_the_one_list_trajectory(frac_coated):
    """The two-level list (force loop over the pairs within cutoff + inner_skin, filtered
    from the skin-0.3 list) leaves no interacting pair out: across many filterings and
    several rebuilds from the cells the trajectory is the one-list trajectory to rounding
    (the force sums only come in another order), with the repulsion-only and the general
    (attractive well, cutoff factor r_c) loops; inner_skin >= skin is one list."""
    p = make_random(n=2000, phi=0.66, seed=5, frac_coated=frac_coated)
    pot = Harmonic()
    p, _ = fire(p, pot, ftol=0.0, max_steps=300, inner_skin=0.0)
    q1, r1 = fire(p, pot, ftol=0.0, max_steps=100, inner_skin=0.0)
    q2, r2 = fire(p, pot, ftol=0.0, max_steps=100, inner_skin=0.05)
    assert r1.filters == 0 and r2.filters > 5 and r2.rebuilds >= 2
    assert r2.energy == pytest.approx(r1.energy, rel=1e-12)
    assert r2.fmax == pytest.approx(r1.fmax, rel=1e-9)
    assert np.abs(p.box.wrap(q2.positions - q1.positions)).max() < 1e-11
    e, f = potentials.energy_and_forces(q2, pot)
    assert r2.energy == pytest.approx(e, rel=1e-12)
    assert r2.fmax == pytest.approx(np.max(np.linalg.norm(f, axis=1)), rel=1e-9)
    q3, r3 = fire(p, pot, ftol=0.0, max_steps=100, inner_skin=0.3)
    assert r3.filters == 0 and np.array_equal(q3.positions, q1.positions)


def test_energy_monotone_over_blocks():
    p = make_random(n=300, phi=0.66, seed=2, frac_coated=0.3)
    pot = Harmonic()
    es = [potentials.energy(p, pot)]
    q = p
    for _ in range(10):
        q, _ = fire(q, pot, ftol=0.0, max_steps=20, variant="fire")
        es.append(potentials.energy(q, pot))
    # FIRE is not strictly monotone step by step; over blocks it must go down overall
    assert es[-1] < 0.5 * es[0]


def test_stop_reasons():
    p = make_random(n=200, phi=0.66, seed=3, frac_coated=0.0)
    pot = Harmonic(k_att=0.0)
    _, r = fire(p, pot, ftol=0.0, max_steps=7)
    assert (r.reason, r.converged, r.steps) == ("max_steps", False, 7)
    e0 = potentials.energy(p, pot)
    _, r = fire(p, pot, ftol=0.0, etol=0.5 * e0)
    assert r.reason == "energy" and r.converged and r.energy < 0.5 * e0


def test_fire_params_validation():
    with pytest.raises(ValueError, match="dt_max"):
        FireParams(dt=0.5, dt_max=0.1).to_array()
    p = make_random(n=50, seed=0)
    with pytest.raises(ValueError, match="variant"):
        fire(p, variant="bfgs")
    with pytest.raises(ValueError, match="ftol"):
        fire(p, ftol=-1.0)
    with pytest.raises(ValueError, match="inner_skin"):
        fire(p, inner_skin=-0.1)


def test_overdamped_two_grains_analytic():
    """Two overlapping grains: d(ov)/dt = -2 k ov / gamma, so ov(t) = ov0 exp(-2 k t / gamma)."""
    from gelgrain import Box, Packing

    ov0 = 0.1
    p = Packing(Box.cube(10.0), [[0, 0, 0], [1 - ov0, 0, 0]], [1.0, 1.0])
    dt, n = 1e-3, 500
    q, _ = overdamped(p, Harmonic(k_att=0.0), dt=dt, n_steps=n, gamma=2.0)
    r = np.linalg.norm(q.box.wrap(q.positions[1] - q.positions[0]))
    t = dt * n
    # explicit Euler: ov_n = ov0 (1 - 2 k dt / gamma)^n
    assert 1 - r == pytest.approx(ov0 * (1 - 2 * dt / 2.0) ** n, rel=1e-10)
    assert 1 - r == pytest.approx(ov0 * np.exp(-2 * t / 2.0), rel=1e-3)


def test_overdamped_external_force_drift():
    from gelgrain import Box, Packing

    p = Packing(Box.cube(10.0), [[0, 0, 0]], [1.0])
    q, _ = overdamped(p, dt=0.1, n_steps=100, gamma=2.0, external_force=[0.0, 0.0, -0.3])
    assert np.allclose(q.unwrapped_positions[0], [0, 0, -0.3 / 2.0 * 10.0])


@pytest.mark.parametrize("inner", [0.0, 0.05])
def test_overdamped_matches_naive_euler(inner):
    """Many grains, repulsion and the coated-coated well, a constant external force: the
    kernel's Euler steps (particles renumbered, lists rebuilt and filtered, ghost rows) follow
    a naive all-pairs NumPy Euler integration, and the energy returned is the reference
    energy of the final positions; with the inner list the trajectory is the same."""
    from gelgrain._kernels import dynamics as kdyn

    from . import reference

    p = make_random(n=250, phi=0.62, seed=11, frac_coated=0.5)
    pot = Harmonic()
    h = p.box.to_matrix()
    ext = np.random.default_rng(3).normal(0.0, 0.05, (p.n, 3))
    dt, n, gamma = 0.05, 150, 1.5
    x, e_ref = reference.overdamped_euler(p.positions, p.diameters, p.typeid, h, ext, dt, gamma,
                                          n)
    q, e = overdamped(p, pot, dt=dt, n_steps=n, gamma=gamma, external_force=ext,
                      inner_skin=inner)
    assert np.abs(q.unwrapped_positions - x).max() < 1e-9
    assert e == pytest.approx(e_ref, rel=1e-10)
    kmat, kamat, rcmat = pot.matrices(p.types)
    _, rebuilds, filters, status, _ = kdyn.overdamped_run(
        p.positions.copy(), p.images.copy(), p.diameters, p.typeid, kmat, kamat, rcmat,
        pot.shift_well, h, pot.cutoff_factor(p), 0.3, inner, dt, gamma, n, ext, 2, False, 0, 1)
    assert status == 0 and rebuilds >= 2
    assert (filters > rebuilds) if inner > 0 else (filters == 0)


def test_overdamped_validation():
    p = make_random(n=20, seed=0)
    with pytest.raises(ValueError, match="inner_skin"):
        overdamped(p, inner_skin=-1.0)
    with pytest.raises(ValueError, match="external_force"):
        overdamped(p, external_force=np.zeros((3, 3)))


@pytest.mark.parametrize("variant", ["fire", "fire2"])
def test_continued_fire_calls_reproduce_themselves(variant):
    """FireState carries velocities, dt, alpha and the pending mixing across calls: two runs
    split at the same points agree bitwise, and a continued run gets further than a restart."""
    p = make_random(n=300, phi=0.66, seed=4, frac_coated=0.3)
    pot = Harmonic()
    runs = []
    for _ in range(2):
        q, r = fire(p, pot, ftol=0.0, max_steps=150, variant=variant)
        assert r.state.steps == 150 and np.any(r.state.velocities != 0)
        q, r2 = fire(q, pot, ftol=0.0, max_steps=150, variant=variant, state=r.state)
        assert r2.state.steps == 300
        runs.append((q.positions, r2.energy))
    assert np.array_equal(runs[0][0], runs[1][0]) and runs[0][1] == runs[1][1]
    with pytest.raises(ValueError, match=r"state\.velocities"):
        fire(p, pot, max_steps=1, state=r.state.__class__(np.zeros((3, 3)), r.state.scalars))


def test_paper_protocol_checkpoint_resume(tmp_path, monkeypatch):
    """Interrupted after the first checkpoint and resumed, the protocol gives the packing of an
    uninterrupted run with the same checkpoint interval; the checkpoint file is removed."""
    from gelgrain import protocols

    ck = tmp_path / "run.ckpt.gsd"
    kw = {"seed": 3, "phi0": 0.66, "checkpoint_every": 200}
    full = protocols.paper_protocol(500, checkpoint=tmp_path / "other.gsd", **kw)
    assert full.metadata["steps"] > 400 and not (tmp_path / "other.gsd").exists()
    assert full.metadata["parameters"]["checkpoint_every"] == 200
    real_fire = protocols.fire
    calls = {"n": 0}

    def crashing_fire(*a, **k):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real_fire(*a, **k)

    monkeypatch.setattr(protocols, "fire", crashing_fire)
    with pytest.raises(KeyboardInterrupt):
        protocols.paper_protocol(500, checkpoint=ck, **kw)
    assert ck.exists()
    monkeypatch.setattr(protocols, "fire", real_fire)
    resumed = protocols.paper_protocol(500, checkpoint=ck, **kw)
    assert np.array_equal(resumed.positions, full.positions)
    assert resumed.metadata["steps"] == full.metadata["steps"] and not ck.exists()
    with pytest.raises(ValueError, match="other parameters"):
        monkeypatch.setattr(protocols, "fire", crashing_fire)
        calls["n"] = 0
        with pytest.raises(KeyboardInterrupt):
            protocols.paper_protocol(500, checkpoint=ck, **kw)
        monkeypatch.setattr(protocols, "fire", real_fire)
        protocols.paper_protocol(500, checkpoint=ck, **{**kw, "seed": 4})


def test_fire_bitwise_identical_for_any_thread_count_and_input_order():
    """The engine renumbers particles in cell order at every rebuild: results are bitwise the
    same on 1 and 2 threads, and a permuted input gives the permuted output up to rounding
    (the order of the force sums follows the cell order, not the input order)."""
    import numba

    from gelgrain._config import num_threads

    p = make_random(n=1500, phi=0.66, seed=11, frac_coated=0.3)
    pot = Harmonic()
    runs = []
    for th in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
        with num_threads(th):
            q, r = fire(p, pot, ftol=0.0, max_steps=300)
        runs.append((q.positions, r.energy, r.rebuilds))
    assert r.rebuilds > 1  # renumbering during the run is exercised
    assert all(np.array_equal(runs[0][0], x[0]) and runs[0][1:] == x[1:] for x in runs)
    perm = np.random.default_rng(0).permutation(p.n)
    pp = Packing(p.box, p.positions[perm], p.diameters[perm], p.typeid[perm])
    qq, rr = fire(pp, pot, ftol=0.0, max_steps=300)
    assert rr.energy == pytest.approx(r.energy, rel=1e-9)
    assert np.allclose(qq.positions, q.positions[perm], atol=1e-8)


@pytest.mark.parametrize("nch", [1, 2, 3, 6])
def test_fire_dot_pass_sums_force_buffers_and_ghosts(nch):
    """FIRE's dot-product pass folds every ghost's force (its row of f and of every chunk
    buffer) into its source, adds the buffers of force chunks 1..nch-1 to the forces (nch >
    2: the merging path), zeroes the chunk buffers and ghost rows, and returns F.v, |F|^2,
    |v|^2, max |F_i|^2 of the kicked velocities. A chunk buffer is read only in its chunk's
    reach (real rows and ghosts its pairs can touch): NaN everywhere else must not leak in."""
    from gelgrain._kernels.fire import passes as kpass

    rng = np.random.default_rng(3)
    n, ng = 1000, 37
    cuts = np.linspace(0, n, nch + 1).astype(int)
    v = rng.normal(size=(n, 3))
    f = rng.normal(size=(n + ng, 3))
    fbuf = np.full((nch - 1, n + ng, 3), np.nan)
    reach = np.zeros((nch, 4), np.int64)
    for c in range(1, nch):
        # chunk c reaches from its first row a little past its last one, and some ghosts
        r0, r1 = cuts[c], min(n, cuts[c + 1] + 150)
        g0, g1 = sorted(rng.integers(0, ng + 1, 2))
        reach[c] = r0, r1, g0, g1
        fbuf[c - 1, r0:r1] = rng.normal(size=(r1 - r0, 3))
        fbuf[c - 1, n + g0:n + g1] = rng.normal(size=(g1 - g0, 3))
    gsrc = np.sort(rng.integers(0, n, ng))
    live = np.nan_to_num(fbuf, nan=0.0)
    ft = f[:n] + live[:, :n].sum(axis=0)
    np.add.at(ft, gsrc, f[n:] + live[:, n:].sum(axis=0))
    vt = v + 0.5 * 0.1 * ft
    p, ff, vv, fm = kpass._half_kick_dots(v, f, fbuf, 0.1, 1.0, True, gsrc, reach)
    assert np.allclose(f[:n], ft) and np.allclose(v, vt)
    for c in range(1, nch):  # read rows zeroed, the others untouched
        r0, r1, g0, g1 = reach[c]
        assert np.all(fbuf[c - 1, r0:r1] == 0.0) and np.all(fbuf[c - 1, n + g0:n + g1] == 0.0)
        assert np.isnan(fbuf[c - 1, :r0]).all() and np.isnan(fbuf[c - 1, r1:n]).all()
    assert np.all(f[n:] == 0.0)
    assert p == pytest.approx(np.sum(ft * vt)) and ff == pytest.approx(np.sum(ft**2))
    assert vv == pytest.approx(np.sum(vt**2))
    assert fm == pytest.approx(np.max(np.sum(ft**2, axis=1)))


def _engine_list(n, seed):
    """FIRE's cell-sorted ghost-row half list (skin 0.3) of a random packing of ``n``
    grains: (n, start, rows, nbr, gsrc)."""
    from gelgrain._kernels import cells as kc
    from gelgrain._kernels import fire as kf

    p = make_random(n=n, phi=0.64, seed=seed)
    h = p.box.to_matrix()
    nc = kc.cell_grid(h, 1.2 + 0.3)
    xd = np.column_stack([p.positions, 0.5 * p.diameters])
    xd, _, _, _, _, start, rows, nbr, gsrc, _, st = kf.resort_and_build(
        xd, n, np.zeros((n, 3), np.int64), np.zeros(n, np.int64), np.zeros((n, 3)),
        np.arange(n), h, nc, 1.0, 0.3, 0)
    assert st == 0 and gsrc.shape[0] > 0
    return n, start, rows, nbr, gsrc


def test_chunk_reach_bounds_the_rows_each_chunk_writes():
    """chunk_reach: every second particle of a chunk's pairs lies in its real-row range or
    its ghost range, and the ranges are tight (their ends are reached)."""
    from gelgrain._kernels import pair as kp

    n, start, _, nbr, _ = _engine_list(3000, 8)
    for nch in (1, 3, 7):
        b = kp.chunk_bounds(start, nch)
        rg = kp.pair_ranges(start, b)
        reach = kp.chunk_reach(nbr, rg, b, n)
        for c in range(nch):
            j = nbr[rg[c, 0]:rg[c, 1]].astype(np.int64)
            real, ghost = j[j < n], j[j >= n] - n
            assert reach[c, 0] == min(b[c], real.min()) and reach[c, 1] == real.max() + 1
            assert reach[c, 0] >= b[c]  # the half list reaches no particle before its row
            if ghost.size:
                assert (reach[c, 2], reach[c, 3]) == (ghost.min(), ghost.max() + 1)
            else:
                assert reach[c, 2] == reach[c, 3]


@pytest.mark.parametrize("team", [1, 2, 3, 16, 70])
def test_dots_split_gives_members_contiguous_blocks_of_equal_cost(team):
    """The team's dots pass blocks (fire._dots_split): every pass chunk to exactly one member,
    in order, each member a chunk while there are enough; with no buffer or ghost rows, equal
    rows per member to within a chunk; with a buffer's reach (and ghosts) in the second half,
    the first member's block grows, each block's cost (rows + 2 x merged rows + 2 x ghosts)
    within one chunk's cost of the mean."""
    from gelgrain._kernels.fire import team as kteam

    n, nch = 32768, 32
    none = np.zeros((2, 4), np.int64)
    ghosts0 = np.empty(0, np.int64)
    reach = np.array([[0, 0, 0, 0], [16000, 20500, 0, 0]], np.int64)
    gsrc = np.sort(np.concatenate([np.arange(0, 1300), np.arange(17000, 33000, 9) % n]))
    for rch, gs in ((none, ghosts0), (reach, gsrc)):
        split = kteam._dots_split(n, nch, team, gs, rch)
        assert split.shape == (team + 1,) and split[0] == 0 and split[-1] == nch
        assert np.all(np.diff(split) >= (1 if nch >= team else 0))
        lo = np.arange(nch) * n // nch
        hi = np.arange(1, nch + 1) * n // nch
        cost = (hi - lo).astype(float)
        cost += 2.0 * np.clip(np.minimum(hi, rch[1, 1]) - np.maximum(lo, rch[1, 0]), 0, None)
        cost += 2.0 * (np.searchsorted(gs, hi) - np.searchsorted(gs, lo))
        if team <= nch:
            block = np.add.reduceat(cost, split[:-1])
            assert np.all(np.abs(block - cost.sum() / team) <= cost.max()), (split, block)
    if team == 2:
        assert kteam._dots_split(n, nch, 2, ghosts0, none)[1] == 16
        assert kteam._dots_split(n, nch, 2, gsrc, reach)[1] > 16


@pytest.mark.parametrize("nch", [2, 3, 5, 40])
def test_chunk_heads_give_each_force_row_one_direct_writer(nch):
    """chunk_heads: outside their heads (whose forces go to the chunks' buffers) the force
    chunks add into disjoint rows of f, real and ghost rows alike, so they can run at once
    with no race and a fixed order of sums; chunk 0 has no head, a head stays inside its
    chunk, and chunks thinner than the pairs' reach (40 here) are all head."""
    from gelgrain._kernels import pair as kp

    n, start, rows, nbr, gsrc = _engine_list(4000, 5)
    # chunk_heads reads each row's ghost entries from its end: they must come last
    ghost = nbr >= n
    same_row = rows[1:] == rows[:-1]
    assert ghost.any() and not np.any(same_row & ghost[:-1] & ~ghost[1:])
    assert np.array_equal(rows, np.repeat(np.arange(n), np.diff(start)))
    b = kp.chunk_bounds(start, nch)
    heads = kp.chunk_heads(start, nbr, b, n, gsrc.shape[0])
    assert heads[0] == b[0] and np.all(heads >= b[:-1]) and np.all(heads <= b[1:])
    writer = np.full(n + gsrc.shape[0], -1)
    for c in range(nch):
        lo, hi = start[heads[c]], start[b[c + 1]]
        for slots in (rows[lo:hi], nbr[lo:hi]):
            w = writer[slots]
            assert np.all((w == -1) | (w == c)), f"chunk {c} shares a row of f"
            writer[slots] = c
    thin = any(heads[c] < b[c + 1] for c in range(1, nch))
    if nch == 40:
        assert not thin and np.all(heads[1:] == b[2:])
    else:
        # the heads are short (about the pairs' reach, ~2 cell layers): with 2 or 3 chunks of
        # this box most of every chunk's rows add into f directly
        share = 0.5 if nch <= 3 else 0.9
        assert thin and np.all(heads[1:] - b[1:-1] < share * np.diff(b)[1:])
    hs = kp.head_splits(rows, kp.pair_ranges(start, b), heads)
    assert np.array_equal(hs, start[heads])


@pytest.mark.parametrize("frac_coated", [0.0, 0.5])
@pytest.mark.parametrize("nch", [1, 3])
def test_fused_filter_and_force_pass_equals_filter_then_forces(frac_coated, nch):
    """forces_filter_acc (FIRE's filtering step: the inner list and the forces in one pass
    over the outer list) gives filter_pairs' inner list and ranges exactly, the forces of
    forces_ranges_acc over that list (the other pairs add zeros), and its energy to
    rounding; repulsion-only loop and general loop (attractive well, cutoff factor r_c)."""
    from gelgrain._kernels import cells as kc
    from gelgrain._kernels import fire as kf
    from gelgrain._kernels import pair as kp

    p = make_random(n=3000, phi=0.66, seed=11, frac_coated=frac_coated)
    pot = Harmonic()
    kmat, kamat, rcmat = pot.matrices(p.types)
    factor, skin, inner = pot.cutoff_factor(p), 0.3, 0.05
    n = p.n
    h = p.box.to_matrix()
    nc = kc.cell_grid(h, factor * p.diameters.max() + skin)
    xd = np.column_stack([p.positions, 0.5 * p.diameters])
    xd, _, spec, _, _, start, rows, nbr, gsrc, gshift, st = kf.resort_and_build(
        xd, n, np.zeros((n, 3), np.int64), p.typeid.copy(), np.zeros((n, 3)), np.arange(n), h,
        nc, factor, skin, 0)
    assert st == 0
    xd[:n, :3] += 0.03 * np.random.default_rng(2).normal(size=(n, 3))  # moved since the build
    kp.update_ghosts(xd, n, gsrc, gshift)
    ku = kp.uniform_repulsion(kmat, kamat, spec)
    assert (ku > 0) == (frac_coated == 0.0)
    b = kp.chunk_bounds(start, nch)
    m = nbr.shape[0]

    def buffers():
        return np.zeros((n + gsrc.shape[0], 3)), np.zeros((nch - 1, n + gsrc.shape[0], 3))

    rows1, nbr1, rg1 = np.empty_like(rows), np.empty_like(nbr), np.empty((nch, 2), np.int64)
    kept = kc.filter_pairs(xd, start, rows, nbr, factor, inner, b, rows1, nbr1, rg1)
    heads = kp.chunk_heads(start, nbr, b, n, gsrc.shape[0])
    f1, fb1 = buffers()
    e1 = kp.forces_ranges_acc(xd, spec, kmat, kamat, rcmat, False, rows1, nbr1, rg1,
                              kp.head_splits(rows1, rg1, heads), fb1, f1, ku)
    rows2, nbr2, rg2 = np.empty_like(rows), np.empty_like(nbr), np.empty((nch, 2), np.int64)
    f2, fb2 = buffers()
    e2 = kp.forces_filter_acc(xd, spec, kmat, kamat, rcmat, False, rows, nbr,
                              kp.pair_ranges(start, b),
                              kp.head_splits(rows, kp.pair_ranges(start, b), heads), fb2, f2,
                              ku, factor, inner, rows2,
                              nbr2, rg2, np.empty(0, np.uint8))
    assert 0.3 * m < kept < 0.9 * m  # the filter drops pairs, and keeps many
    assert np.array_equal(rg1, rg2)
    for lo, hi in rg1:
        assert np.array_equal(rows1[lo:hi], rows2[lo:hi])
        assert np.array_equal(nbr1[lo:hi], nbr2[lo:hi])
    assert np.array_equal(f1, f2) and np.array_equal(fb1, fb2)  # zeros added: exact
    assert e2 == pytest.approx(e1, rel=1e-13) and e1 != 0.0
    # and the forces are the physical ones: all-pairs reference over the real particles
    ft = f1[:n] + fb1[:, :n].sum(axis=0)
    np.add.at(ft, gsrc, f1[n:] + fb1[:, n:].sum(axis=0))
    q = Packing(p.box, xd[:n, :3].copy(), 2.0 * xd[:n, 3], spec[:n].copy(), types=p.types)
    e_ref, f_ref = potentials.energy_and_forces(q, pot)
    assert e1 == pytest.approx(e_ref, rel=1e-12)
    assert np.abs(ft - f_ref).max() < 1e-12 * np.abs(f_ref).max()


def test_force_chunks_rule(monkeypatch):
    """force_chunks: the CPU count, capped at 64 and at 0.5 N^(1/3) (about the cell layers),
    at least min(2, CPUs), never the thread count; GELGRAIN_FORCE_CHUNKS overrides it."""
    from gelgrain import _config

    monkeypatch.delenv("GELGRAIN_FORCE_CHUNKS", raising=False)
    monkeypatch.setattr(_config.os, "cpu_count", lambda: 2)
    assert [_config.force_chunks(n) for n in (1, 2, 500, 32768, 10**6)] == [1, 2, 2, 2, 2]
    monkeypatch.setattr(_config.os, "cpu_count", lambda: 128)
    assert [_config.force_chunks(n) for n in (2, 4096, 32768, 10**6, 10**8)] == [2, 8, 16, 50, 64]
    with _config.num_threads(1):
        assert _config.force_chunks(32768) == 16
    monkeypatch.setenv("GELGRAIN_FORCE_CHUNKS", "5")
    assert _config.force_chunks(10) == 5


@pytest.mark.parametrize("nchunk", [1, 3, 7])
def test_fire_trajectory_does_not_depend_on_the_force_chunks(monkeypatch, nchunk):
    """Any number of force chunks (each its own buffer, read only in its reach) gives the
    two-chunk trajectory to rounding, with the attractive well and many rebuilds, and the same
    result bitwise on 1 and 2 threads."""
    import numba

    from gelgrain import minimize
    from gelgrain._config import num_threads

    pot = Harmonic()
    p, _ = fire(make_random(n=3000, phi=0.66, seed=21, frac_coated=0.5), pot, ftol=0.0,
                max_steps=300)
    monkeypatch.setattr(minimize, "force_chunks", lambda n: 2)
    q2, r2 = fire(p, pot, ftol=0.0, max_steps=150)
    monkeypatch.setattr(minimize, "force_chunks", lambda n: nchunk)
    runs = []
    for th in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
        with num_threads(th):
            runs.append(fire(p, pot, ftol=0.0, max_steps=150))
    (q, r), (qq, rr) = runs[0], runs[-1]
    assert r.rebuilds >= 2 and r.filters > 5
    assert np.array_equal(q.positions, qq.positions) and r.energy == rr.energy
    assert np.abs(p.box.wrap(q.positions - q2.positions)).max() < 1e-10
    assert r.energy == pytest.approx(r2.energy, rel=1e-11)


def test_fire_update_pass_moves_ghosts_and_zeroes_forces():
    """FIRE's update pass (velocity Verlet, mode 0) moves the particles, keeps every ghost row
    at its source plus its shift, zeroes the used forces and returns the displacement bound
    (u_1 + u_2)^2 of the two largest displacements from the reference."""
    from gelgrain._kernels.fire import passes as kpass

    rng = np.random.default_rng(4)
    n, ng = 500, 41
    gsrc = np.sort(rng.integers(0, n, ng))
    gshift = rng.choice([-7.0, 0.0, 7.0], size=(ng, 3))
    xd = rng.uniform(0, 7, size=(n + ng, 4))
    v = rng.normal(size=(n, 3))
    f = rng.normal(size=(n + ng, 3))
    ref = xd[:n, :3].copy()
    dt, a, b = 0.05, 0.9, 0.02
    vmix = a * v + b * f[:n]
    xt = xd[:n, :3] + dt * vmix + 0.5 * dt * dt * f[:n]
    vt = vmix + 0.5 * dt * f[:n]
    disp2 = kpass._update(xd, v, f, ref, dt, 1.0, a, b, False, 0, gsrc, gshift)
    assert np.allclose(xd[:n, :3], xt) and np.allclose(v, vt)
    assert np.allclose(xd[n:, :3], xd[gsrc, :3] + gshift) and np.all(xd[n:, 3] == xd[gsrc, 3])
    assert np.all(f[:n] == 0.0)
    u = np.sort(np.linalg.norm(xt - ref, axis=1))
    assert disp2 == pytest.approx((u[-1] + u[-2]) ** 2)


@pytest.mark.parametrize("mode", [0, 1, 2])
def test_fire_pass_serial_twins_equal_parallel_kernels(mode):
    """The serial twins FIRE calls on one thread (_config.parallel_and_serial) give the
    parallel kernels' results bitwise, for the update pass in each mode and the dot pass with
    a chunk buffer; each twin has its own qualified name (so numba caches it apart)."""
    from gelgrain._kernels.fire import passes as kpass

    assert kpass._update_serial.py_func.__qualname__ == "_update_serial"
    assert kpass._half_kick_dots_serial.py_func.__qualname__ == "_half_kick_dots_serial"
    rng = np.random.default_rng(5)
    n, ng = 5000, 300  # several pass chunks
    gsrc = np.sort(rng.integers(0, n, ng))
    gshift = rng.choice([-9.0, 0.0, 9.0], size=(ng, 3))
    xd = rng.uniform(0, 9, size=(n + ng, 4))
    v = rng.normal(size=(n, 3))
    f = rng.normal(size=(n + ng, 3))
    fbuf = np.zeros((1, n + ng, 3))
    fbuf[0, n // 3:] = rng.normal(size=(n + ng - n // 3, 3))
    reach = np.array([[0, n, 0, ng], [n // 3, n, 0, ng]], np.int64)
    ref = xd[:n, :3] + 0.01 * rng.normal(size=(n, 3))
    outs = []
    for par, dots in ((kpass._update, kpass._half_kick_dots),
                      (kpass._update_serial, kpass._half_kick_dots_serial)):
        a = [x.copy() for x in (xd, v, f, fbuf)]
        d2 = par(a[0], a[1], a[2], ref, 0.05, 1.0, 0.9, 0.02, mode == 1, mode, gsrc, gshift)
        a[2][:] = f  # the forces of the next step, then the dot pass on them
        sums = dots(a[1], a[2], a[3], 0.05, 1.0, mode == 0, gsrc, reach)
        outs.append((d2, sums, a))
    (d2p, sp, ap), (d2s, ss, as_) = outs
    assert d2p == d2s and sp == ss
    assert all(np.array_equal(x, y) for x, y in zip(ap, as_, strict=True))
    assert d2p > 0.0 and sp[1] > 0.0 and not np.array_equal(ap[0], xd)  # the passes did work


@pytest.mark.parametrize("variant", ["fire", "fire2"])
def test_fire_persistent_region_takes_the_steps_of_the_per_pass_regions(monkeypatch, variant):
    """On 2 threads the steps between list events run in one parallel region whose threads
    meet at spin barriers (_kernels.sync); with GELGRAIN_TEAM=0 every pass enters a region of
    its own. The two give bitwise the same run: the same positions, energy, steps, list
    events, and the same stop (a step cap, then a force tolerance met inside the region)."""
    import numba

    from gelgrain._config import num_threads, team_threads

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 numba threads")
    p = make_random(n=3000, phi=0.66, seed=5, frac_coated=0.4)
    pot = Harmonic()
    runs = []
    with num_threads(2):
        for team in ("1", "0"):
            monkeypatch.setenv("GELGRAIN_TEAM", team)
            assert team_threads() == (2 if team == "1" else 0)
            runs.append([fire(p, pot, ftol=ftol, max_steps=steps, variant=variant)
                         for ftol, steps in ((0.0, 400), (2e-3, 5000))])
    for (q1, r1), (q0, r0) in zip(*runs, strict=True):
        assert np.array_equal(q1.positions, q0.positions) and r1 == r0
    (_, capped), (_, met) = runs[0]
    assert capped.rebuilds >= 2 and capped.filters > 5 and capped.reason == "max_steps"
    assert met.converged and met.reason == "force" and met.fmax < 2e-3


def test_fire_persistent_region_runs_the_plain_steps():
    """The persistent region really runs (not a silent fallback to the per-pass regions):
    on 2 threads with a team of 2 it takes most steps (all but the list events); with team 0,
    or a team of 2 on one thread (its start gives up), it takes none; the runs agree bitwise."""
    import numba

    from gelgrain._config import num_threads
    from gelgrain._kernels import fire as kf

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 numba threads")
    p = make_random(n=3000, phi=0.66, seed=5, frac_coated=0.4)
    pot = Harmonic()
    kmat, kamat, rcmat = pot.matrices(p.types)
    outs = []
    for threads, team in ((2, 2), (2, 0), (1, 2)):
        pos, img, vel = p.positions.copy(), p.images.copy(), np.zeros((p.n, 3))
        state = np.zeros(kf.N_STATE)
        with num_threads(threads):
            out = kf.fire_minimize(pos, img, p.diameters, p.typeid, kmat, kamat, rcmat,
                                   pot.shift_well, p.box.to_matrix(), pot.cutoff_factor(p), 0.3,
                                   0.05, 0.0, -np.inf, 300, FireParams().to_array(), 0, vel,
                                   state, 2, threads == 1, team, 1)
        outs.append((pos, out))
    (pos2, out2), (pos0, out0), (pos1, out1) = outs
    assert out2[0] == 300 and out2[8] > 200  # list events: rebuild and filtering steps
    assert out0[8] == 0 and out1[8] == 0
    for pos, out in ((pos0, out0), (pos1, out1)):
        assert np.array_equal(pos, pos2) and out[:8] == out2[:8]


def test_block_needs_match_a_naive_scan():
    """The wavefront's bookkeeping (module _kernels.wavefront) against NumPy on a list with
    ghosts and four chunks: each block's need (one past the largest particle of its own chunk
    that its pairs touch, at least its end), each chunk's prefix touched by other chunks, and
    the blocks' pair ranges of an inner list filtered from the outer one."""
    from gelgrain._kernels import cells as kc
    from gelgrain._kernels import fire as kf
    from gelgrain._kernels import pair as kp
    from gelgrain._kernels import wavefront as kw

    p = make_random(n=3000, phi=0.64, seed=2)
    n = p.n
    h = p.box.to_matrix()
    nc = kc.cell_grid(h, float(p.diameters.max()) + 0.3)
    xd = np.column_stack([p.positions, 0.5 * p.diameters])
    xd, _, _, _, _, start, rows, nbr, gsrc, _, st = kf.resort_and_build(
        xd, n, np.zeros((n, 3), np.int64), np.zeros(n, np.int64), np.zeros((n, 3)),
        np.arange(n), h, nc, 1.0, 0.3, 0)
    assert st == 0 and gsrc.size > 0
    bounds = kp.chunk_bounds(start, 4)
    need, ext = kw.block_needs(start, nbr, bounds, n, gsrc)
    src = np.where(nbr >= n, gsrc[np.maximum(nbr.astype(np.int64) - n, 0)], nbr)
    chunk_of = np.searchsorted(bounds, np.arange(n), side="right") - 1
    row_chunk = chunk_of[rows]
    own = chunk_of[src] == row_chunk
    nb = kw.n_blocks(bounds)
    assert need.shape == (4, nb) and nb == -(-np.diff(bounds).max() // kw.BLOCK)
    for c in range(4):
        lo, hi = bounds[c], bounds[c + 1]
        foreign = src[(chunk_of[src] == c) & (row_chunk != c)]
        assert ext[c] == max(lo, foreign.max() + 1 if foreign.size else lo)
        for k in range(nb):
            r0, r1 = min(lo + k * kw.BLOCK, hi), min(lo + (k + 1) * kw.BLOCK, hi)
            sel = (rows >= r0) & (rows < r1) & own
            assert need[c, k] == max(r1, src[sel].max() + 1 if sel.any() else r1)
    assert (ext > bounds[:-1]).any()  # the chunks do touch each other's particles
    # an inner list: the blocks' first pairs, chunk by chunk
    rows_i, nbr_i = np.empty_like(rows), np.empty_like(nbr)
    ranges = np.empty((4, 2), np.int64)
    kc.filter_pairs(xd, start, rows, nbr, 1.0, 0.05, bounds, rows_i, nbr_i, ranges)
    bp = kw.block_pairs(rows_i, ranges, bounds, nb)
    for c in range(4):
        seg = rows_i[ranges[c, 0]:ranges[c, 1]]
        for k in range(nb + 1):
            r = min(bounds[c] + k * kw.BLOCK, bounds[c + 1])
            assert bp[c, k] == ranges[c, 0] + np.count_nonzero(seg < r)


@pytest.mark.parametrize("variant", [0, 1])
def test_fire_wavefront_sweeps_are_bitwise_the_plain_passes(variant):
    """FIRE's plain steps as wavefront sweeps (the update of each block's particles just
    before its pairs' forces) give bitwise the run of the separate passes: the same positions,
    energy, steps and list events, on one thread and in the two-thread persistent region,
    with the sweeps forecast to pass the list's bound run as passes (wave 1 on one thread, 2
    in the region), or all steps as sweeps (wave 3, those that pass it thrown away). And the
    sweeps do run, and wave 1 leaves the region's steps alone."""
    import numba

    from gelgrain._config import num_threads
    from gelgrain._kernels import fire as kf

    p = make_random(n=3000, phi=0.66, seed=5, frac_coated=0.4)
    pot = Harmonic()
    kmat, kamat, rcmat = pot.matrices(p.types)
    two = numba.config.NUMBA_NUM_THREADS >= 2
    cases = [(1, 0, 0), (1, 0, 1), (1, 0, 3)] + ([(2, 2, 2), (2, 2, 3), (2, 2, 1)] if two
                                                 else [])
    outs = []
    for threads, team, wave in cases:
        pos, img, vel = p.positions.copy(), p.images.copy(), np.zeros((p.n, 3))
        state = np.zeros(kf.N_STATE)
        with num_threads(threads):
            out = kf.fire_minimize(pos, img, p.diameters, p.typeid, kmat, kamat, rcmat,
                                   pot.shift_well, p.box.to_matrix(), pot.cutoff_factor(p), 0.3,
                                   0.05, 0.0, -np.inf, 300, FireParams().to_array(), variant,
                                   vel, state, 2, threads == 1, team, wave)
        outs.append((pos, vel, out))
    pos0, vel0, out0 = outs[0]
    assert out0[0] == 300 and out0[4] >= 2 and out0[5] > 5 and out0[9] == 0
    for (_, team, wave), (pos, vel, out) in zip(cases[1:], outs[1:], strict=True):
        assert np.array_equal(pos, pos0) and np.array_equal(vel, vel0) and out[:8] == out0[:8]
        plain = 300 - out[4] - out[5]  # steps without a list event, about
        if wave == 1 and team > 1:
            assert out[9] == 0 and out[8] > 200
        else:
            assert out[9] > (0.9 if wave == 3 else 0.5) * plain
    assert outs[2][2][9] > outs[1][2][9]  # wave 3 sweeps before the list events too


def test_wave_mode_switch(monkeypatch):
    """GELGRAIN_WAVE: unset, the sweeps from WAVE_MIN_N grains on; 0..3 as set; anything else
    a clear error naming the variable. Through the API the runs agree bitwise either way."""
    from gelgrain import _config

    monkeypatch.delenv("GELGRAIN_WAVE", raising=False)
    assert _config.wave_mode(_config.WAVE_MIN_N - 1) == 0
    assert _config.wave_mode(_config.WAVE_MIN_N) == 1
    runs = []
    for v in ("0", "1", "2", "3"):
        monkeypatch.setenv("GELGRAIN_WAVE", v)
        assert _config.wave_mode(10) == int(v)
        runs.append(fire(make_random(n=1500, phi=0.66, seed=3), Harmonic(), ftol=0.0,
                         max_steps=120))
    for q, r in runs[1:]:
        assert np.array_equal(q.positions, runs[0][0].positions) and r == runs[0][1]
    monkeypatch.setenv("GELGRAIN_WAVE", "yes")
    with pytest.raises(ValueError, match="GELGRAIN_WAVE"):
        _config.wave_mode(10)
