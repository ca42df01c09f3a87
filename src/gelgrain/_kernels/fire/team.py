"""FIRE's thread team: the plain steps between list events (no rebuild, filtering or
side-list build) in one parallel region whose members meet at spin barriers (module
:mod:`gelgrain._kernels.sync`) instead of entering a region per pass; on one thread, a team
of one runs them as wavefront sweeps (module :mod:`gelgrain._kernels.wavefront`).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..._config import NJIT, NJIT_PAR
from ..cells import pair_bound2
from ..escape import escaped_moves, side_forces
from ..pair import _serial_sum, force_chunk
from ..sync import SYNC_SIZE, barrier, team_join
from .passes import (
    _dots_first_buffer,
    _dots_pass,
    _dots_sums,
    _ghost_span,
    _pass_chunks,
    _unforce,
    _update_pass,
    _wave_chunk,
    _wave_update,
)
from .records import Folds, Kick, Moves, Parts
from .rules import P_MASS, _after_step, _fire_scalars, _next_update, _put_fire_scalars, _stop

# the state array of _team_steps: FIRE's scalars in and out (the first six as in ``state``,
# S_DT..S_ZERO), then its exit
(T_DT, T_ALPHA, T_NPOS, T_MIXA, T_MIXB, T_ZERO, T_E, T_P, T_FF, T_VV, T_FMAX2, T_STEP,
 T_DISP2, T_PENDING, T_FAIL, T_WAVES) = range(16)
T_SIZE = 16

# spins a member of _team_steps waits for the others to start before it gives up (tens of
# ms: waking OpenMP's threads takes microseconds)
_JOIN_SPINS = 1 << 21
# a plain step runs as one wavefront sweep (update and forces, passes._wave_chunk) unless the
# displacement bound, its last growth extrapolated _WAVE_AHEAD steps, would pass the list's
# (or the side list's): then the update pass runs alone and the bound is checked before any
# force. A sweep that passes the bound is thrown away (its forces zeroed), and the driver goes
# on from its update, as after the update pass
_WAVE_AHEAD = 2.0


@njit(**NJIT)
def _put_team_state(fs, dt, alpha, npos, mix_a, mix_b, zero, e, p, ff, vv, fmax2, step):
    """The team's array ``fs``: FIRE's scalars, the last step's energy and sums, the step."""
    _put_fire_scalars(fs, dt, alpha, npos, mix_a, mix_b, zero)
    fs[T_E] = e
    fs[T_P] = p
    fs[T_FF] = ff
    fs[T_VV] = vv
    fs[T_FMAX2] = fmax2
    fs[T_STEP] = step


@njit(**NJIT)
def _sync(sync, team, gen):
    """:func:`gelgrain._kernels.sync.barrier` of a team (nothing for a team of one)."""
    if team > 1:
        return barrier(sync, team, gen)
    return gen + 1


