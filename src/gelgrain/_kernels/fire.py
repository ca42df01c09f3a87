"""FIRE energy minimisation with the whole loop, neighbour-list rebuilds included, in numba.

Three variants share one kernel (its lists, passes and force code):

* ``variant = 0``: FIRE of Bitzek et al., PRL 97, 170201 (2006), velocity-Verlet MD steps
  (the form used by JAX MD ``fire_descent`` and LAMMPS ``fire/old``).
* ``variant = 1``: FIRE 2.0 of Guenole et al., Comput. Mater. Sci. 175, 109584 (2020):
  semi-implicit Euler, half step back on P <= 0, initial delay, minimum time step.
* ``variant = 2`` (``VARIANT_OVERDAMPED``): not a minimiser but overdamped dynamics,
  explicit Euler steps x += dt / gamma (F + F_ext) at a fixed dt, with gamma in the mass slot
  of ``params`` and the constant external forces F_ext in the velocity array (permuted with
  the particles, never changed); :func:`gelgrain._kernels.dynamics.overdamped_run`.

Stop reasons (returned as an int): 1 max |F_i| < ftol, 2 total energy < etol, 3 step cap.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

from .._config import NJIT, NJIT_NP, NJIT_PAR, U1, U2, U3, U4, parallel_and_serial
from .box import wrap_one, wrap_positions
from .cells import (
    _stable_order,
    build_list,
    build_sorted_half,
    cell_grid,
    cell_index,
    filter_pairs,
    ghost_rows,
    half_pairs_estimate,
    pair_bound2,
    pair_displacement_bound2,
    pair_rows,
    perpendicular_widths,
    shift_table,
    split_rows,
    top_two,
)
from .escape import escape_scan, escaped_moves, nan_rows, side_build, side_forces
from .pair import (
    _pair_table,
    _serial_sum,
    chunk_bounds,
    chunk_layout,
    force_chunk,
    force_range,
    forces_filter_acc,
    forces_filter_acc_serial,
    forces_ranges_acc,
    forces_ranges_acc_serial,
    ghost_positions,
    head_splits,
    pair_ranges,
    uniform_repulsion,
    update_ghosts,
)
from .prefetch import GHOST_AHEAD, ROW_AHEAD, prefetch_write
from .sync import SYNC_SIZE, barrier, team_join
from .wavefront import block_needs, block_pairs, n_blocks

REASON_FORCE = 1
REASON_ENERGY = 2
REASON_MAX_STEPS = 3

VARIANT_OVERDAMPED = 2

# indices into the params array
P_DT0, P_DTMAX, P_DTMIN, P_NMIN, P_FINC, P_FDEC, P_ALPHA0, P_FALPHA, P_MASS = range(9)
N_PARAMS = 9

# indices into the state array carried between calls
S_DT, S_ALPHA, S_NPOS, S_MIXA, S_MIXB, S_ZERO, S_STEPS = range(7)
N_STATE = 7

_NCHUNK = 64
# an inner list that lasted fewer steps than this is not filtered again until the next build
# (a filtering costs about 0.7 force evaluations and saves about 0.3 per step)
_FAST_STEPS = 4
_CHUNK_MIN = 1024  # particles per chunk of the passes, at least (small N: few chunks)
# escaped particles of the two-level list (module escape): escaped at a filtering when they
# moved more than _ESC_OUTER skin since the outer list's build or _ESC_INNER inner since the
# last filtering; side-list skin _ESC_SIDE skin; at most max(_ESC_MIN, N / _ESC_FRACTION)
_ESC_OUTER = 1.0 / 3.0
_ESC_INNER = 0.3
_ESC_SIDE = 1.0 / 3.0
_ESC_MIN = 8
_ESC_FRACTION = 512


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
def _update_chunk(x, v, f, ref, lo, hi, dt, inv_m, a, b, halfback, mode):
    """Rows lo..hi of :func:`_update` on flat arrays (``x`` 4 per particle, the others 3):
    one loop per mode, its components written out (17% faster than a loop over the three
    components with the mode tested inside, N = 32768, 1 thread)."""
    if mode == 0:
        return _update_verlet(x, v, f, ref, lo, hi, dt, inv_m, a, b)
    if mode == 2:
        return _update_overdamped(x, v, f, ref, lo, hi, dt, inv_m)
    return _update_euler(x, v, f, ref, lo, hi, dt, inv_m, a, b, halfback)


@njit(**NJIT)
def _ghost_span(gsrc, lo, hi):
    """The ghosts of particles lo..hi: a range of ghost numbers (ghosts are sorted by
    source, :func:`gelgrain._kernels.cells.ghost_rows`)."""
    return np.searchsorted(gsrc, lo), np.searchsorted(gsrc, hi)


@njit(**NJIT)
def _update_pass(c, nch, xd, x, vf, ff, rf, dt, inv_m, a, b, halfback, mode, gsrc, gshift,
                 part):
    """Pass chunk ``c`` of ``nch`` of :func:`_update` (``x``, ``vf``, ``ff``, ``rf``: flat
    views of ``xd`` and the velocities, forces and reference positions); its two largest
    squared displacements go to ``part[c]``."""
    n = rf.shape[0] // 3
    lo = c * n // nch
    hi = (c + 1) * n // nch
    b1, b2 = _update_chunk(x, vf, ff, rf, lo, hi, dt, inv_m, a, b, halfback, mode)
    glo, ghi = _ghost_span(gsrc, lo, hi)
    ghost_positions(xd, n, gsrc, gshift, glo, ghi)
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
    x = xd.reshape(xd.shape[0] * 4)
    vf = v.reshape(n * 3)
    ff = f.reshape(f.shape[0] * 3)
    rf = ref.reshape(n * 3)
    nch = _pass_chunks(n)
    part = np.zeros((nch, 2))
    for c in prange(nch):
        _update_pass(c, nch, xd, x, vf, ff, rf, dt, inv_m, a, b, halfback, mode, gsrc, gshift,
                     part)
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
def _dots_pass(c, nch, vf, ff, f, fb, fbuf, ga, alo, ahi, hk, kick, gsrc, reach, part):
    """Pass chunk ``c`` of ``nch`` of :func:`_half_kick_dots` (``vf``, ``ff``, ``fb``: flat
    views of the velocities, forces ``f`` and buffers ``fbuf``; ``hk`` = dt / 2m); its
    F.v, |F|^2, |v|^2 and max |F_i|^2 go to ``part[c]``."""
    n = vf.shape[0] // 3
    lo = c * n // nch
    hi = (c + 1) * n // nch
    glo, ghi = _ghost_span(gsrc, lo, hi)
    _fold_chunk(f, fbuf, n, gsrc, glo, ghi, reach)
    if fb.shape[0] > 1:
        _merge_buffers(ff, fb, reach, lo, hi)
    a0, a1, a2, a3 = _dots_chunk(vf, ff, ga, lo, hi, alo, ahi, hk, kick)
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
    vf = v.reshape(n * 3)
    ff = f.reshape(f.shape[0] * 3)
    fb = fbuf.reshape(fbuf.shape[0], fbuf.shape[1] * 3)
    ga, alo, ahi = _dots_first_buffer(fb, reach, n)
    nch = _pass_chunks(n)
    part = np.zeros((nch, 4))
    for c in prange(nch):
        _dots_pass(c, nch, vf, ff, f, fb, fbuf, ga, alo, ahi, 0.5 * dt * inv_m, kick, gsrc,
                   reach, part)
    return _dots_sums(part)


_half_kick_dots, _half_kick_dots_serial = parallel_and_serial(_half_kick_dots)


# The FIRE loop's passes through their serial twins when numba runs on one thread (a parallel
# region costs about 2 us to enter even then; see gelgrain._config.parallel_and_serial).
@njit(**NJIT)
def _update_on(serial, xd, v, f, ref, dt, inv_m, a, b, halfback, mode, gsrc, gshift):
    if serial:
        return _update_serial(xd, v, f, ref, dt, inv_m, a, b, halfback, mode, gsrc, gshift)
    return _update(xd, v, f, ref, dt, inv_m, a, b, halfback, mode, gsrc, gshift)


@njit(**NJIT)
def _dots_on(serial, v, f, fbuf, dt, inv_m, kick, gsrc, reach):
    if serial:
        return _half_kick_dots_serial(v, f, fbuf, dt, inv_m, kick, gsrc, reach)
    return _half_kick_dots(v, f, fbuf, dt, inv_m, kick, gsrc, reach)


@njit(**NJIT)
def _force_on(serial, xd, species, kmat, kamat, rcmat, shift, rows, nbr, bp, hs, fbuf, f, ku):
    if serial:
        return forces_ranges_acc_serial(xd, species, kmat, kamat, rcmat, shift, rows, nbr, bp,
                                        hs, fbuf, f, ku)
    return forces_ranges_acc(xd, species, kmat, kamat, rcmat, shift, rows, nbr, bp, hs, fbuf, f,
                             ku)


@njit(**NJIT)
def _filter_force_on(serial, xd, species, kmat, kamat, rcmat, shift, rows, nbr, ranges, hs,
                     fbuf, f, ku, factor, delta, rows2, nbr2, ranges2, mask):
    if serial:
        return forces_filter_acc_serial(xd, species, kmat, kamat, rcmat, shift, rows, nbr,
                                        ranges, hs, fbuf, f, ku, factor, delta, rows2, nbr2,
                                        ranges2, mask)
    return forces_filter_acc(xd, species, kmat, kamat, rcmat, shift, rows, nbr, ranges, hs,
                             fbuf, f, ku, factor, delta, rows2, nbr2, ranges2, mask)


@njit(**NJIT)
def _list_blocks(rows, ranges, bounds, need, heads):
    """(bp, hs) of the list the forces run over (its chunks' pair ranges ``ranges`` of
    ``rows``): the first pair of each row block (:func:`gelgrain._kernels.wavefront.
    block_pairs`, ``need`` of :func:`gelgrain._kernels.wavefront.block_needs`) and each
    chunk's first pair past its head ``heads`` (:func:`gelgrain._kernels.pair.head_splits`)."""
    return block_pairs(rows, ranges, bounds, need.shape[1]), head_splits(rows, ranges, heads)


