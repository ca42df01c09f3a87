"""FIRE energy minimisation with the whole loop, neighbour-list rebuilds included, in numba:
the driver.

The package splits the loop by job: :mod:`.rules` (FIRE's mixing, time-step adaptation and
stop tests, the ``params`` and ``state`` layouts), :mod:`.passes` (the update and dot passes,
the wavefront sweep's pieces), :mod:`.lists` (rebuilds and the two-level list's events),
:mod:`.team` (the plain steps in one parallel region), :mod:`.records` (the named tuples
they pass around), and this driver, which runs the steps with a list event and hands the
others to the team.

Stop reasons (returned as an int): 1 max |F_i| < ftol, 2 total energy < etol, 3 step cap.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..._config import NJIT
from ..box import wrap_positions
from ..cells import cell_grid, filter_pairs, half_pairs_estimate, perpendicular_widths, shift_table
from ..escape import escaped_moves, nan_rows, side_forces
from ..pair import _pair_table, pair_ranges, uniform_repulsion
from .lists import (
    _ESC_FRACTION,
    _ESC_INNER,
    _ESC_MIN,
    _ESC_OUTER,
    _ESC_SIDE,
    _list_blocks,
    _list_choice,
    _outer,
    _rebuild,
    _resort_build,
    _side_list,
)
from .passes import _dots_on, _filter_force_on, _force_on, _update_on, zero_reach
from .records import Conf, Grains, Kick, Lst, Pot, Run, Side
from .rules import (
    P_ALPHA0,
    P_DT0,
    P_MASS,
    REASON_MAX_STEPS,
    S_DT,
    S_STEPS,
    STOP_NOT_FINITE,
    VARIANT_OVERDAMPED,
    _after_step,
    _fire_scalars,
    _next_update,
    _put_fire_scalars,
    _stop,
)
from .team import (
    T_DISP2,
    T_E,
    T_FAIL,
    T_FF,
    T_FMAX2,
    T_P,
    T_PENDING,
    T_SIZE,
    T_STEP,
    T_VV,
    T_WAVES,
    _put_team_state,
    _team_steps,
)


@njit(**NJIT)
def fire_minimize(pos, images, diam, species, kmat, kamat, rcmat, shift, h, factor, skin,
                  inner, ftol, etol, max_steps, params, variant, vel, state, nchunk, serial,
                  team, wave_mode):
    """Minimise the energy in place. Returns (steps, reason, energy, fmax, rebuilds, filters,
    status, escaped, team_steps, wave_steps): ``rebuilds`` list builds from the cells,
    ``filters`` inner-list filterings, ``escaped`` particles escaped from the two-level list
    (counted once per build; :mod:`gelgrain._kernels.escape`), ``team_steps`` the steps run
    in the persistent region (``team`` below), ``wave_steps`` the steps run as wavefront
    sweeps (``wave_mode`` below).

    Pairs are listed when closer than factor (r_i + r_j) + ``skin`` [length] (rebuilt from the
    cells when the two largest displacements since the build add up to more than ``skin``). With
    0 < ``inner`` < ``skin`` [length] the force kernel runs over a second, shorter list: the
    pairs of the first closer than factor (r_i + r_j) + ``inner``, filtered from it again
    whenever the particles moved (u_1 + u_2) > inner since the last filtering, or less when the
    first list has less than ``inner`` of its skin left (rebuilt from the cells when under inner
    / 2 is left). An inner list that lasted fewer than ``lists._FAST_STEPS`` steps (fast motion:
    a filtering would not pay) hands over to the first list alone until the next build, and a
    build filters again only if the list it replaces lasted at least 2 ``lists._FAST_STEPS``
    steps. Both lists are exact: no pair within its cutoff is ever left out. At phi = 0.66 and
    skin 0.3 the inner list (inner = 0.05) has 31% fewer pairs. ``inner`` <= 0 or >= ``skin``:
    one list. With the two lists (and at least 3 cells per box vector) the fastest movers escape
    at a filtering (:mod:`gelgrain._kernels.escape`): their pairs come from a side list, and the
    displacement bounds above are over the other particles, so the lists are no longer rebuilt
    for a few grains' sake.

    ``vel`` (N, 3) and ``state`` (N_STATE,) hold the FIRE state (velocities; dt, alpha,
    N_P>0, pending mixing, steps done) and are updated in place, so a minimisation can be
    continued (checkpoints); ``state[S_DT] <= 0`` starts afresh. Internally the particles are
    renumbered in cell order at every list rebuild (memory locality; the order of the force
    sums follows, so results depend on it at rounding level only) and put back in their order
    at the end.

    ``nchunk``: number of force chunks (:func:`gelgrain._config.force_chunks`), each with its
    own force buffer, reduced in a fixed order: results do not depend on the thread count.
    ``serial`` (numba runs on one thread): the passes' serial twins instead of their parallel
    regions (:func:`gelgrain._config.parallel_and_serial`; the same results). ``team`` > 1
    (:func:`gelgrain._config.team_threads`): the steps between list events run in one parallel
    region of that many threads (:func:`gelgrain._kernels.fire.team._team_steps`; the same
    results again); 0: a parallel region per pass. ``wave_mode``
    (:func:`gelgrain._config.wave_mode`) 1: the plain steps on one thread run as wavefront
    sweeps (the update and the forces in one sweep, module :mod:`gelgrain._kernels.wavefront`)
    unless the step is expected to need a list event (the same results again); 2: those of the
    persistent region too; 3: every plain step, even before a list event (tests: the sweep is
    then thrown away); 0: never.

    ``variant`` 2 runs overdamped dynamics instead (module rules): ``max_steps`` Euler
    steps of ``params[P_DT0]``, ``params[P_MASS]`` the drag gamma and ``vel`` the external
    forces (``ftol`` = 0 and ``etol`` = -inf: no other stop), ``state`` only written.
    """
    n = pos.shape[0]
    xd = np.empty((n, 4))
    xd[:, :3] = pos
    xd[:, 3] = 0.5 * diam
    g0 = Grains(xd, images.copy(), species.copy(), vel.copy(), np.arange(n))
    return _fire_core(g0, kmat, kamat, rcmat, shift, h, factor, skin, inner, ftol, etol,
                      max_steps, params, variant, state, (pos, images, vel), nchunk, serial,
                      team, wave_mode)


@njit(**NJIT)
def _put_back(g, outs):
    """The grains ``g`` (:class:`~.records.Grains`) back in their original order into
    ``outs`` = (positions, images, velocities)."""
    pos, images, vel = outs
    for q in range(g.perm.shape[0]):
        i = g.perm[q]
        for a in range(3):
            pos[i, a] = g.xd[q, a]
            images[i, a] = g.images[q, a]
            vel[i, a] = g.v[q, a]


@njit(**NJIT)
def _fire_core(g0, kmat, kamat, rcmat, shift, h, factor, skin, inner, ftol, etol, max_steps,
               params, variant, state, outs, nchunk, serial, team, wave_mode):
    """:func:`fire_minimize` from the grains ``g0`` (:class:`~.records.Grains`, in their
    original order), the results written to ``outs`` = (positions, images, velocities)."""
    n = g0.xd.shape[0]
    cut_max = factor * 2.0 * np.max(g0.xd[:, 3])
    nc = cell_grid(h, cut_max + skin)
    if state[S_DT] <= 0.0 and variant != VARIANT_OVERDAMPED:
        g0.v[:, :] = 0.0
    # two-level list (see fire_minimize): the force kernel runs over the pair ranges
    # ``ranges`` of (rows, nbr): the outer list from the cells (``o``, built at positions
    # ref_o) or, while ``on``, the inner list filtered from it (rows_i, nbr_i, at positions
    # ref; each force chunk's pairs where they were in the outer list). The force chunks are
    # the outer list's. Escaped particles (module escape) with the cell search only
    two = inner > 0.0 and inner < skin
    esc_on = two and nc[0] >= 3 and nc[1] >= 3 and nc[2] >= 3
    # the force chunks' row blocks (module wavefront) are needed if this run may sweep: a
    # team only with wave_mode >= 2; on one thread, a team of one, with 1 too, also after a
    # team that failed to start
    may_sweep = wave_mode >= 2 or (wave_mode == 1 and serial)
    slack = np.min(perpendicular_widths(h) / nc) - cut_max  # cell width left over the cutoff
    cf = Conf(h, nc, factor, skin, inner, nchunk, two, may_sweep, esc_on,
              (_ESC_OUTER * skin) ** 2, (_ESC_INNER * inner) ** 2, slack, shift_table(h))
    # the first build in one pass: room for 25% more pairs than an ideal gas's (a relaxed
    # packing has 8% more; a counting pass first would double the build's cost, 9 instead of
    # 4 ms at N = 32768 on 2 threads)
    est = half_pairs_estimate(g0.xd, n, h, factor, skin)
    xd, images, species, v, perm, start, rows, nbr, gsrc, gshift, status, cstart = (
        _resort_build(g0.xd, n, g0.images, g0.species, g0.v, g0.perm, h, nc, factor, skin,
                      est + est // 4 + 1024))
    if status != 0:
        return 0, 0, np.nan, np.nan, 0, 0, status, 0, 0, 0
    g = Grains(xd, images, species, v, perm)
    o = _outer(start, rows, nbr, gsrc, gshift, cstart, nchunk, n, may_sweep)
    on = two
    rows_i = o.rows
    nbr_i = o.nbr
    ranges = pair_ranges(o.start, o.bounds)
    ref_o = np.empty((0, 3))
    filters = np.int64(0)
    if two:
        rows_i = np.empty_like(o.rows)
        nbr_i = np.empty_like(o.nbr)
        filter_pairs(g.xd, o.start, o.rows, o.nbr, factor, inner, o.bounds, rows_i, nbr_i,
                     ranges)
        rows = rows_i
        nbr = nbr_i
        filters = 1
        ref_o = g.xd[:n, :3].copy()
    bp, hs = _list_blocks(rows, ranges, o.bounds, o.need, o.heads)  # ... in the list in use
    # (counters start as int64 values, not literal 0s: numba compiles a callee again for
    # each argument type it meets before the loop's types settle, a literal among them)
    last_list = np.int64(0)  # step of the last build or filtering
    # f and the chunk buffers fbuf[c - 1] of chunks c = 1..C - 1 (rows: N particles, then G
    # ghosts) are zero on entry to the force kernel, the buffers in their chunks' reach
    # (``o.reach``, of the heads' pairs in the outer list; the inner list reaches no further;
    # outside the heads the chunks add into f directly, pair.chunk_heads): real rows of f
    # are zeroed by the update pass once used, the rest by the dot pass (which sums them and
    # folds the ghost rows into their sources); zero_reach zeroes a new reach at each build.
    # The buffers are allocated empty: rows out of reach are never written nor read, so
    # their pages are never touched (C buffers of N + G rows would otherwise cost C times the
    # memory and time of one). The update pass moves the ghosts. They are allocated with room
    # for more ghosts and stay while the ghosts fit (no new pages to fault in at every
    # rebuild; rows past N + G are never touched)
    ng = o.gsrc.shape[0]
    f = np.zeros((n + ng + ng // 4 + 64, 3))
    fbuf = np.empty((nchunk - 1, f.shape[0], 3))
    zero_reach(fbuf, o.reach, n)
    ku = uniform_repulsion(kmat, kamat, g.species)
    tab = _pair_table(kmat, kamat, rcmat, shift)
    ns = np.uint64(kmat.shape[0])
    pot = Pot(g.species, kmat, kamat, rcmat, shift, ns, tab, ku)
    ref = g.xd[:n, :3].copy()
    # escaped particles: ``elist[:ne]`` and their side list (sa, sb, ssh)[:nsp], built at
    # positions ``xs``; the others had moved at most u1o since the outer list's build at the
    # last filtering
    ecap = max(_ESC_MIN, n // _ESC_FRACTION) if esc_on else 0
    elist = np.empty(ecap, np.int64)
    xs = np.empty((ecap, 3))
    ne = np.int64(0)
    mask = np.zeros(f.shape[0], np.uint8)
    nomask = np.empty(0, np.uint8)
    sa = np.empty(16 * ecap, np.int64)
    sb = np.empty(16 * ecap, np.int64)
    ssh = np.empty((16 * ecap, 3))
    nsp = np.int64(0)
    sigma = _ESC_SIDE * skin
    u1o = 0.0
    w_side = 0.0
    escaped = np.int64(0)  # particles escaped, all builds together
    team_steps = np.int64(0)  # steps run by the team
    wave_steps = np.int64(0)  # steps run as wavefront sweeps
    e = _force_on(serial, g.xd, pot, rows, nbr, bp, hs, fbuf, f)
    dt = params[P_DT0]
    inv_m = 1.0 / params[P_MASS]
    alpha = params[P_ALPHA0]
    npos = np.int64(0)
    # pending mixing of the classic variant: v <- 0 (zero) or a v + b f
    mix_a = 1.0
    mix_b = 0.0
    zero = np.bool_(True)  # (a value, not a literal: see last_list)
    done = np.int64(0)  # steps of earlier calls (continued minimisation)
    if state[S_DT] > 0.0:
        dt, alpha, npos, mix_a, mix_b, zero = _fire_scalars(state)
        done = np.int64(state[S_STEPS])
    rebuilds = np.int64(1)
    lim = inner if two else skin
    lim2 = lim * lim  # against (u_1 + u_2)^2 of the update pass
    ftol2 = ftol * ftol
    step = np.int64(0)
    reason = REASON_MAX_STEPS
    refilter = False
    # (no kick: np.bool_(False), not the literal False, so that the dot pass compiles once)
    p, ff, vv, fmax2 = _dots_on(serial, g.v, f, fbuf, 0.0, inv_m, np.bool_(False), o.gsrc,
                                o.reach)
    pending = False  # a step whose update the team made (disp2 its displacement bound)
    disp2 = 0.0
    while True:
        if pending:
            pending = False
        else:
            stop = _stop(e, ff, fmax2, step, max_steps, etol, ftol2)
            if stop == STOP_NOT_FINITE:
                _put_back(g, outs)
                return (step, 0, e, np.sqrt(fmax2), rebuilds, filters, 1, escaped + ne,
                        team_steps, wave_steps)
            if stop != 0:
                reason = stop
                break
            dt, alpha, npos, a, b, halfback, mode = _next_update(
                variant, p, ff, vv, dt, alpha, npos, step + done, mix_a, mix_b, zero, params)
            disp2 = _update_on(serial, g.xd, g.v, f, ref, Kick(dt, inv_m, a, b, halfback, mode),
                               o.gsrc, o.gshift)
        side_due = False
        reset = False
        us = 0.0
        if ne > 0:
            # the side list of the escaped particles (module escape): exact while
            # u_E1 + max(u_S + w, u_E2) <= sigma, u_S <= sqrt(disp2)
            ue1, ue2 = escaped_moves(g.xd, elist, ne, xs)
            us = np.sqrt(disp2)
            side_due = ue1 + max(us + w_side, ue2) > sigma
        if disp2 > lim2 or side_due:
            full, refilter, side, outer, on, lim, ne, u1o, w_side = _list_choice(
                step, disp2, us, lim2, lim, on, last_list, g.xd, n, o.gsrc, ref, ref_o, mask,
                elist, ne, u1o, w_side, sigma, cf)
            if outer:
                rows = o.rows
                nbr = o.nbr
                ranges = pair_ranges(o.start, o.bounds)
            if full:
                status, g, o, on, lim, rows_i, nbr_i, f, fbuf, mask = _rebuild(
                    step, g, o, n, on, last_list, rows_i, nbr_i, f, fbuf, mask, ne, ref, ref_o,
                    cf)
                if status != 0:
                    _put_back(g, outs)
                    return (step, 0, e, np.sqrt(fmax2), rebuilds, filters, status, escaped + ne,
                            team_steps, wave_steps)
                escaped += ne
                ne = np.int64(0)
                nsp = np.int64(0)
                side = False
                rebuilds += 1
                rows = o.rows
                nbr = o.nbr
                ranges = pair_ranges(o.start, o.bounds)
                pot = Pot(g.species, kmat, kamat, rcmat, shift, ns, tab, ku)
                refilter = on
                last_list = step
            if refilter:
                rows = rows_i
                nbr = nbr_i
                filters += 1
                ref[:, :] = g.xd[:n, :3]
                nan_rows(ref, elist, ne)
                last_list = step
            if side:
                nsp, sa, sb, ssh = _side_list(g.xd, o, mask, elist, ne, xs, sigma, sa, sb, ssh,
                                              cf)
            lim2 = lim * lim
            reset = full or refilter  # the displacements count from here
            if not refilter:  # (a filtering's pairs get their blocks after it, below)
                bp, hs = _list_blocks(rows, ranges, o.bounds, o.need, o.heads)
        if refilter:
            # the filtering and this step's forces in one pass over the outer list (without
            # the escaped particles' pairs, the side list's)
            e = _filter_force_on(serial, g.xd, pot, o.rows, o.nbr, pair_ranges(o.start, o.bounds),
                                 o.hs, fbuf, f, factor, inner, rows_i, nbr_i, ranges,
                                 mask if ne > 0 else nomask)
            refilter = False
            bp, hs = _list_blocks(rows, ranges, o.bounds, o.need, o.heads)
        else:
            e = _force_on(serial, g.xd, pot, rows, nbr, bp, hs, fbuf, f)
        if nsp > 0:
            e += side_forces(g.xd, f, sa, sb, ssh, nsp, g.species, ns, tab, ku)
        p, ff, vv, fmax2 = _dots_on(serial, g.v, f, fbuf, dt, inv_m, variant == 0, o.gsrc,
                                    o.reach)
        dt, alpha, npos, mix_a, mix_b, zero = _after_step(variant, p, ff, vv, dt, alpha, npos,
                                                          mix_a, mix_b, zero, params)
        step += 1
        if team > 1 or (serial and wave_mode > 0):
            # the plain steps that follow, up to the next list event or stop, in one
            # parallel region (module team): no region to enter per pass; on one thread, the
            # same steps on this thread (as wavefront sweeps, module wavefront)
            fs = np.zeros(T_SIZE)
            _put_team_state(fs, dt, alpha, npos, mix_a, mix_b, zero, e, p, ff, vv, fmax2, step)
            fs[T_DISP2] = 0.0 if reset else disp2
            # (a team of one on one thread: no join, no barrier; the region's entry, ~2 us,
            # comes once per list event)
            _team_steps(max(team, 1), g.xd, g.v, f, fbuf, ref, pot, Lst(rows, nbr, bp, hs), o,
                        Side(elist, ne, xs, w_side, sigma, sa, sb, ssh, nsp),
                        Run(params, variant, lim2, ftol2, etol, max_steps, done, wave_mode), fs)
            if fs[T_FAIL] != 0.0:
                team = 0  # the threads did not run at once: the ordinary regions from now
            else:
                dt, alpha, npos, mix_a, mix_b, zero = _fire_scalars(fs)
                e, p, ff, vv, fmax2 = fs[T_E], fs[T_P], fs[T_FF], fs[T_VV], fs[T_FMAX2]
                if team > 1:
                    team_steps += np.int64(fs[T_STEP]) - step
                wave_steps += np.int64(fs[T_WAVES])
                step = np.int64(fs[T_STEP])
                pending = fs[T_PENDING] != 0.0
                disp2 = fs[T_DISP2]
    _put_back(g, outs)
    pos_out, images_out, _ = outs
    wrap_positions(pos_out, images_out, h)
    _put_fire_scalars(state, dt, alpha, npos, mix_a, mix_b, zero)
    state[S_STEPS] = done + step
    return (step, reason, e, np.sqrt(fmax2), rebuilds, filters, 0, escaped + ne, team_steps,
            wave_steps)