@njit(**NJIT)
def _team_member(t, team, sync, mv, fo, pot, ls, o, side, run, parts, fs):
    """Member ``t`` of :func:`_team_steps` (or the only one, ``team`` = 1, on one thread):
    FIRE's plain steps, its pass chunks and force chunks (contiguous blocks of each, one
    block per member; the dots pass's blocks ``parts.dsplit`` of equal cost,
    :func:`_dots_split`), a barrier after each pass. Every member takes the same decisions
    from the same chunk sums, in the driver's order (so the steps are bitwise those of the
    ordinary regions). The member of force chunk 0 adds the side list's forces once every
    chunk has added into ``f`` (after a barrier), as the driver does after the whole force
    pass (its energy in ``ech[nfc]``). The records: ``mv`` the update's arrays, ``fo`` the
    dot pass's, ``pot`` the pair interaction, ``ls`` the list in use, ``o`` the outer list's
    layout, ``side`` the escaped particles, ``run`` the settings, ``parts`` the chunk sums
    (module records).

    ``run.wave_mode`` 1 (one member) or 2 (any team): the steps whose displacement bound is
    not expected to pass the list's run as wavefront sweeps (passes._wave_chunk; the prefixes
    ``o.ext`` of the member's chunks first, then a barrier; ``wavefront`` module); 3: every
    step (tests); 0, or 1 in a team of 2+: none. ``fs[T_DISP2]`` in: the driver's last
    displacement bound (0 after a list event)."""
    if team > 1 and not team_join(sync, team, _JOIN_SPINS):
        if t == 0:
            fs[T_FAIL] = 1.0
        return
    dt, alpha, npos, mix_a, mix_b, zero = _fire_scalars(fs)
    e = fs[T_E]
    p = fs[T_P]
    fsq = fs[T_FF]
    vv = fs[T_VV]
    fmax2 = fs[T_FMAX2]
    step = np.int64(fs[T_STEP])
    params = run.params
    inv_m = 1.0 / params[P_MASS]
    ech = parts.ech
    nch = parts.upart.shape[0]
    nfc = ech.shape[0] - 1
    n = mv.ref.shape[0] // 3
    ng = mv.gsrc.shape[0]
    c0 = t * nch // team
    c1 = (t + 1) * nch // team
    k0 = t * nfc // team
    k1 = (t + 1) * nfc // team
    gen = np.int64(0)  # (int64 values, not literals: see driver._fire_core)
    pending = False
    disp2 = fs[T_DISP2]
    lim = np.sqrt(run.lim2)
    # the bound's last two values (and the side list's), for the wavefront's forecast
    s0 = np.sqrt(disp2)
    s1 = s0
    q0 = 0.0
    q1 = 0.0
    waves = np.int64(0)
    while _stop(e, fsq, fmax2, step, run.max_steps, run.etol, run.ftol2) == 0:
        dt, alpha, npos, a, b, halfback, mode = _next_update(
            run.variant, p, fsq, vv, dt, alpha, npos, step + run.done, mix_a, mix_b, zero,
            params)
        k = Kick(dt, inv_m, a, b, halfback, mode)
        wave = run.wave_mode == 3 or (
            (run.wave_mode == 2 or (run.wave_mode == 1 and team == 1))
            and s1 + _WAVE_AHEAD * max(s1 - s0, 0.0) <= lim
            and (side.ne == 0 or q1 + _WAVE_AHEAD * max(q1 - q0, 0.0) <= side.sigma))
        if wave:
            best = 0.0
            second = 0.0
            for c in range(k0, k1):
                best, second = _wave_update(mv, k, o.bounds[c], o.ext[c], best, second)
            gen = _sync(sync, team, gen)
            for c in range(k0, k1):
                ech[c], best, second = _wave_chunk(c, mv, k, pot, ls, o, fo.fbuf, fo.f3, best,
                                                   second)
            parts.wpart[t, 0] = best
            parts.wpart[t, 1] = second
            gen = _sync(sync, team, gen)
            disp2 = pair_bound2(parts.wpart)
        else:
            for c in range(c0, c1):
                _update_pass(c, nch, mv, k, parts.upart)
            gen = _sync(sync, team, gen)
            disp2 = pair_bound2(parts.upart)
        side_due = False
        qs = 0.0
        if side.ne > 0:
            ue1, ue2 = escaped_moves(mv.xd, side.elist, side.ne, side.xs)
            qs = ue1 + max(np.sqrt(disp2) + side.w_side, ue2)
            side_due = qs > side.sigma
        s0 = s1
        s1 = np.sqrt(disp2)
        q0 = q1
        q1 = qs
        if disp2 > run.lim2 or side_due:
            if wave:
                _unforce(t, team, fo.f3, fo.fbuf, o.reach, n, ng, o.bounds, k0, k1)
            pending = True  # the driver goes on with this step's list event
            break
        if wave:
            waves += 1
        else:
            for c in range(k0, k1):
                ech[c] = force_chunk(c, mv.xd, pot.species, pot.ns, pot.tab, ls.rows, ls.nbr,
                                     ls.bp, ls.hs, fo.fbuf, fo.f3, pot.ku)
            gen = _sync(sync, team, gen)
        if side.nsp > 0:  # once every chunk has added into f
            if k0 == 0 and k1 > 0:  # the member of force chunk 0
                ech[nfc] = side_forces(mv.xd, fo.f3, side.sa, side.sb, side.ssh, side.nsp,
                                       pot.species, pot.ns, pot.tab, pot.ku)
            gen = _sync(sync, team, gen)
        for c in range(parts.dsplit[t], parts.dsplit[t + 1]):
            _dots_pass(c, nch, fo, 0.5 * dt * inv_m, run.variant == 0, parts.dpart)
        gen = _sync(sync, team, gen)
        e = _serial_sum(ech[:nfc])
        if side.nsp > 0:
            e += ech[nfc]
        p, fsq, vv, fmax2 = _dots_sums(parts.dpart)
        dt, alpha, npos, mix_a, mix_b, zero = _after_step(run.variant, p, fsq, vv, dt, alpha,
                                                          npos, mix_a, mix_b, zero, params)
        step += 1
    if t == 0:
        _put_team_state(fs, dt, alpha, npos, mix_a, mix_b, zero, e, p, fsq, vv, fmax2, step)
        fs[T_DISP2] = disp2
        fs[T_PENDING] = 1.0 if pending else 0.0
        fs[T_WAVES] = waves