@njit(**NJIT)
def _block_needs_if(waves, start, nbr, bounds, n, gsrc):
    """(need, ext) of :func:`gelgrain._kernels.wavefront.block_needs` when the run may make
    wavefront sweeps (``waves``; a serial pass over the list, 7.5 ms of a 2-thread rebuild
    at N = 884736, where the sweeps are off by default), else the same shapes filled with
    each chunk's end: a sweep would then update a chunk whole before its pairs, correct
    still, only without the overlap (the force passes use only the number of blocks)."""
    if waves:
        return block_needs(start, nbr, bounds, n, gsrc)
    nfc = bounds.shape[0] - 1
    need = np.empty((nfc, n_blocks(bounds)), np.int64)
    for c in range(nfc):
        need[c, :] = bounds[c + 1]
    return need, bounds[1:].copy()


@njit(**NJIT_PAR)
def _wrap_and_bin(xd, n, images, h, nc, counts):
    """Wrap rows 0..n of ``xd`` into the box in place (crossings added to ``images``) and
    return each particle's cell (x-major, :func:`gelgrain._kernels.cells.cell_index`),
    counting them into ``counts[c + 1]``: one parallel pass over the particles (each its own
    row; the cell from the fractional coordinates the wrap computes anyway), then the count.
    Serial, the wrap took 15 ms of a 190 ms rebuild at N = 884736 on 2 threads."""
    cell = np.empty(n, np.int64)
    n0, n1, n2 = nc[0], nc[1], nc[2]
    for i in prange(n):
        sx, sy, sz = wrap_one(xd, images, h, i)
        cell[i] = cell_index(sx, sy, sz, n0, n1, n2)
    for i in range(n):
        counts[cell[i] + 1] += 1
    return cell


@njit(**NJIT_PAR)
def _permute_rows(order, xd, images, species, extra, perm, xs, ss, im2, ex2, pm2):
    """Row q of (xs, im2, ss, ex2, pm2) <- row order[q] of (xd, images, species, extra,
    perm), in parallel (each q its own rows). Serial, this gather took 39 ms of a 190 ms
    rebuild at N = 884736 on 2 threads."""
    for q in prange(order.shape[0]):
        i = order[q]
        for a in range(4):
            xs[q, a] = xd[i, a]
        for a in range(3):
            im2[q, a] = images[i, a]
            ex2[q, a] = extra[i, a]
        ss[q] = species[i]
        pm2[q] = perm[i]


