"""FIRE's per-step passes: the update (velocity Verlet, FIRE 2.0's Euler or overdamped, with
the ghost update), the dot pass (the FIRE sums, the force buffers' merge and the ghost fold)
and the wavefront sweep's pieces (the update of a block's particles just before its pairs'
forces, module :mod:`gelgrain._kernels.wavefront`), with the driver's choice of the serial
twins on one thread.

A pass runs over a fixed number of chunks of particles (:func:`_pass_chunks`), whose sums are
added in order: results do not depend on the thread count.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ..._config import NJIT, NJIT_NP, U1, U2, U3, U4, parallel_and_serial
from ..cells import pair_bound2, top_two
from ..pair import (
    force_range,
    forces_filter_acc,
    forces_filter_acc_serial,
    forces_ranges_acc,
    forces_ranges_acc_serial,
    ghost_positions,
)
from ..prefetch import GHOST_AHEAD, ROW_AHEAD, prefetch_write
from .records import Folds, Kick, Moves
from .rules import MODE_OVERDAMPED, MODE_VERLET

_NCHUNK = 64
_CHUNK_MIN = 1024  # particles per chunk of the passes, at least (small N: few chunks)
# particles a wavefront sweep updates at once, at least (fewer, longer update calls; ~100 KB)
_WAVE_ROWS = 1024


@njit(**NJIT)
def _pass_chunks(n):
    """Number of chunks of FIRE's passes over n particles: fixed by n, not by the thread count
    (the chunk sums are added in order, so results do not depend on it), at most 64 and with
    at least ~1000 particles each (a chunk costs about 0.1 us; at N = 4096 64 chunks of 64
    particles took ~10% of the pass)."""
    return max(1, min(_NCHUNK, n // _CHUNK_MIN))


@njit(**NJIT_NP)
def _get3(a, q):
    """The three components a[q], a[q + 1], a[q + 2] of a flat array."""
    return a[q], a[q + U1], a[q + U2]


@njit(**NJIT_NP)
def _set3(a, q, a0, a1, a2):
    """Store three components at a[q], a[q + 1], a[q + 2] of a flat array."""
    a[q] = a0
    a[q + U1] = a1
    a[q + U2] = a2


@njit(**NJIT_NP)
def _moved(x, f, ref, p, q, x0, x1, x2, best, second):
    """Store the new position (x0, x1, x2) of the particle at ``x[p]``, zero its force at
    ``f[q]`` and fold its squared displacement from ``ref[q]`` into the two largest."""
    _set3(x, p, x0, x1, x2)
    _set3(f, q, 0.0, 0.0, 0.0)
    r0, r1, r2 = _get3(ref, q)
    e0 = x0 - r0
    e1 = x1 - r1
    e2 = x2 - r2
    return top_two(e0 * e0 + e1 * e1 + e2 * e2, best, second)


@njit(**NJIT_NP)
def _update_verlet(x, v, f, ref, lo, hi, dt, inv_m, a, b):
    """Mode 0 of :func:`_update_chunk`: v <- a v + b f; x += dt v + dt^2/2 f/m;
    v += dt/2 f/m."""
    best = 0.0
    second = 0.0
    h2 = 0.5 * dt * dt * inv_m
    hk = 0.5 * dt * inv_m
    for i in range(np.uint64(lo), np.uint64(hi)):
        p = U4 * i
        q = U3 * i
        prefetch_write(x, p + U4 * ROW_AHEAD)
        f0, f1, f2 = _get3(f, q)
        w0, w1, w2 = _get3(v, q)
        v0 = a * w0 + b * f0
        v1 = a * w1 + b * f1
        v2 = a * w2 + b * f2
        _set3(v, q, v0 + hk * f0, v1 + hk * f1, v2 + hk * f2)
        best, second = _moved(x, f, ref, p, q, x[p] + dt * v0 + h2 * f0,
                              x[p + U1] + dt * v1 + h2 * f1, x[p + U2] + dt * v2 + h2 * f2,
                              best, second)
    return best, second


@njit(**NJIT_NP)
def _update_euler(x, v, f, ref, lo, hi, dt, inv_m, a, b, halfback):
    """Mode 1 of :func:`_update_chunk`: if ``halfback``: x -= dt/2 v, v <- 0; then
    v += dt f/m; v <- a v + b f; x += dt v."""
    best = 0.0
    second = 0.0
    dk = dt * inv_m
    back = 0.5 * dt if halfback else 0.0
    keep = 0.0 if halfback else 1.0
    for i in range(np.uint64(lo), np.uint64(hi)):
        p = U4 * i
        q = U3 * i
        prefetch_write(x, p + U4 * ROW_AHEAD)
        f0, f1, f2 = _get3(f, q)
        w0, w1, w2 = _get3(v, q)
        v0 = a * (keep * w0 + dk * f0) + b * f0
        v1 = a * (keep * w1 + dk * f1) + b * f1
        v2 = a * (keep * w2 + dk * f2) + b * f2
        _set3(v, q, v0, v1, v2)
        best, second = _moved(x, f, ref, p, q, (x[p] - back * w0) + dt * v0,
                              (x[p + U1] - back * w1) + dt * v1,
                              (x[p + U2] - back * w2) + dt * v2, best, second)
    return best, second


@njit(**NJIT_NP)
def _update_overdamped(x, v, f, ref, lo, hi, dt, inv_m):
    """Mode 2 of :func:`_update_chunk`: x += dt/m (f + v), ``v`` the external forces."""
    best = 0.0
    second = 0.0
    dk = dt * inv_m
    for i in range(np.uint64(lo), np.uint64(hi)):
        p = U4 * i
        q = U3 * i
        prefetch_write(x, p + U4 * ROW_AHEAD)
        best, second = _moved(x, f, ref, p, q, x[p] + dk * (f[q] + v[q]),
                              x[p + U1] + dk * (f[q + U1] + v[q + U1]),
                              x[p + U2] + dk * (f[q + U2] + v[q + U2]), best, second)
    return best, second


@njit(**NJIT_NP)
def _update_chunk(mv, lo, hi, k):
    """Rows lo..hi of :func:`_update` (``mv`` a :class:`~.records.Moves` of flat arrays, ``x``
    4 per particle, the others 3; ``k`` the :class:`~.records.Kick`): one loop per mode, its
    components written out (17% faster than a loop over the three components with the mode
    tested inside, N = 32768, 1 thread)."""
    if k.mode == MODE_VERLET:
        return _update_verlet(mv.x, mv.v, mv.f, mv.ref, lo, hi, k.dt, k.inv_m, k.a, k.b)
    if k.mode == MODE_OVERDAMPED:
        return _update_overdamped(mv.x, mv.v, mv.f, mv.ref, lo, hi, k.dt, k.inv_m)
    return _update_euler(mv.x, mv.v, mv.f, mv.ref, lo, hi, k.dt, k.inv_m, k.a, k.b,
                         k.halfback)


@njit(**NJIT)
def _ghost_span(gsrc, lo, hi):
    """The ghosts of particles lo..hi: a range of ghost numbers (ghosts are sorted by
    source, :func:`gelgrain._kernels.cells.ghost_rows`)."""
    return np.searchsorted(gsrc, lo), np.searchsorted(gsrc, hi)


@njit(**NJIT)
def _update_pass(c, nch, mv, k, part):
    """Pass chunk ``c`` of ``nch`` of :func:`_update` (``mv``: :class:`~.records.Moves`,
    ``k``: :class:`~.records.Kick`); its two largest squared displacements go to
    ``part[c]``."""
    n = mv.ref.shape[0] // 3
    lo = c * n // nch
    hi = (c + 1) * n // nch
    b1, b2 = _update_chunk(mv, lo, hi, k)
    glo, ghi = _ghost_span(mv.gsrc, lo, hi)
    ghost_positions(mv.xd, n, mv.gsrc, mv.gshift, glo, ghi)
    part[c, 0] = b1
    part[c, 1] = b2


def _update(xd, v, f, ref, dt, inv_m, a, b, halfback, mode, gsrc, gshift):
    """One fused pass over the N real particles (N = rows of ``v``); returns (u_1 + u_2)^2,
    u_1 and u_2 the two largest displacements from ``ref`` (N, 3) (see
    :func:`gelgrain._kernels.cells.pair_bound2`; rebuild when it exceeds skin^2).

    The forces ``f`` are zeroed once used, ready for
    :func:`gelgrain._kernels.pair.forces_ranges_acc` (no separate zeroing pass), and each
    chunk of particles moves its ghosts (``gsrc``, ``gshift``: the ghost rows of ``xd``,
    :func:`gelgrain._kernels.pair.update_ghosts`) while the particles are in cache.

    mode 0 (velocity Verlet, classic FIRE): v <- a v + b f (the mixing decided at the end of
    the previous step; a = b = 0 zeroes v); x += dt v + dt^2/2 f/m; v += dt/2 f/m.
    mode 1 (semi-implicit Euler, FIRE 2.0): if ``halfback``: x -= dt/2 v, v <- 0; then
    v += dt f/m; v <- a v + b f; x += dt v.
    mode 2 (overdamped Euler): x += dt/m (f + v), ``v`` the external forces (not changed),
    ``inv_m`` = 1 / gamma.
    """
    n = v.shape[0]
    # (the records a parallel loop reads are built here: numba's parfors find a named
    # tuple's class only from its constructor's call in the same function)
    mv = Moves(xd, xd.reshape(xd.shape[0] * 4), v.reshape(n * 3), f.reshape(f.shape[0] * 3),
               ref.reshape(n * 3), gsrc, gshift)
    k = Kick(dt, inv_m, a, b, halfback, mode)
    nch = _pass_chunks(n)
    part = np.zeros((nch, 2))
    for c in prange(nch):
        _update_pass(np.int64(c), nch, mv, k, part)  # (np.int64: see team._team_steps)
    return pair_bound2(part)


_update, _update_serial = parallel_and_serial(_update)


@njit(**NJIT_NP)
def _dots_chunk(v, f, ga, lo, hi, alo, ahi, hk, kick):
    """Rows lo..hi of :func:`_half_kick_dots` on flat arrays (3 per particle): f <- f + ga,
    with ``ga`` (chunk 1's buffer, zeroed once read) read only in its reach ``alo..ahi``
    (elsewhere it is never written).

    Simple loops that LLVM vectorises: the components (sums), then the particles (max)."""
    p = 0.0
    ff = 0.0
    vv = 0.0
    fm = 0.0
    k0 = U3 * np.uint64(lo)
    k1 = U3 * np.uint64(hi)
    ks = U3 * np.uint64(min(max(alo, lo), hi))
    ke = U3 * np.uint64(min(max(ahi, alo, lo), hi))
    for k in range(ks, ke):
        fd = f[k] + ga[k]
        ga[k] = 0.0
        f[k] = fd
    if kick:
        for k in range(k0, k1):
            fd = f[k]
            vd = v[k] + hk * fd
            v[k] = vd
            p += fd * vd
            ff += fd * fd
            vv += vd * vd
    else:
        for k in range(k0, k1):
            fd = f[k]
            vd = v[k]
            p += fd * vd
            ff += fd * fd
            vv += vd * vd
    for i in range(np.uint64(lo), np.uint64(hi)):
        q = U3 * i
        fm = max(fm, f[q] * f[q] + f[q + 1] * f[q + 1] + f[q + 2] * f[q + 2])
    return p, ff, vv, fm


@njit(**NJIT_NP)
def _merge_buffers(f, fbuf, reach, lo, hi):
    """f[lo:hi] += fbuf[1, lo:hi], then fbuf[2], ..., fbuf[C - 2] (fixed order; each zeroed
    once read), buffer b (chunk b + 1's) read only in its reach ``reach[b + 1, 0:2]``
    (:func:`gelgrain._kernels.pair.chunk_reach`: elsewhere it is never written). Buffer 0 is
    :func:`_dots_chunk`'s. Flat arrays (3 per particle), particle rows lo..hi."""
    for b in range(1, fbuf.shape[0]):
        q0 = U3 * np.uint64(max(lo, reach[b + 1, 0]))
        q1 = U3 * np.uint64(max(min(hi, reach[b + 1, 1]), lo, reach[b + 1, 0]))
        for q in range(q0, q1):
            f[q] += fbuf[b, q]
            fbuf[b, q] = 0.0


@njit(**NJIT)
def _fold_chunk(f, fbuf, n, gsrc, lo, hi, reach):
    """Fold ghosts lo..hi into their sources: f[gsrc[g]] += f[n + g], then the chunk buffers
    b = 0, 1, ..., C - 2 over the ghosts in their reach ``reach[b + 1, 2:4]`` (fixed order;
    the rows read are zeroed)."""
    fw = f.reshape(f.shape[0] * 3)
    for g in range(lo, hi):
        q = n + g
        j = gsrc[g]
        prefetch_write(fw, U3 * np.uint64(q + GHOST_AHEAD))
        for d in range(3):
            f[j, d] += f[q, d]
            f[q, d] = 0.0
    for b in range(fbuf.shape[0]):
        for g in range(max(lo, reach[b + 1, 2]), min(hi, reach[b + 1, 3])):
            q = n + g
            j = gsrc[g]
            for d in range(3):
                f[j, d] += fbuf[b, q, d]
                fbuf[b, q, d] = 0.0


@njit(**NJIT)
def zero_reach(fbuf, reach, n):
    """Zero what FIRE's force chunks 1.. will write of their buffers fbuf[0], fbuf[1], ...
    (``reach`` of :func:`gelgrain._kernels.pair.chunk_reach`; the buffers are allocated
    empty and their other rows are never read)."""
    for b in range(fbuf.shape[0]):
        fbuf[b, reach[b + 1, 0]:reach[b + 1, 1]] = 0.0
        fbuf[b, n + reach[b + 1, 2]:n + reach[b + 1, 3]] = 0.0


@njit(**NJIT)
def _dots_first_buffer(fb, reach, n):
    """Chunk 1's flat buffer (:func:`_dots_chunk`'s ``ga``) and its reach of real rows."""
    if fb.shape[0] > 0:
        return fb[0], reach[1, 0], reach[1, 1]
    return np.empty(0), n, n


@njit(**NJIT)
def _dots_pass(c, nch, fo, hk, kick, part):
    """Pass chunk ``c`` of ``nch`` of :func:`_half_kick_dots` (``fo``: its
    :class:`~.records.Folds`; ``hk`` = dt / 2m); its F.v, |F|^2, |v|^2 and max |F_i|^2 go to
    ``part[c]``."""
    n = fo.v.shape[0] // 3
    lo = c * n // nch
    hi = (c + 1) * n // nch
    glo, ghi = _ghost_span(fo.gsrc, lo, hi)
    _fold_chunk(fo.f3, fo.fbuf, n, fo.gsrc, glo, ghi, fo.reach)
    if fo.fb.shape[0] > 1:
        _merge_buffers(fo.f, fo.fb, fo.reach, lo, hi)
    a0, a1, a2, a3 = _dots_chunk(fo.v, fo.f, fo.ga, lo, hi, fo.alo, fo.ahi, hk, kick)
    part[c, 0] = a0
    part[c, 1] = a1
    part[c, 2] = a2
    part[c, 3] = a3


@njit(**NJIT)
def _dots_sums(part):
    """The pass chunks' F.v, |F|^2, |v|^2 added in chunk order, and max |F_i|^2 (explicit
    serial sums: under parallel=True numba turns np.sum into a parallel reduction whose order
    depends on the thread count, and results would differ at rounding level)."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    for c in range(part.shape[0]):
        s0 += part[c, 0]
        s1 += part[c, 1]
        s2 += part[c, 2]
        s3 = max(s3, part[c, 3])
    return s0, s1, s2, s3


def _half_kick_dots(v, f, fbuf, dt, inv_m, kick, gsrc, reach):
    """For the N real particles (rows of ``v``): fold the ghosts' forces into their sources
    (``gsrc``, per chunk of sources, :func:`_fold_chunk`), then f += fbuf[1] + ... + fbuf[C -
    2] + fbuf[0] (the reduction of the buffers of force chunks 2, ..., C - 1 and 1, in a fixed
    order; they are zeroed once read and read only in their ``reach`` (C, 4) of
    :func:`gelgrain._kernels.pair.chunk_reach`, so the pass costs O(N) whatever the number of
    chunks C); optionally v += dt/2 f/m; then return
    (F.v, |F|^2, |v|^2, max_i |F_i|^2). The pass's chunks are fixed (not one per thread):
    results do not depend on the thread count."""
    n = v.shape[0]
    fb = fbuf.reshape(fbuf.shape[0], fbuf.shape[1] * 3)
    ga, alo, ahi = _dots_first_buffer(fb, reach, n)
    fo = Folds(v.reshape(n * 3), f.reshape(f.shape[0] * 3), f, fb, fbuf, ga, alo, ahi, gsrc,
               reach)  # (built here, as in _update)
    nch = _pass_chunks(n)
    part = np.zeros((nch, 4))
    for c in prange(nch):
        _dots_pass(np.int64(c), nch, fo, 0.5 * dt * inv_m, kick, part)
    return _dots_sums(part)


_half_kick_dots, _half_kick_dots_serial = parallel_and_serial(_half_kick_dots)


# The FIRE loop's passes through their serial twins when numba runs on one thread (a parallel
# region costs about 2 us to enter even then; see gelgrain._config.parallel_and_serial).
@njit(**NJIT)
def _update_on(serial, xd, v, f, ref, k, gsrc, gshift):
    if serial:
        return _update_serial(xd, v, f, ref, k.dt, k.inv_m, k.a, k.b, k.halfback, k.mode, gsrc,
                              gshift)
    return _update(xd, v, f, ref, k.dt, k.inv_m, k.a, k.b, k.halfback, k.mode, gsrc, gshift)


@njit(**NJIT)
def _dots_on(serial, v, f, fbuf, dt, inv_m, kick, gsrc, reach):
    if serial:
        return _half_kick_dots_serial(v, f, fbuf, dt, inv_m, kick, gsrc, reach)
    return _half_kick_dots(v, f, fbuf, dt, inv_m, kick, gsrc, reach)


@njit(**NJIT)
def _force_on(serial, xd, pot, rows, nbr, bp, hs, fbuf, f):
    """The forces over the list (rows, nbr) (``pot``: :class:`~.records.Pot`)."""
    if serial:
        return forces_ranges_acc_serial(xd, pot.species, pot.kmat, pot.kamat, pot.rcmat,
                                        pot.shift, rows, nbr, bp, hs, fbuf, f, pot.ku)
    return forces_ranges_acc(xd, pot.species, pot.kmat, pot.kamat, pot.rcmat, pot.shift, rows,
                             nbr, bp, hs, fbuf, f, pot.ku)


@njit(**NJIT)
def _filter_force_on(serial, xd, pot, rows, nbr, ranges, hs, fbuf, f, factor, delta, rows2,
                     nbr2, ranges2, mask):
    """The forces over the list (rows, nbr) and its pairs within factor (r_i + r_j) + delta
    filtered into (rows2, nbr2) in the same pass (pair.forces_filter_acc)."""
    if serial:
        return forces_filter_acc_serial(xd, pot.species, pot.kmat, pot.kamat, pot.rcmat,
                                        pot.shift, rows, nbr, ranges, hs, fbuf, f, pot.ku,
                                        factor, delta, rows2, nbr2, ranges2, mask)
    return forces_filter_acc(xd, pot.species, pot.kmat, pot.kamat, pot.rcmat, pot.shift, rows,
                             nbr, ranges, hs, fbuf, f, pot.ku, factor, delta, rows2, nbr2,
                             ranges2, mask)



@njit(**NJIT)
def _wave_update(mv, k, lo, hi, best, second):
    """The update of particles lo..hi (:func:`_update_chunk`) and of their ghosts, its two
    largest squared displacements folded into (best, second)."""
    if hi <= lo:
        return best, second
    n = mv.ref.shape[0] // 3
    b1, b2 = _update_chunk(mv, lo, hi, k)
    glo, ghi = _ghost_span(mv.gsrc, lo, hi)
    ghost_positions(mv.xd, n, mv.gsrc, mv.gshift, glo, ghi)
    best, second = top_two(b1, best, second)
    return top_two(b2, best, second)


@njit(**NJIT)
def _wave_chunk(c, mv, k, pot, ls, o, fbuf, f, best, second):
    """Force chunk ``c`` of a wavefront step (module :mod:`gelgrain._kernels.wavefront`; ``ls``
    the :class:`~.records.Lst` in use, ``o`` the :class:`~.records.Outer` with the blocks'
    needs): from the end ``o.ext[c]`` of its prefix (updated before), the update of its
    particles up to ``o.need[c, q]`` before the pairs of each block q (``ls.bp``), to its end
    ``o.bounds[c + 1]`` after the last; returns (energy, best, second), the energy summed by
    block as :func:`gelgrain._kernels.pair.force_chunk` sums it."""
    u = o.ext[c]
    e = 0.0
    none = np.empty(0, ls.rows.dtype)
    nomask = np.empty(0, np.uint8)
    for q in range(ls.bp.shape[1] - 1):
        nd = o.need[c, q]
        if nd > u:
            nd = min(max(nd, u + _WAVE_ROWS), o.bounds[c + 1])
            best, second = _wave_update(mv, k, u, nd, best, second)
            u = nd
        e += force_range(c, mv.xd, pot.species, pot.ns, pot.tab, ls.rows, ls.nbr, ls.bp[c, q],
                         ls.bp[c, q + 1], ls.hs[c], fbuf, f, pot.ku, none, nomask)
    best, second = _wave_update(mv, k, u, o.bounds[c + 1], best, second)
    return e, best, second


@njit(**NJIT)
def _unforce(t, team, f, fbuf, reach, n, ng, bnd, k0, k1):
    """Member ``t``'s share of zeroing what a thrown-away sweep wrote: the real rows of its
    chunks ``k0..k1``, its part of the ghost rows, its chunks' buffers in their reach."""
    f[bnd[k0]:bnd[k1], :] = 0.0
    f[n + t * ng // team:n + (t + 1) * ng // team, :] = 0.0
    for k in range(max(k0, 1), k1):
        fbuf[k - 1, reach[k, 0]:reach[k, 1]] = 0.0
        fbuf[k - 1, n + reach[k, 2]:n + reach[k, 3]] = 0.0