@njit(**NJIT)
def _dots_split(n, nch, team, gsrc, reach):
    """(team + 1,) first pass chunk of each member in the dots pass of a team (the last entry
    ``nch``): contiguous blocks of equal cost, a pass chunk's cost being its rows, plus twice
    its rows in the force buffers' reach (merged into f) and twice its ghosts (folded into
    their sources). Which member runs a chunk does not change the results. Measured on 2
    threads, N = 32768: the member whose chunks hold the merge (the rows after the force
    chunks' boundary) took 143 thousand cycles a step against the other's 115 with an even
    split in rows."""
    cost = np.empty(nch)
    for c in range(nch):
        lo = c * n // nch
        hi = (c + 1) * n // nch
        w = np.float64(hi - lo)
        for b in range(1, reach.shape[0]):
            w += 2.0 * max(0, min(hi, reach[b, 1]) - max(lo, reach[b, 0]))
        glo, ghi = _ghost_span(gsrc, lo, hi)
        cost[c] = w + 2.0 * (ghi - glo)
    cum = np.zeros(nch + 1)
    for c in range(nch):
        cum[c + 1] = cum[c] + cost[c]
    split = np.empty(team + 1, np.int64)
    split[0] = 0
    split[team] = nch
    for t in range(1, team):
        # the chunk boundary nearest an equal share, leaving each member a chunk if there
        # are enough
        lo = min(split[t - 1] + 1, nch) if nch >= team else split[t - 1]
        hi = max(nch - (team - t), lo) if nch >= team else nch
        goal = cum[nch] * t / team
        best = lo
        for c in range(lo, hi + 1):
            if abs(cum[c] - goal) < abs(cum[best] - goal):
                best = c
        split[t] = best
    return split



@njit(**NJIT)
def _team_arrays(n, nfc, team, gsrc, reach):
    """The members' shared arrays of :func:`_team_member`: the chunk sums (the fields of
    :class:`~.records.Parts`) and the barrier's counters."""
    upart = np.zeros((_pass_chunks(n), 2))
    dpart = np.zeros((upart.shape[0], 4))
    ech = np.zeros(nfc + 1)
    wpart = np.zeros((team, 2))
    dsplit = _dots_split(n, upart.shape[0], team, gsrc, reach)
    return upart, dpart, ech, wpart, dsplit, np.zeros(SYNC_SIZE, np.int64)


@njit(**NJIT_PAR)
def _team_steps(team, xd, v, f, fbuf, ref, pot, ls, o, side, run, fs):
    """FIRE's plain steps (no list event: no rebuild, filtering or side-list build) in one
    parallel region of ``team`` members on as many threads, which meet at a spin barrier
    between the passes (module sync) instead of ending the region: on 2 threads a region
    costs about 2.2 us to enter and leave, a barrier 0.1 us, and a FIRE step had three
    regions. Runs until a stop rule holds (the driver then finds it too) or an update moves
    the particles past the list's bound (``fs[T_PENDING]``: the driver goes on from that
    update). ``fs`` (T_SIZE,): FIRE's scalars in and out (T_* indices). ``fs[T_FAIL]`` = 1: the
    members did not all run at once (a threading layer that runs a region's iterations in
    turn), nothing was done. The records as in :func:`_team_member`."""
    n = v.shape[0]
    # (the records built here, as in passes._update)
    mv = Moves(xd, xd.reshape(xd.shape[0] * 4), v.reshape(n * 3), f.reshape(f.shape[0] * 3),
               ref.reshape(n * 3), o.gsrc, o.gshift)
    fb = fbuf.reshape(fbuf.shape[0], fbuf.shape[1] * 3)
    ga, alo, ahi = _dots_first_buffer(fb, o.reach, n)
    fo = Folds(v.reshape(n * 3), f.reshape(f.shape[0] * 3), f, fb, fbuf, ga, alo, ahi, o.gsrc,
               o.reach)
    upart, dpart, ech, wpart, dsplit, sync = _team_arrays(n, ls.bp.shape[0], team, o.gsrc,
                                                          o.reach)
    parts = Parts(upart, dpart, ech, wpart, dsplit)
    for t in prange(team):
        # (np.int64: the region's index is unsigned, the typing's signed, and each would
        # compile the member and its callees once)
        _team_member(np.int64(t), team, sync, mv, fo, pot, ls, o, side, run, parts, fs)