@njit(**NJIT)
def _resort_build(xd, n, images, species, extra, perm, h, nc, factor, skin, cap_hint):
    """:func:`resort_and_build`, and the cells of the build: ``cstart`` (cells + 1,), cell c
    holding places cstart[c] .. cstart[c + 1] (empty without the cell search)."""
    rmax = factor * 2.0 * np.max(xd[:n, 3]) + skin
    if rmax >= 0.5 * np.min(perpendicular_widths(h)):
        wrap_positions(xd[:n], images, h)
        e0 = np.empty(0, np.int64)
        i0 = np.empty(0, np.int32)
        return (xd[:n], images, species[:n], extra, perm, e0, i0, i0, e0, np.empty((0, 3)),
                2, e0)
    gcap = n // 2 + 1024
    xs = np.empty((n + gcap, 4))
    ss = np.empty(n + gcap, species.dtype)
    if nc[0] >= 3 and nc[1] >= 3 and nc[2] >= 3:
        counts = np.zeros(nc[0] * nc[1] * nc[2] + 1, np.int64)
        cell = _wrap_and_bin(xd, n, images, h, nc, counts)
        order = _stable_order(cell, counts)
        im2 = np.empty_like(images)
        ex2 = np.empty_like(extra)
        pm2 = np.empty_like(perm)
        _permute_rows(order, xd, images, species, extra, perm, xs, ss, im2, ex2, pm2)
        images = im2
        extra = ex2
        perm = pm2
        start, mid, nbr, code = build_sorted_half(xs[:n], h, nc, counts, factor, skin,
                                                  cap_hint)
        status = 0
    else:
        counts = np.empty(0, np.int64)
        wrap_positions(xd[:n], images, h)
        xs[:n] = xd[:n]
        ss[:n] = species[:n]
        start, nb0, cd0, status = build_list(xs[:n], 2.0 * xs[:n, 3], h, factor, skin, True)
        mid, nbr, code = split_rows(start, nb0, cd0)
    nbr, gsrc, gshift = ghost_rows(n, start, mid, nbr, code, shift_table(h))
    ng = gsrc.shape[0]
    if ng <= gcap:
        xg = xs[: n + ng]
        sg = ss[: n + ng]
    else:
        xg = np.empty((n + ng, 4))
        xg[:n] = xs[:n]
        sg = np.empty(n + ng, species.dtype)
        sg[:n] = ss[:n]
    update_ghosts(xg, n, gsrc, gshift)
    for g in range(ng):
        sg[n + g] = sg[gsrc[g]]
    return (xg, images, sg, extra, perm, start, pair_rows(start), nbr, gsrc, gshift, status,
            counts)


def resort_and_build(xd, n, images, species, extra, perm, h, nc, factor, skin, cap_hint):
    """Wrap, renumber the particles in cell order and build the ghost-row half list.

    ``xd`` (N [+ G], 4) positions and radii (only the N real rows are read; they are wrapped
    in place), ``images`` (N, 3) (crossings added in place), ``species`` (N [+ G],),
    ``extra`` (N, 3) (velocities, external forces...) and ``perm`` (N,) (original index of
    each place) are returned permuted together, ``xd`` and ``species`` with the G ghost rows
    appended (:func:`gelgrain._kernels.cells.ghost_rows`), and with ``(start, rows, nbr,
    gsrc, gshift, status)`` (``rows``: :func:`gelgrain._kernels.cells.pair_rows`). The list
    is :func:`gelgrain._kernels.cells.build_sorted_half` (boxes with fewer than 3 cells per
    direction: :func:`build_list` + :func:`split_rows`, no renumbering). status 2: the cutoff
    exceeds half a box width.

    Few new pages per rebuild: the wrap and the cell binning are one (parallel) pass, the
    permutation one (parallel) loop, and the sorted positions and species get room for the
    ghosts up front (pages never written cost nothing), so the ghost rows need no second
    copy.
    """
    # Python, not a cached kernel of its own, and numba's threading layer started first: a
    # cached serial kernel compiled against _resort_build loaded from the cache (a serial
    # kernel whose callees run parallel regions) fails when loaded as the first kernel of a
    # later process ("LLVM ERROR: Symbol not found: allocate_sched", or a segfault;
    # tests/test_numba_cache.py). _resort_build itself loads fine, and calling
    # numba.get_num_threads() first (which the FIRE and dynamics APIs do) avoids it too.
    numba.get_num_threads()
    return _resort_build(xd, n, images, species, extra, perm, h, nc, factor, skin,
                         cap_hint)[:11]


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
    cells when the two largest displacements since the build add up to more than ``skin``).
    With 0 < ``inner`` < ``skin`` [length] the force kernel runs over a second, shorter list:
    the pairs of the first closer than factor (r_i + r_j) + ``inner``, filtered from it again
    whenever the particles moved (u_1 + u_2) > inner since the last filtering, or less when
    the first list has less than ``inner`` of its skin left (rebuilt from the cells when
    under inner / 2 is left). An inner list that lasted fewer than ``_FAST_STEPS`` steps (fast
    motion: a filtering would not pay) hands over to the first list alone until the next
    build, and a build filters again only if the list it replaces lasted at least
    2 ``_FAST_STEPS`` steps. Both lists are exact: no pair within its cutoff is ever left out. At
    phi = 0.66 and skin 0.3 the inner list (inner = 0.05) has 31% fewer pairs. ``inner`` <= 0
    or >= ``skin``: one list. With the two lists (and at least 3 cells per box vector) the
    fastest movers escape at a filtering (:mod:`gelgrain._kernels.escape`): their pairs come
    from a side list, and the displacement bounds above are over the other particles, so the
    lists are no longer rebuilt for a few grains' sake.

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
    (:func:`gelgrain._config.team_threads`): the steps between list events run in one
    parallel region of that many threads (:func:`_team_steps`; the same results again); 0:
    a parallel region per pass. ``wave_mode`` (:func:`gelgrain._config.wave_mode`) 1: the
    plain steps on one thread run as wavefront sweeps (the update and the forces in one
    sweep, module :mod:`gelgrain._kernels.wavefront`) unless the step is expected to need a
    list event (the same results again); 2: those of the persistent region too; 3: every
    plain step, even before a list event (tests: the sweep is then thrown away); 0: never.

    ``variant`` 2 runs overdamped dynamics instead (module docstring): ``max_steps`` Euler
    steps of ``params[P_DT0]``, ``params[P_MASS]`` the drag gamma and ``vel`` the external
    forces (``ftol`` = 0 and ``etol`` = -inf: no other stop), ``state`` only written.
    """
    n = pos.shape[0]
    xd = np.empty((n, 4))
    xd[:, :3] = pos
    xd[:, 3] = 0.5 * diam
    perm = np.arange(n)
    out = _fire_core(xd, images.copy(), species.copy(), perm, kmat, kamat, rcmat, shift, h,
                     factor, skin, inner, ftol, etol, max_steps, params, variant, vel.copy(),
                     state, pos, images, vel, nchunk, serial, team, wave_mode)
    return out


@njit(**NJIT)
def _put_back(perm, xd, img, v, pos, images, vel):
    for q in range(perm.shape[0]):
        i = perm[q]
        for a in range(3):
            pos[i, a] = xd[q, a]
            images[i, a] = img[q, a]
            vel[i, a] = v[q, a]


@njit(**NJIT)
def _downhill(dt, alpha, npos, params):
    """Both variants on P > 0: one more step downhill; past N_min of them in a row, dt grows
    (up to dt_max) and alpha shrinks. Returns (dt, alpha, N_P>0)."""
    npos += 1
    if npos > params[P_NMIN]:
        dt = min(dt * params[P_FINC], params[P_DTMAX])
        alpha *= params[P_FALPHA]
    return dt, alpha, npos


@njit(**NJIT)
def _fire2_decide(p, ff, vv, dt, alpha, npos, steps, params):
    """FIRE 2.0's decision before a step (Guenole 2020, as in LAMMPS min_style fire), on
    P = F.v, |F|^2, |v|^2 of the last: returns the new (dt, alpha, N_P>0) and the update's
    mixing a, b and half step back. ``steps``: steps made before this one."""
    halfback = False
    if p > 0.0:
        dt, alpha, npos = _downhill(dt, alpha, npos, params)
        a = 1.0 - alpha
        b = alpha * np.sqrt(vv / ff) if ff > 0.0 else 0.0
    else:
        npos = 0
        if steps >= params[P_NMIN]:
            if dt * params[P_FDEC] >= params[P_DTMIN]:
                dt *= params[P_FDEC]
            alpha = params[P_ALPHA0]
        halfback = steps > 0
        a = 1.0
        b = 0.0
    return dt, alpha, npos, a, b, halfback


@njit(**NJIT)
def _fire_decide(p, ff, vv, dt, alpha, npos, params):
    """Classic FIRE's decision after a step (Bitzek 2006, JAX MD ordering): the mixing a, b
    of the next update, then adapt on P after mixing. Returns the new (dt, alpha, N_P>0,
    a, b, zero); ``zero``: the next update zeroes the velocities instead."""
    if ff > 0.0:
        mix_a = 1.0 - alpha
        mix_b = alpha * np.sqrt(vv / ff)
        pm = mix_a * p + alpha * np.sqrt(vv * ff)
    else:
        mix_a = 1.0
        mix_b = 0.0
        pm = p
    zero = False
    if pm > 0.0:
        dt, alpha, npos = _downhill(dt, alpha, npos, params)
    else:
        npos = 0
        dt *= params[P_FDEC]
        alpha = params[P_ALPHA0]
        zero = True
    return dt, alpha, npos, mix_a, mix_b, zero


# the state array of _team_steps: FIRE's scalars in and out (the first six as in ``state``,
# S_DT..S_ZERO), then its exit
(T_DT, T_ALPHA, T_NPOS, T_MIXA, T_MIXB, T_ZERO, T_E, T_P, T_FF, T_VV, T_FMAX2, T_STEP,
 T_DISP2, T_PENDING, T_FAIL, T_WAVES) = range(16)
T_SIZE = 16


@njit(**NJIT)
def _put_fire_scalars(a, dt, alpha, npos, mix_a, mix_b, zero):
    """Store FIRE's scalars at S_DT..S_ZERO of ``a`` (``state`` or the team's array)."""
    a[S_DT] = dt
    a[S_ALPHA] = alpha
    a[S_NPOS] = npos
    a[S_MIXA] = mix_a
    a[S_MIXB] = mix_b
    a[S_ZERO] = 1.0 if zero else 0.0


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
def _fire_scalars(a):
    """(dt, alpha, N_P>0, mix_a, mix_b, zero) from a FIRE state array (``state`` or the
    team's, which share indices S_DT..S_ZERO)."""
    return (a[S_DT], a[S_ALPHA], np.int64(a[S_NPOS]), a[S_MIXA], a[S_MIXB],
            a[S_ZERO] != 0.0)


# spins a member of _team_steps waits for the others to start before it gives up (tens of
# ms: waking OpenMP's threads takes microseconds)
_JOIN_SPINS = 1 << 21
# a plain step runs as one wavefront sweep (update and forces, _wave_chunk) unless the
# displacement bound, its last growth extrapolated _WAVE_AHEAD steps, would pass the list's
# (or the side list's): then the update pass runs alone and the bound is checked before any
# force. A sweep that passes the bound is thrown away (its forces zeroed), and the driver goes
# on from its update, as after the update pass
_WAVE_AHEAD = 2.0
# particles a wavefront sweep updates at once, at least (fewer, longer update calls; ~100 KB)
_WAVE_ROWS = 1024


@njit(**NJIT)
def _sync(sync, team, gen):
    """:func:`gelgrain._kernels.sync.barrier` of a team (nothing for a team of one)."""
    if team > 1:
        return barrier(sync, team, gen)
    return gen + 1


@njit(**NJIT)
def _wave_update(x, vf, ff, rf, xd, gsrc, gshift, lo, hi, dt, inv_m, a, b, halfback, mode,
                 best, second):
    """The update of particles lo..hi (:func:`_update_chunk`) and of their ghosts, its two
    largest squared displacements folded into (best, second)."""
    if hi <= lo:
        return best, second
    n = rf.shape[0] // 3
    b1, b2 = _update_chunk(x, vf, ff, rf, lo, hi, dt, inv_m, a, b, halfback, mode)
    glo, ghi = _ghost_span(gsrc, lo, hi)
    ghost_positions(xd, n, gsrc, gshift, glo, ghi)
    best, second = top_two(b1, best, second)
    return top_two(b2, best, second)


@njit(**NJIT)
def _wave_chunk(k, x, vf, ff, rf, xd, gsrc, gshift, dt, inv_m, a, b, halfback, mode, species,
                ns, tab, ku, rows, nbr, bp, hs, need, ext, bnd, fbuf, f, best, second):
    """Force chunk ``k`` of a wavefront step (module :mod:`gelgrain._kernels.wavefront`): from
    the end ``ext[k]`` of its prefix (updated before), the update of its particles up to
    ``need[k, q]`` before the pairs of each block q (``bp``), to its end ``bnd[k + 1]``
    after the last; returns (energy, best, second), the energy summed by block as
    :func:`gelgrain._kernels.pair.force_chunk` sums it."""
    u = ext[k]
    e = 0.0
    none = np.empty(0, rows.dtype)
    nomask = np.empty(0, np.uint8)
    for q in range(bp.shape[1] - 1):
        nd = need[k, q]
        if nd > u:
            nd = min(max(nd, u + _WAVE_ROWS), bnd[k + 1])
            best, second = _wave_update(x, vf, ff, rf, xd, gsrc, gshift, u, nd, dt, inv_m, a,
                                        b, halfback, mode, best, second)
            u = nd
        e += force_range(k, xd, species, ns, tab, rows, nbr, bp[k, q], bp[k, q + 1], hs[k],
                         fbuf, f, ku, none, nomask)
    best, second = _wave_update(x, vf, ff, rf, xd, gsrc, gshift, u, bnd[k + 1], dt, inv_m, a, b,
                                halfback, mode, best, second)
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


@njit(**NJIT)
def _team_member(t, team, sync, xd, x, vf, ff, f, rf, fb, fbuf, ga, alo, ahi, species, ns, tab,
                 ku, rows, nbr, bp, hs, reach, gsrc, gshift, params, variant, lim2, ftol2,
                 etol, max_steps, done, elist, ne, xs, w_side, sigma, sa, sb, ssh, nsp, upart,
                 dpart, ech, fs, need, ext, bnd, wpart, dsplit, wave_mode):
    """Member ``t`` of :func:`_team_steps` (or the only one, ``team`` = 1, on one thread):
    FIRE's plain steps, its pass chunks and force chunks (contiguous
    blocks of each, one block per member; the dots pass's blocks ``dsplit`` of equal cost,
    :func:`_dots_split`), a barrier after each pass. Every member takes the
    same decisions from the same chunk sums, in the driver's order (so the steps are bitwise
    those of the ordinary regions). The member of force chunk 0 adds the side list's forces
    once every chunk has added into ``f`` (after a barrier), as the driver does after the
    whole force pass (its energy in ``ech[nfc]``).

    ``wave_mode`` 1 (one member) or 2 (any team): the steps whose displacement bound is not
    expected to pass the list's run as wavefront sweeps (:func:`_wave_chunk`; the prefixes
    ``ext`` of the member's chunks first, then a barrier; ``wavefront`` module); 3: every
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
    inv_m = 1.0 / params[P_MASS]
    nch = upart.shape[0]
    nfc = ech.shape[0] - 1
    n = vf.shape[0] // 3
    ng = gsrc.shape[0]
    c0 = t * nch // team
    c1 = (t + 1) * nch // team
    k0 = t * nfc // team
    k1 = (t + 1) * nfc // team
    gen = 0
    pending = False
    disp2 = fs[T_DISP2]
    lim = np.sqrt(lim2)
    # the bound's last two values (and the side list's), for the wavefront's forecast
    s0 = np.sqrt(disp2)
    s1 = s0
    q0 = 0.0
    q1 = 0.0
    waves = 0
    while True:
        if not (np.isfinite(e) and np.isfinite(fsq)) or e < etol or fmax2 < ftol2:
            break
        if step >= max_steps:
            break
        a = 0.0
        b = 0.0
        halfback = False
        mode = 0
        if variant == VARIANT_OVERDAMPED:
            mode = 2
        elif variant == 1:
            dt, alpha, npos, a, b, halfback = _fire2_decide(p, fsq, vv, dt, alpha, npos,
                                                            step + done, params)
            mode = 1
        elif not zero:
            a = mix_a
            b = mix_b
        wave = wave_mode == 3 or (
            (wave_mode == 2 or (wave_mode == 1 and team == 1))
            and s1 + _WAVE_AHEAD * max(s1 - s0, 0.0) <= lim
            and (ne == 0 or q1 + _WAVE_AHEAD * max(q1 - q0, 0.0) <= sigma))
        if wave:
            best = 0.0
            second = 0.0
            for k in range(k0, k1):
                best, second = _wave_update(x, vf, ff, rf, xd, gsrc, gshift, bnd[k], ext[k], dt,
                                            inv_m, a, b, halfback, mode, best, second)
            gen = _sync(sync, team, gen)
            for k in range(k0, k1):
                ech[k], best, second = _wave_chunk(k, x, vf, ff, rf, xd, gsrc, gshift, dt,
                                                   inv_m, a, b, halfback, mode, species, ns,
                                                   tab, ku, rows, nbr, bp, hs, need, ext,
                                                   bnd, fbuf, f, best, second)
            wpart[t, 0] = best
            wpart[t, 1] = second
            gen = _sync(sync, team, gen)
            disp2 = pair_bound2(wpart)
        else:
            for c in range(c0, c1):
                _update_pass(c, nch, xd, x, vf, ff, rf, dt, inv_m, a, b, halfback, mode, gsrc,
                             gshift, upart)
            gen = _sync(sync, team, gen)
            disp2 = pair_bound2(upart)
        side_due = False
        qs = 0.0
        if ne > 0:
            ue1, ue2 = escaped_moves(xd, elist, ne, xs)
            qs = ue1 + max(np.sqrt(disp2) + w_side, ue2)
            side_due = qs > sigma
        s0 = s1
        s1 = np.sqrt(disp2)
        q0 = q1
        q1 = qs
        if disp2 > lim2 or side_due:
            if wave:
                _unforce(t, team, f, fbuf, reach, n, ng, bnd, k0, k1)
            pending = True  # the driver goes on with this step's list event
            break
        if wave:
            waves += 1
            if nsp > 0:
                if k0 == 0 and k1 > 0:  # the member of force chunk 0
                    ech[nfc] = side_forces(xd, f, sa, sb, ssh, nsp, species, ns, tab, ku)
                gen = _sync(sync, team, gen)
        else:
            for k in range(k0, k1):
                ech[k] = force_chunk(k, xd, species, ns, tab, rows, nbr, bp, hs, fbuf, f, ku)
            gen = _sync(sync, team, gen)
            if nsp > 0:  # once every chunk has added into f (as in the sweep above)
                if k0 == 0 and k1 > 0:
                    ech[nfc] = side_forces(xd, f, sa, sb, ssh, nsp, species, ns, tab, ku)
                gen = _sync(sync, team, gen)
        for c in range(dsplit[t], dsplit[t + 1]):
            _dots_pass(c, nch, vf, ff, f, fb, fbuf, ga, alo, ahi, 0.5 * dt * inv_m,
                       variant == 0, gsrc, reach, dpart)
        gen = _sync(sync, team, gen)
        e = _serial_sum(ech[:nfc])
        if nsp > 0:
            e += ech[nfc]
        p, fsq, vv, fmax2 = _dots_sums(dpart)
        if variant == 0:
            dt, alpha, npos, mix_a, mix_b, zero = _fire_decide(p, fsq, vv, dt, alpha, npos,
                                                               params)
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
def _step_arrays(v, f, fbuf, ref, reach, gsrc, nfc, team, n):
    """Flat views and the members' shared arrays of :func:`_team_member`."""
    vf = v.reshape(n * 3)
    ff = f.reshape(f.shape[0] * 3)
    rf = ref.reshape(n * 3)
    fb = fbuf.reshape(fbuf.shape[0], fbuf.shape[1] * 3)
    ga, alo, ahi = _dots_first_buffer(fb, reach, n)
    upart = np.zeros((_pass_chunks(n), 2))
    dpart = np.zeros((upart.shape[0], 4))
    ech = np.zeros(nfc + 1)
    sync = np.zeros(SYNC_SIZE, np.int64)
    wpart = np.zeros((team, 2))
    dsplit = _dots_split(n, upart.shape[0], team, gsrc, reach)
    return vf, ff, rf, fb, ga, alo, ahi, upart, dpart, ech, sync, wpart, dsplit


@njit(**NJIT_PAR)
def _team_steps(team, xd, v, f, fbuf, ref, species, ns, tab, ku, rows, nbr, bp, hs, reach, gsrc,
                gshift, params, variant, lim2, ftol2, etol, max_steps, done, elist, ne, xs,
                w_side, sigma, sa, sb, ssh, nsp, fs, need, ext, bnd, wave_mode):
    """FIRE's plain steps (no list event: no rebuild, filtering or side-list build) in one
    parallel region of ``team`` members on as many threads, which meet at a spin barrier
    between the passes (module sync) instead of ending the region: on 2 threads a region
    costs about 2.2 us to enter and leave, a barrier 0.1 us, and a FIRE step had three
    regions. Runs until a stop rule holds (the driver then finds it too) or an update moves
    the particles past the list's bound (``fs[T_PENDING]``: the driver goes on from that
    update). ``fs`` (T_SIZE,): FIRE's scalars in and out (T_* indices). ``fs[T_FAIL]`` = 1: the
    members did not all run at once (a threading layer that runs a region's iterations in
    turn), nothing was done."""
    n = v.shape[0]
    x = xd.reshape(xd.shape[0] * 4)
    vf, ff, rf, fb, ga, alo, ahi, upart, dpart, ech, sync, wpart, dsplit = _step_arrays(
        v, f, fbuf, ref, reach, gsrc, bp.shape[0], team, n)
    for t in prange(team):
        _team_member(t, team, sync, xd, x, vf, ff, f, rf, fb, fbuf, ga, alo, ahi, species, ns,
                     tab, ku, rows, nbr, bp, hs, reach, gsrc, gshift, params, variant, lim2,
                     ftol2, etol, max_steps, done, elist, ne, xs, w_side, sigma, sa, sb, ssh,
                     nsp, upart, dpart, ech, fs, need, ext, bnd, wpart, dsplit, wave_mode)


@njit(**NJIT)
def _fire_core(xd, images, species, perm, kmat, kamat, rcmat, shift, h, factor, skin, inner,
               ftol, etol, max_steps, params, variant, v, state, pos_out, images_out, vel_out,
               nchunk, serial, team, wave_mode):
    n = xd.shape[0]
    nc = cell_grid(h, factor * 2.0 * np.max(xd[:, 3]) + skin)
    if state[S_DT] <= 0.0 and variant != VARIANT_OVERDAMPED:
        v[:, :] = 0.0
    cut_max = factor * 2.0 * np.max(xd[:, 3])
    # the first build in one pass: room for 25% more pairs than an ideal gas's (a relaxed
    # packing has 8% more; a counting pass first would double the build's cost, 9 instead of
    # 4 ms at N = 32768 on 2 threads)
    est = half_pairs_estimate(xd, n, h, factor, skin)
    xd, images, species, v, perm, start, rows, nbr, gsrc, gshift, status, cstart = (
        _resort_build(xd, n, images, species, v, perm, h, nc, factor, skin,
                      est + est // 4 + 1024))
    if status != 0:
        return 0, 0, np.nan, np.nan, 0, 0, status, 0, 0, 0
    # two-level list (see fire_minimize): the force kernel runs over the pair ranges
    # ``ranges`` of (rows, nbr): the outer list from the cells (start_o, rows_o, nbr_o, built
    # at positions ref_o) or, while ``on``, the inner list filtered from it (rows_i, nbr_i, at
    # positions ref; each force chunk's pairs where they were in the outer list). The force
    # chunks ``bounds`` are the outer list's
    two = inner > 0.0 and inner < skin
    on = two
    start_o = start
    rows_o = rows
    nbr_o = nbr
    rows_i = rows_o
    nbr_i = nbr_o
    bounds = chunk_bounds(start_o, nchunk)
    ranges = pair_ranges(start_o, bounds)
    # each chunk's head rows (their forces go to its buffer, the others' into f; pair.py),
    # the buffers' reach (the heads' pairs), the first pair past each head in the outer list
    heads, hs_o, reach = chunk_layout(start_o, rows_o, nbr_o, bounds, n, gsrc.shape[0])
    # the force chunks' row blocks (module wavefront): what each block needs updated, from the
    # outer list (if this run may sweep: a team only with wave_mode >= 2; on one thread, a
    # team of one, with 1 too, also after a team that failed to start); the blocks' pair
    # ranges in the list the forces run over
    may_sweep = wave_mode >= 2 or (wave_mode == 1 and serial)
    need, ext = _block_needs_if(may_sweep, start_o, nbr_o, bounds, n, gsrc)
    ref_o = np.empty((0, 3))
    filters = 0
    if two:
        rows_i = np.empty_like(rows_o)
        nbr_i = np.empty_like(nbr_o)
        filter_pairs(xd, start_o, rows_o, nbr_o, factor, inner, bounds, rows_i, nbr_i, ranges)
        rows = rows_i
        nbr = nbr_i
        filters = 1
        ref_o = xd[:n, :3].copy()
    bp, hs = _list_blocks(rows, ranges, bounds, need, heads)  # ... in the list in use
    last_list = 0  # step of the last build or filtering
    # f and the chunk buffers fbuf[c - 1] of chunks c = 1..C - 1 (rows: N particles, then G
    # ghosts) are zero on entry to the force kernel, the buffers in their chunks' reach
    # (``reach``, of the heads' pairs in the outer list; the inner list reaches no further;
    # outside the heads the chunks add into f directly, pair.chunk_heads): real rows of f
    # are zeroed by _update once used, the rest by _half_kick_dots (which sums them and
    # folds the ghost rows into their sources); zero_reach zeroes a new reach at each build.
    # The buffers are allocated empty: rows out of reach are never written nor read, so
    # their pages are never touched (C buffers of N + G rows would otherwise cost C times the
    # memory and time of one). _update moves the ghosts. They are allocated with room for
    # more ghosts and stay while the ghosts fit (no new pages to fault in at every rebuild;
    # rows past N + G are never touched)
    ng = gsrc.shape[0]
    f = np.zeros((n + ng + ng // 4 + 64, 3))
    fbuf = np.empty((nchunk - 1, f.shape[0], 3))
    zero_reach(fbuf, reach, n)
    ku = uniform_repulsion(kmat, kamat, species)
    ref = xd[:n, :3].copy()
    # escaped particles (module escape; with the two-level list and the cell search only):
    # ``elist[:ne]`` and their side list (sa, sb, ssh)[:nsp], built at positions ``xs``; the
    # others had moved at most u1o since the outer list's build at the last filtering
    esc_on = two and nc[0] >= 3 and nc[1] >= 3 and nc[2] >= 3
    ecap = max(_ESC_MIN, n // _ESC_FRACTION) if esc_on else 0
    elist = np.empty(ecap, np.int64)
    xs = np.empty((ecap, 3))
    ne = 0
    mask = np.zeros(f.shape[0], np.uint8)
    nomask = np.empty(0, np.uint8)
    sa = np.empty(16 * ecap, np.int64)
    sb = np.empty(16 * ecap, np.int64)
    ssh = np.empty((16 * ecap, 3))
    nsp = 0
    th_o2 = (_ESC_OUTER * skin) ** 2
    th_f2 = (_ESC_INNER * inner) ** 2
    sigma = _ESC_SIDE * skin
    slack = np.min(perpendicular_widths(h) / nc) - cut_max  # cell width left over the cutoff
    u1o = 0.0
    w_side = 0.0
    tab = _pair_table(kmat, kamat, rcmat, shift)
    ns = np.uint64(kmat.shape[0])
    tshift = shift_table(h)
    escaped = 0  # particles escaped, all builds together
    team_steps = 0  # steps run by _team_steps
    wave_steps = 0  # steps run as wavefront sweeps
    e = _force_on(serial, xd, species, kmat, kamat, rcmat, shift, rows, nbr, bp, hs, fbuf, f, ku)
    dt = params[P_DT0]
    alpha0 = params[P_ALPHA0]
    inv_m = 1.0 / params[P_MASS]
    alpha = alpha0
    npos = 0
    # pending mixing of the classic variant: v <- 0 (zero) or a v + b f
    mix_a = 1.0
    mix_b = 0.0
    zero = True
    done = 0  # steps of earlier calls (continued minimisation)
    if state[S_DT] > 0.0:
        dt, alpha, npos, mix_a, mix_b, zero = _fire_scalars(state)
        done = np.int64(state[S_STEPS])
    rebuilds = 1
    lim = inner if two else skin
    lim2 = lim * lim  # against (u_1 + u_2)^2 of _update
    ftol2 = ftol * ftol
    step = 0
    reason = REASON_MAX_STEPS
    refilter = False
    p, ff, vv, fmax2 = _dots_on(serial, v, f, fbuf, 0.0, inv_m, False, gsrc, reach)
    pending = False  # a step whose update _team_steps made (disp2 its displacement bound)
    disp2 = 0.0
    while True:
        if pending:
            pending = False
        elif not (np.isfinite(e) and np.isfinite(ff)):
            _put_back(perm, xd, images, v, pos_out, images_out, vel_out)
            return (step, 0, e, np.sqrt(fmax2), rebuilds, filters, 1, escaped + ne, team_steps,
                    wave_steps)
        elif e < etol:
            reason = REASON_ENERGY
            break
        elif fmax2 < ftol2:
            reason = REASON_FORCE
            break
        elif step >= max_steps:
            reason = REASON_MAX_STEPS
            break
        elif variant == VARIANT_OVERDAMPED:
            disp2 = _update_on(serial, xd, v, f, ref, dt, inv_m, 0.0, 0.0, False, 2, gsrc, gshift)
        elif variant == 1:
            dt, alpha, npos, a, b, halfback = _fire2_decide(p, ff, vv, dt, alpha, npos,
                                                            step + done, params)
            disp2 = _update_on(serial, xd, v, f, ref, dt, inv_m, a, b, halfback, 1, gsrc, gshift)
        elif zero:
            disp2 = _update_on(serial, xd, v, f, ref, dt, inv_m, 0.0, 0.0, False, 0, gsrc, gshift)
        else:
            disp2 = _update_on(serial, xd, v, f, ref, dt, inv_m, mix_a, mix_b, False, 0, gsrc,
                               gshift)
        side_due = False
        reset = False
        us = 0.0
        if ne > 0:
            # the side list of the escaped particles (module escape): exact while
            # u_E1 + max(u_S + w, u_E2) <= sigma, u_S <= sqrt(disp2)
            ue1, ue2 = escaped_moves(xd, elist, ne, xs)
            us = np.sqrt(disp2)
            side_due = ue1 + max(us + w_side, ue2) > sigma
        if disp2 > lim2 or side_due:
            full = True
            refilter = False
            side = False
            if disp2 <= lim2:
                # the side list alone, unless the outer list's cells no longer cover the
                # others' displacements since its build
                full = sigma + u1o + us > slack
                side = not full
                w_side = us
            elif on:
                if step - last_list < _FAST_STEPS:
                    # fast motion, a filtering would not pay: the outer list alone (if it is
                    # still valid, and none escaped) until the next build
                    left = skin - np.sqrt(pair_displacement_bound2(xd[:n, :3], ref_o))
                    on = False
                    full = left <= 0.0 or ne > 0
                    if not full:
                        rows = rows_o
                        nbr = nbr_o
                        ranges = pair_ranges(start_o, bounds)
                        lim = skin
                        ref[:, :] = ref_o
                else:
                    # an inner list filtered now stays exact while its own bound stays below
                    # both inner and what the outer list has left, skin - (u_1 + u_2) since
                    # its build, over the particles not escaped (the fast movers escape now)
                    if esc_on:
                        ne, b2o, u1o = escape_scan(xd, n, ref_o, ref, th_o2, th_f2, mask, gsrc,
                                                   elist, ne)
                    else:
                        b2o = pair_displacement_bound2(xd[:n, :3], ref_o)
                    left = skin - np.sqrt(b2o)
                    full = left < 0.5 * inner or (ne > 0 and sigma + u1o > slack)
                    refilter = not full
                    side = refilter and ne > 0
                    w_side = 0.0
                    lim = min(inner, left)
            if full:
                cap = nbr_o.shape[0] + nbr_o.shape[0] // 10 + 1024
                (xd, images, species, v, perm, start_o, rows_o, nbr_o, gsrc, gshift, status,
                 cstart) = _resort_build(xd, n, images, species, v, perm, h, nc, factor, skin,
                                         cap)
                if status != 0:
                    _put_back(perm, xd, images, v, pos_out, images_out, vel_out)
                    return (step, 0, e, np.sqrt(fmax2), rebuilds, filters, status, escaped + ne,
                            team_steps, wave_steps)
                ng = gsrc.shape[0]
                if f.shape[0] < n + ng:
                    f = np.zeros((n + ng + ng // 4 + 64, 3))
                    fbuf = np.empty((nchunk - 1, f.shape[0], 3))
                    mask = np.zeros(f.shape[0], np.uint8)
                elif ne > 0:
                    mask[:] = 0
                escaped += ne
                ne = 0
                nsp = 0
                side = False
                rebuilds += 1
                rows = rows_o
                nbr = nbr_o
                bounds = chunk_bounds(start_o, nchunk)
                ranges = pair_ranges(start_o, bounds)
                heads, hs_o, reach = chunk_layout(start_o, rows_o, nbr_o, bounds, n, ng)
                zero_reach(fbuf, reach, n)
                need, ext = _block_needs_if(may_sweep, start_o, nbr_o, bounds, n, gsrc)
                lim = skin
                # the inner list again, unless the last outer list lasted only a few steps
                on = two and (on or step - last_list >= 2 * _FAST_STEPS)
                if on:
                    if rows_i.shape[0] < rows_o.shape[0]:
                        rows_i = np.empty_like(rows_o)
                        nbr_i = np.empty_like(nbr_o)
                    ref_o[:, :] = xd[:n, :3]
                    lim = inner
                    refilter = True
                ref[:, :] = xd[:n, :3]
                last_list = step
            if refilter:
                rows = rows_i
                nbr = nbr_i
                filters += 1
                ref[:, :] = xd[:n, :3]
                nan_rows(ref, elist, ne)
                last_list = step
            if side:
                nsp = side_build(xd, h, tshift, nc, cstart, mask, elist, ne, xs, factor, sigma,
                                 sa, sb, ssh)
                if nsp > sa.shape[0]:
                    sa = np.empty(2 * nsp, np.int64)
                    sb = np.empty(2 * nsp, np.int64)
                    ssh = np.empty((2 * nsp, 3))
                    nsp = side_build(xd, h, tshift, nc, cstart, mask, elist, ne, xs, factor,
                                     sigma, sa, sb, ssh)
            lim2 = lim * lim
            reset = full or refilter  # the displacements count from here
            if not refilter:  # (a filtering's pairs get their blocks after it, below)
                bp, hs = _list_blocks(rows, ranges, bounds, need, heads)
        if refilter:
            # the filtering and this step's forces in one pass over the outer list (without
            # the escaped particles' pairs, the side list's)
            e = _filter_force_on(serial, xd, species, kmat, kamat, rcmat, shift, rows_o, nbr_o,
                                 pair_ranges(start_o, bounds), hs_o, fbuf, f, ku, factor, inner,
                                 rows_i, nbr_i, ranges, mask if ne > 0 else nomask)
            refilter = False
            bp, hs = _list_blocks(rows, ranges, bounds, need, heads)
        else:
            e = _force_on(serial, xd, species, kmat, kamat, rcmat, shift, rows, nbr, bp, hs,
                          fbuf, f, ku)
        if nsp > 0:
            e += side_forces(xd, f, sa, sb, ssh, nsp, species, ns, tab, ku)
        p, ff, vv, fmax2 = _dots_on(serial, v, f, fbuf, dt, inv_m, variant == 0, gsrc,
                                           reach)
        if variant == 0:
            dt, alpha, npos, mix_a, mix_b, zero = _fire_decide(p, ff, vv, dt, alpha, npos,
                                                               params)
        step += 1
        if team > 1 or (serial and wave_mode > 0):
            # the plain steps that follow, up to the next list event or stop, in one
            # parallel region (module sync): no region to enter per pass; on one thread, the
            # same steps on this thread (as wavefront sweeps, module wavefront)
            fs = np.zeros(T_SIZE)
            _put_team_state(fs, dt, alpha, npos, mix_a, mix_b, zero, e, p, ff, vv, fmax2, step)
            fs[T_DISP2] = 0.0 if reset else disp2
            # (a team of one on one thread: no join, no barrier; the region's entry, ~2 us,
            # comes once per list event)
            _team_steps(max(team, 1), xd, v, f, fbuf, ref, species, ns, tab, ku, rows, nbr, bp,
                        hs, reach, gsrc, gshift, params, variant, lim2, ftol2, etol, max_steps,
                        done, elist, ne, xs, w_side, sigma, sa, sb, ssh, nsp, fs, need, ext,
                        bounds, wave_mode)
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
    _put_back(perm, xd, images, v, pos_out, images_out, vel_out)
    wrap_positions(pos_out, images_out, h)
    _put_fire_scalars(state, dt, alpha, npos, mix_a, mix_b, zero)
    state[S_STEPS] = done + step
    return (step, reason, e, np.sqrt(fmax2), rebuilds, filters, 0, escaped + ne, team_steps,
            wave_steps)
