"""Pair interactions of soft spheres with a short-ranged attractive well, over a CSR list.

For a pair at distance r with contact distance s = (d_i + d_j)/2 and species (a, b):

    u(r) = k/2 (r - s)^2 - e_ab              for r < s
    u(r) = k_att/2 (r - s)^2 - e_ab          for s <= r < r_c s   (only where k_att[a, b] > 0)
    u(r) = 0                                 otherwise

with e_ab = 0 (the paper's form, default) or e_ab = k_att/2 ((r_c - 1) s)^2 when ``shift`` is
set (a continuous well; the forces are the same). Parameters are (S, S) matrices indexed by
species, so they are data, not constants.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .._config import NJIT, NJIT_NP, NJIT_PAR, U1, U2, U3, U4, parallel_and_serial
from .prefetch import GHOST_AHEAD, PAIR_AHEAD, prefetch, prefetch_write


@njit(**NJIT)
def _serial_sum(a):
    """Sum of a 1-d array in index order. Inside ``parallel=True`` functions numba turns
    ``np.sum`` into a parallel reduction whose order depends on the thread count; this keeps
    results bitwise identical for any number of threads."""
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i]
    return s


@njit(**NJIT)
def pair_terms(r, s, k, ka, rc, shift):
    """Energy u, first derivative du/dr and second derivative d2u/dr2 of one pair."""
    eps = 0.0
    if shift and ka > 0.0:
        g = (rc - 1.0) * s
        eps = 0.5 * ka * g * g
    if r < s:
        x = r - s
        return 0.5 * k * x * x - eps, k * x, k
    if ka > 0.0 and r < rc * s:
        x = r - s
        return 0.5 * ka * x * x - eps, ka * x, ka
    return 0.0, 0.0, 0.0


@njit(**NJIT_PAR)
def forces_full(pos, diam, species, kmat, kamat, rcmat, shift, start, nbr, code, t, f, epart):
    """Forces ``f`` (N, 3) and per-particle half energies ``epart`` (N,) from a full list.

    Returns the total energy. Each pair appears twice in a full list, so every particle only
    writes its own force: no atomics, no per-thread buffers. The pair loop is branch-free (one
    stiffness ``coef`` selected per pair: k inside contact, k_att in the well, 0 outside), which
    lets LLVM vectorise it.
    """
    n = pos.shape[0]
    for i in prange(n):
        xi = pos[i, 0]
        yi = pos[i, 1]
        zi = pos[i, 2]
        di = diam[i]
        si = species[i]
        fx = 0.0
        fy = 0.0
        fz = 0.0
        e = 0.0
        for p in range(start[i], start[i + 1]):
            j = nbr[p]
            k = code[p]
            dx = pos[j, 0] + t[k, 0] - xi
            dy = pos[j, 1] + t[k, 1] - yi
            dz = pos[j, 2] + t[k, 2] - zi
            r = np.sqrt(dx * dx + dy * dy + dz * dz)
            sj = species[j]
            s = 0.5 * (di + diam[j])
            ext = r - s
            ka = kamat[si, sj]
            inwell = r < rcmat[si, sj] * s
            coef = kmat[si, sj] if ext < 0.0 else (ka if inwell else 0.0)
            c = coef * ext / r
            fx += c * dx
            fy += c * dy
            fz += c * dz
            e += 0.5 * coef * ext * ext
            if shift:
                if inwell and ka > 0.0:
                    g = (rcmat[si, sj] - 1.0) * s
                    e -= 0.5 * ka * g * g
        f[i, 0] = fx
        f[i, 1] = fy
        f[i, 2] = fz
        epart[i] = 0.5 * e
    return _serial_sum(epart)


@njit(**NJIT)
def pair_vector(pos, t, i, j, k):
    """Pair vector r_j + shift - r_i."""
    return (pos[j, 0] + t[k, 0] - pos[i, 0], pos[j, 1] + t[k, 1] - pos[i, 1],
            pos[j, 2] + t[k, 2] - pos[i, 2])


@njit(**NJIT)
def virial_full(pos, diam, species, kmat, kamat, rcmat, shift, start, nbr, code, t):
    """Pair virial W_ab = sum over pairs of r_ij^a f_ij^b (f_ij: force on j from i), (3, 3).

    With the pair vector r_ij = r_j - r_i and the force on j, W is positive for compressed
    contacts; the pressure tensor is W / V.
    """
    n = pos.shape[0]
    w = np.zeros((3, 3))
    for i in range(n):
        di = diam[i]
        si = species[i]
        for p in range(start[i], start[i + 1]):
            j = nbr[p]
            dx, dy, dz = pair_vector(pos, t, i, j, code[p])
            r = np.sqrt(dx * dx + dy * dy + dz * dz)
            sj = species[j]
            s = 0.5 * (di + diam[j])
            _, du, _ = pair_terms(r, s, kmat[si, sj], kamat[si, sj], rcmat[si, sj], shift)
            if du != 0.0:
                # force on j: -du/dr * rhat
                c = -du / r
                v = (dx, dy, dz)
                for a in range(3):
                    for b in range(3):
                        w[a, b] += 0.5 * v[a] * c * v[b]
    return w


@njit(**NJIT_PAR)
def contact_counts_full(pos, diam, species, kamat, rcmat, start, nbr, code, t):
    """Per-particle counts of overlapping contacts (r < s) and of bonds (r < r_c s, k_att > 0)."""
    n = pos.shape[0]
    nc = np.zeros(n, np.int64)
    nb = np.zeros(n, np.int64)
    for i in prange(n):
        di = diam[i]
        si = species[i]
        a = 0
        b = 0
        for p in range(start[i], start[i + 1]):
            j = nbr[p]
            dx, dy, dz = pair_vector(pos, t, i, j, code[p])
            r2 = dx * dx + dy * dy + dz * dz
            s = 0.5 * (di + diam[j])
            if r2 < s * s:
                a += 1
            ka = kamat[si, species[j]]
            if ka > 0.0:
                rc = rcmat[si, species[j]] * s
                if r2 < rc * rc:
                    b += 1
        nc[i] = a
        nb[i] = b
    return nc, nb


@njit(**NJIT)
def chunk_bounds(start, nchunk):
    """Split the particles 0..N into ``nchunk`` ranges with about equal numbers of list pairs."""
    n = start.shape[0] - 1
    m = start[n]
    b = np.empty(nchunk + 1, np.int64)
    b[0] = 0
    b[nchunk] = n
    i = 0
    for c in range(1, nchunk):
        target = (m * c) // nchunk
        while i < n and start[i] < target:
            i += 1
        b[c] = i
    return b


@njit(**NJIT)
def uniform_repulsion(kmat, kamat, species):
    """Stiffness k if every present type pair is plain repulsion with the same k, else -1."""
    s = kmat.shape[0]
    present = np.zeros(s, np.bool_)
    for i in range(species.shape[0]):
        present[species[i]] = True
    k = -1.0
    for a in range(s):
        if not present[a]:
            continue
        for b in range(s):
            if not present[b]:
                continue
            if kamat[a, b] > 0.0:
                return -1.0
            if k < 0.0:
                k = kmat[a, b]
            elif kmat[a, b] != k:
                return -1.0
    return k


# ------------------------------------------------------------------------------------------
# Engine kernels over the cell-sorted half-shell list with ghost rows (see
# :func:`gelgrain._kernels.cells.ghost_rows`): a pair across the periodic boundary points at a
# ghost row n + g, an image of a real particle that :func:`update_ghosts` keeps in step and
# whose force FIRE's dot pass folds back (:func:`gelgrain._kernels.fire._half_kick_dots`).
#
# The pair loop is one flat loop over the pairs of a chunk, with the row (first particle) of each
# pair read from ``rows`` (:func:`gelgrain._kernels.cells.pair_rows`), not a loop per row: rows
# have 5.8 pairs on average and a random length, so a loop per row mispredicts its exit about once
# per row (4.55 ns per pair against 4.1 for the flat loop at N = 32768). Each pair adds its force
# into both particles' rows of the chunk's force array ``fb`` at once: a running row sum added
# where the row ends needs a test per pair for the row's end, a branch taken at random once per
# row, 4% slower over FIRE's inner list at N = 32768; storing the sum after every pair into a
# separate row buffer, branch-free, is slower still. Indices are unsigned (the constants too:
# ``4 * i`` with i unsigned is signed in numba and brings back the negative-index wrap-around
# code) and the arrays are flat views, which removes wrap-around and stride multiplications
# from the loop.
#
# Force chunk c adds the forces of its head rows bounds[c]..heads[c] (:func:`chunk_heads`;
# chunk 0 has none) into its buffer ``fbuf[c - 1]`` (rows and second particles, all inside the
# chunk's reach, :func:`chunk_reach`), those of its other rows into ``f`` directly. The heads
# are chosen so that no row of ``f`` is written directly by two chunks: a chunk's head holds
# the rows whose own forces the previous chunk's pairs also add into, and the rows whose
# ghosts an earlier chunk writes. The buffers are added to ``f`` in a fixed order, so results
# do not depend on the thread count. Only the heads go through the buffers because sending
# every row of a chunk c >= 1 there (half the particles on 2 chunks) costs 7% of a FIRE step
# on one thread at N = 262144.


@njit(**NJIT)
def chunk_heads(start, nbr, bounds, n, ng):
    """(C,) end row ``heads[c]`` of each force chunk's head (rows ``bounds[c]``..``heads[c]``,
    whose forces go to the chunk's buffer; the other rows add into ``f`` directly) of the
    list ``start`` / ``nbr`` (CSR, ghost rows: an entry j >= n is ghost j - n, and a row's
    ghost entries come after its real ones, as :func:`gelgrain._kernels.cells.ghost_rows`
    leaves them; ``ng`` ghosts). Chunk 0 has no head; chunk c's holds the rows up to the last
    particle of chunk c that chunk c - 1's pairs reach, and on to the last row with a ghost
    that an earlier chunk's other rows write. So each row of ``f``, ghosts too, gets direct
    additions from one chunk only, and every list filtered from this one keeps that. If a
    chunk's pairs reach past the next chunk (chunks thinner than the pairs' reach) every
    chunk c >= 1 is all head (the buffers take all their forces)."""
    nchunk = bounds.shape[0] - 1
    heads = bounds[:nchunk].copy()
    if nchunk == 1:
        return heads
    # one past the largest real second particle of each chunk (at least its first row)
    far = chunk_reach(nbr, pair_ranges(start, bounds), bounds, n)[:, 1]
    reach2 = np.int64(0)  # furthest reach of the chunks before the previous one
    for c in range(1, nchunk):
        if c >= 2:
            reach2 = max(reach2, far[c - 2])
        if reach2 > bounds[c] or far[c - 1] > bounds[c + 1]:
            for k in range(1, nchunk):
                heads[k] = bounds[k + 1]
            return heads
        heads[c] = max(bounds[c], far[c - 1])
    # a row's ghost entries are its last ones (ghost_rows turns the shifted entries, which
    # end each row, into ghosts), so the ghost passes read each row from its end, up to its
    # first real entry: ~1.1 entries a row instead of ~6 (N = 884736: 7 ms, not 21)
    owner = np.full(max(ng, 1), -1, np.int64)  # the chunk writing each ghost directly
    for c in range(nchunk):
        h = heads[c]
        for i in range(h, bounds[c + 1]):
            p = start[i + 1] - 1
            while p >= start[i] and np.int64(nbr[p]) >= n:
                if owner[np.int64(nbr[p]) - n] >= 0:
                    h = i + 1
                    break
                p -= 1
        heads[c] = h
        for i in range(h, bounds[c + 1]):
            p = start[i + 1] - 1
            while p >= start[i] and np.int64(nbr[p]) >= n:
                g = np.int64(nbr[p]) - n
                if owner[g] < 0:
                    owner[g] = c
                p -= 1
    return heads


@njit(**NJIT)
def head_splits(rows, ranges, heads):
    """(C,) first entry of each force chunk's pairs (``ranges[c, 0]``..``ranges[c, -1]`` of a
    list sorted by row, ``rows``) whose row is past its head (:func:`chunk_heads`)."""
    nchunk = ranges.shape[0]
    sp = np.empty(nchunk, np.int64)
    for c in range(nchunk):
        lo = ranges[c, 0]
        sp[c] = lo + np.searchsorted(rows[lo:ranges[c, ranges.shape[1] - 1]], heads[c])
    return sp


@njit(**NJIT)
def head_ranges(ranges, splits):
    """(C, 2) pair ranges of the force chunks' heads: ``ranges[c, 0]`` .. ``splits[c]``."""
    hr = np.empty((ranges.shape[0], 2), np.int64)
    for c in range(ranges.shape[0]):
        hr[c, 0] = ranges[c, 0]
        hr[c, 1] = max(splits[c], ranges[c, 0])
    return hr


@njit(**NJIT)
def chunk_layout(start, rows, nbr, bounds, n, ng):
    """(heads, splits, reach) of the force chunks ``bounds`` of the list ``start`` / ``rows``
    / ``nbr`` (``ng`` ghosts): each chunk's head (:func:`chunk_heads`), its first pair past
    the head (:func:`head_splits`) and the rows its head's pairs reach, which its buffer
    covers (:func:`chunk_reach`)."""
    ranges = pair_ranges(start, bounds)
    heads = chunk_heads(start, nbr, bounds, n, ng)
    splits = head_splits(rows, ranges, heads)
    return heads, splits, chunk_reach(nbr, head_ranges(ranges, splits), bounds, n)


@njit(**NJIT_NP)
def _pair_table(kmat, kamat, rcmat, shift):
    """Flat (S * S * 4,) table of the species-pair parameters for :func:`_mix_coef`:
    (k, k_att, r_c, k_att (r_c - 1)^2 when the well is shifted, else 0) per pair (a, b)."""
    ns = kmat.shape[0]
    t = np.empty(ns * ns * 4)
    for a in range(ns):
        for b in range(ns):
            q = 4 * (a * ns + b)
            t[q] = kmat[a, b]
            t[q + 1] = kamat[a, b]
            t[q + 2] = rcmat[a, b]
            t[q + 3] = kamat[a, b] * (rcmat[a, b] - 1.0) ** 2 if shift else 0.0
    return t


@njit(**NJIT_NP)
def _add_pair(g, i, j, cc, dx, dy, dz):
    """The force cc (dx, dy, dz) of pair (i, j) added into row i of ``g`` and subtracted from
    row j."""
    gx = cc * dx
    gy = cc * dy
    gz = cc * dz
    c = U3 * j
    g[c] -= gx
    g[c + U1] -= gy
    g[c + U2] -= gz
    c = U3 * i
    g[c] += gx
    g[c + U1] += gy
    g[c + U2] += gz


@njit(**NJIT_NP)
def _pair_geom(x, i, j):
    """Pair (i, j) on the flat positions ``x`` (4 per particle): (dx, dy, dz, r^2,
    r_i + r_j)."""
    a = U4 * i
    b = U4 * j
    dx = x[b] - x[a]
    dy = x[b + U1] - x[a + U1]
    dz = x[b + U2] - x[a + U2]
    return dx, dy, dz, dx * dx + dy * dy + dz * dz, x[a + U3] + x[b + U3]


@njit(**NJIT_NP)
def _rep_coef(r, s, k):
    """Plain repulsion of stiffness ``k`` at distance r, contact distance s: (k ext, ext^2),
    ext = min(r - s, 0) (zero out of contact: branch-free); the force on the second particle
    is k ext / r times the pair vector, the energy k ext^2 / 2."""
    ext = min(r - s, 0.0)
    return k * ext, ext * ext


@njit(**NJIT_NP)
def _mix_coef(r, s, i, j, species, ns, tab):
    """The general interaction (species-pair table ``tab`` of :func:`_pair_table`, ``ns``
    species) at distance r, contact distance s: (coef ext, 2 u), as :func:`_rep_coef`.
    Branch-free: the stiffness is k in contact, k_att in the well (r < r_c s), 0 beyond,
    selected arithmetically (a branch on contact is taken half the time: mispredicted)."""
    ext = r - s
    t = U4 * (np.uint64(species[i]) * ns + np.uint64(species[j]))
    cin = 1.0 if ext < 0.0 else 0.0
    cwell = 1.0 if r < tab[t + U2] * s else 0.0
    coef = cin * tab[t] + (1.0 - cin) * cwell * tab[t + U1]
    return coef * ext, coef * ext * ext - cwell * tab[t + U3] * s * s


@njit(**NJIT_NP)
def _coef(general, r2, s, i, j, species, ns, tab, k):
    """(c, energy term) of a pair at squared distance r2, contact distance s: its force on
    the second particle is c times the pair vector (:func:`_mix_coef` if ``general``, else
    :func:`_rep_coef`)."""
    r = np.sqrt(r2)
    if general:
        n, e = _mix_coef(r, s, i, j, species, ns, tab)
    else:
        n, e = _rep_coef(r, s, k)
    return n / r, e


@njit(**NJIT_NP)
def _kept(filt, live, rows2, nbr2, q, i, j, r2, s, factor, delta):
    """With ``filt`` (a literal): write pair (i, j) at slot ``q`` of ``rows2`` / ``nbr2`` and
    return q + 1 when r^2 < (factor s + delta)^2 and ``live``, else q (branch-free, as
    :func:`gelgrain._kernels.cells.filter_pairs`); without, q."""
    if filt:
        c = factor * s + delta
        rows2[q] = i
        nbr2[q] = j
        return q + (U1 if (r2 < c * c) & live else np.uint64(0))
    return q


@njit(**NJIT_NP)
def _one_pair(general, filt, masked, mask, x, g, i, j, species, ns, tab, k, rows2, nbr2, q,
              factor, delta):
    """Pair (i, j) of :func:`_pair_loop`: its forces added into ``g``; returns the energy term
    and the next filtered slot. ``masked`` (a literal): a pair with a particle flagged in
    ``mask`` counts for nothing and is not kept."""
    dx, dy, dz, r2, s = _pair_geom(x, i, j)
    c, e = _coef(general, r2, s, i, j, species, ns, tab, k)
    live = True
    if masked:
        live = (mask[i] | mask[j]) == 0
        c = c if live else 0.0
        e = e if live else 0.0
    _add_pair(g, i, j, c, dx, dy, dz)
    return e, _kept(filt, live, rows2, nbr2, q, i, j, r2, s, factor, delta)


@njit(**NJIT_NP)
def _pair_loop(general, filt, xd, k, species, ns, tab, rows, nbr, plo, phi, fb, factor,
               delta, rows2, nbr2, qlo, masked, mask):
    """Pairs plo..phi (sorted by first particle): both particles' forces added into ``fb``
    (N + G, 3); returns the energy and the end slot of the filtered pairs. ``general`` (a
    literal True / False at every call, so numba compiles one loop per value and prunes the
    other branch) selects :func:`_mix_coef` (``ns`` species, table ``tab`` of
    :func:`_pair_table`) or the plain repulsion :func:`_rep_coef` of stiffness ``k``. ``filt``
    (a literal too) also writes the pairs closer than factor (r_i + r_j) + ``delta`` into
    ``rows2`` / ``nbr2`` from slot ``qlo`` (<= plo) on, compacted (:func:`_kept`), in the same pass;
    ``masked`` (a literal, with ``filt``) leaves out the pairs with a particle flagged in
    ``mask`` (N + G,), forces and all (FIRE's escaped particles,
    :mod:`gelgrain._kernels.escape`).

    Two pairs per iteration. Without ``filt``, both pairs' geometry and force coefficient
    first, then their sums (5% faster than one pair after the other, N = 32768); with it, one
    pair after the other (the interleaved form with the filtering was 6% slower). Each pair
    adds into row i of ``fb`` directly: a running row sum flushed when the row changes made a
    branch taken once per row, at random (rows hold 0 to ~12 pairs), and its mispredictions
    cost more than the stores (4% on the inner list at N = 32768)."""
    x = xd.reshape(xd.shape[0] * 4)
    g = fb.reshape(fb.shape[0] * 3)
    e = 0.0
    if phi <= plo:
        return 0.0, np.int64(qlo)
    p = np.uint64(plo)
    q = np.uint64(qlo)
    end2 = np.uint64(plo + ((phi - plo) // 2) * 2)
    last = np.uint64(phi - 1)
    ahead = np.uint64(PAIR_AHEAD)
    while p < end2:
        # the second particle of the pair PAIR_AHEAD entries on (positions and force row)
        ja = np.uint64(nbr[min(p + ahead, last)])
        prefetch(x, U4 * ja)
        prefetch(g, U3 * ja)
        i0 = np.uint64(rows[p])
        j0 = np.uint64(nbr[p])
        i1 = np.uint64(rows[p + U1])
        j1 = np.uint64(nbr[p + U1])
        if filt:
            e0, q = _one_pair(general, filt, masked, mask, x, g, i0, j0, species, ns, tab, k,
                              rows2, nbr2, q, factor, delta)
            e1, q = _one_pair(general, filt, masked, mask, x, g, i1, j1, species, ns, tab, k,
                              rows2, nbr2, q, factor, delta)
        else:
            dx0, dy0, dz0, r20, s0 = _pair_geom(x, i0, j0)
            dx1, dy1, dz1, r21, s1 = _pair_geom(x, i1, j1)
            c0, e0 = _coef(general, r20, s0, i0, j0, species, ns, tab, k)
            c1, e1 = _coef(general, r21, s1, i1, j1, species, ns, tab, k)
            _add_pair(g, i0, j0, c0, dx0, dy0, dz0)
            _add_pair(g, i1, j1, c1, dx1, dy1, dz1)
        e += e0 + e1
        p += U2
    if p < np.uint64(phi):
        e0, q = _one_pair(general, filt, masked, mask, x, g, np.uint64(rows[p]),
                          np.uint64(nbr[p]), species, ns, tab, k, rows2, nbr2, q, factor, delta)
        e += e0
    if general:
        return 0.5 * e, np.int64(q)
    return 0.5 * k * e, np.int64(q)


# below this many ghosts the ghost update runs serially (a parallel region costs more)
_GHOST_PARALLEL = 32768


@njit(**NJIT)
def ghost_positions(xd, n, gsrc, gshift, lo, hi):
    xw = xd.reshape(xd.shape[0] * 4)
    for g in range(lo, hi):
        j = gsrc[g]
        q = n + g
        prefetch_write(xw, U4 * np.uint64(q + GHOST_AHEAD))
        xd[q, 0] = xd[j, 0] + gshift[g, 0]
        xd[q, 1] = xd[j, 1] + gshift[g, 1]
        xd[q, 2] = xd[j, 2] + gshift[g, 2]
        xd[q, 3] = xd[j, 3]


@njit(**NJIT_PAR)
def _ghost_positions_par(xd, n, gsrc, gshift):
    ng = gsrc.shape[0]
    for c in prange(64):
        ghost_positions(xd, n, gsrc, gshift, (ng * c) // 64, (ng * (c + 1)) // 64)


@njit(**NJIT)
def update_ghosts(xd, n, gsrc, gshift):
    """Ghost rows ``xd[n + g] = xd[gsrc[g]] + (gshift[g], 0)``: positions of the periodic
    images that the list's boundary-crossing pairs point at (radii copied)."""
    if gsrc.shape[0] >= _GHOST_PARALLEL:
        _ghost_positions_par(xd, n, gsrc, gshift)
    else:
        ghost_positions(xd, n, gsrc, gshift, 0, gsrc.shape[0])


@njit(**NJIT)
def force_range(c, xd, species, ns, tab, rows, nbr, plo, phi, split, fbuf, f, k_uniform, none,
                nomask):
    """Pairs ``plo``..``phi`` of force chunk ``c`` (forces of the head's pairs, before entry
    ``split`` (:func:`head_splits`), into its buffer ``fbuf[c - 1]``, the others into ``f``;
    ``ns``, ``tab``: the species count and :func:`_pair_table`); returns their energy (head
    part, then the rest). ``none`` / ``nomask``: empty arrays of the types of ``rows`` and
    uint8 (the unused filter and mask arguments of :func:`_pair_loop`; made once by the
    caller, not at every call)."""
    e = 0.0
    mid = _head_end(c, split, plo, phi)
    if mid > plo:
        e += _range_into(xd, species, ns, tab, rows, nbr, plo, mid, fbuf[c - 1], k_uniform,
                         none, nomask)
    if phi > mid:
        e += _range_into(xd, species, ns, tab, rows, nbr, mid, phi, f, k_uniform, none, nomask)
    return e


@njit(**NJIT)
def _head_end(c, split, plo, phi):
    """End of the head's part of pairs plo..phi of force chunk ``c`` (the pairs before entry
    ``split``, :func:`head_splits`; none for chunk 0, which has no buffer)."""
    if c == 0:
        return plo
    return min(max(split, plo), phi)


@njit(**NJIT)
def _range_into(xd, species, ns, tab, rows, nbr, plo, phi, fb, k_uniform, none, nomask):
    """Pairs plo..phi into the force rows ``fb`` (see :func:`force_range`)."""
    # literal flags at every call: one branch-free loop each (see _pair_loop)
    if k_uniform > 0.0:
        return _pair_loop(False, False, xd, k_uniform, species, ns, tab, rows, nbr, plo, phi,
                          fb, 1.0, 0.0, none, none, plo, False, nomask)[0]
    return _pair_loop(True, False, xd, 1.0, species, ns, tab, rows, nbr, plo, phi, fb, 1.0,
                      0.0, none, none, plo, False, nomask)[0]


@njit(**NJIT)
def force_chunk(c, xd, species, ns, tab, rows, nbr, ranges, splits, fbuf, f, k_uniform):
    """Force chunk ``c`` of :func:`forces_ranges_acc` (``ns``, ``tab``: the species count
    and :func:`_pair_table`), block by block; returns its energy, summed block by block."""
    e = 0.0
    none = np.empty(0, rows.dtype)
    nomask = np.empty(0, np.uint8)
    for k in range(ranges.shape[1] - 1):
        e += force_range(c, xd, species, ns, tab, rows, nbr, ranges[c, k], ranges[c, k + 1],
                         splits[c], fbuf, f, k_uniform, none, nomask)
    return e


def forces_ranges_acc(xd, species, kmat, kamat, rcmat, shift, rows, nbr, ranges, splits, fbuf,
                      f, k_uniform):
    """Pair forces of a ghost-row half list (each pair once, Newton 3) and the energy.

    ``xd`` (N + G, 4) holds positions and radii d/2 of the particles and their ghosts (kept
    in step by :func:`update_ghosts`); ``rows`` and ``nbr`` (M,) are the list's first and
    second particle of each pair. Chunk c runs over the entries ``ranges[c, 0]`` ..
    ``ranges[c, -1]`` (``ranges`` (C, 2), :func:`pair_ranges` of the chunks
    :func:`chunk_bounds`; or (C, B + 1) for blocks ``ranges[c, k]`` .. ``ranges[c, k + 1]``
    whose energies are summed in turn, as FIRE's wavefront step sums them:
    :mod:`gelgrain._kernels.wavefront`; the filtered inner list of FIRE keeps each chunk's
    pairs where they were, with gaps between the chunks,
    :func:`gelgrain._kernels.cells.filter_pairs`). Chunk c adds its pairs' forces (on both
    particles) into ``f`` (N + G, 3), those of its head rows (:func:`chunk_heads`; ``splits``
    (C,): each chunk's first pair past its head, :func:`head_splits`, both from
    :func:`chunk_layout`) into ``fbuf[c - 1]`` (``fbuf`` is (C - 1, N + G, 3)). All must be
    zero on entry (the chunk buffers in their reach), and the caller reduces them (FIRE in
    its dot pass, folding the ghosts into their sources and reading each chunk buffer only in
    its reach, :func:`chunk_reach`). ``k_uniform`` > 0 selects the repulsion-only loop (one
    stiffness, no species look-ups).
    """
    nchunk = ranges.shape[0]
    ech = np.zeros(nchunk)
    tab = _pair_table(kmat, kamat, rcmat, shift)
    ns = np.uint64(kmat.shape[0])
    for c in prange(nchunk):
        # (np.int64: a parallel region's index is unsigned, the typing's signed, and each
        # would compile force_chunk once)
        ech[c] = force_chunk(np.int64(c), xd, species, ns, tab, rows, nbr, ranges, splits, fbuf, f,
                             k_uniform)
    return _serial_sum(ech)


forces_ranges_acc, forces_ranges_acc_serial = parallel_and_serial(forces_ranges_acc)


def forces_filter_acc(xd, species, kmat, kamat, rcmat, shift, rows, nbr, ranges, splits, fbuf,
                      f, k_uniform, factor, delta, rows2, nbr2, ranges2, mask):
    """:func:`forces_ranges_acc` that also filters the pairs it runs over, as
    :func:`gelgrain._kernels.cells.filter_pairs` would from the same positions: chunk c keeps
    its pairs closer than factor (r_i + r_j) + ``delta`` into ``rows2`` / ``nbr2`` from
    ``ranges[c, 0]`` on, and ``ranges2[c]`` gets their range. One pass instead of a filtering
    and a force pass over the shorter list (FIRE's two-level list at each filtering). The
    forces are those over the kept pairs (the others contribute zeros, as they are beyond the
    cutoff), the energy too up to rounding (its sum pairs the terms differently). A
    non-empty ``mask`` (N + G,) uint8 leaves out, forces and all, the pairs with a particle
    flagged in it (FIRE's escaped particles, :mod:`gelgrain._kernels.escape`)."""
    nchunk = ranges.shape[0]
    ech = np.zeros(nchunk)
    tab = _pair_table(kmat, kamat, rcmat, shift)
    ns = np.uint64(kmat.shape[0])
    masked = mask.shape[0] > 0
    for c in prange(nchunk):
        plo = ranges[c, 0]
        phi = ranges[c, 1]
        mid = _head_end(c, splits[c], plo, phi)
        # the head's pairs into the chunk's buffer, then the others into f (force_range)
        e, q = _filter_into(xd, species, ns, tab, rows, nbr, plo, mid,
                            fbuf[c - 1] if c > 0 else f, k_uniform, factor, delta, rows2,
                            nbr2, plo, masked, mask)
        e2, q = _filter_into(xd, species, ns, tab, rows, nbr, mid, phi, f, k_uniform, factor,
                             delta, rows2, nbr2, q, masked, mask)
        ech[c] = e + e2
        ranges2[c, 0] = ranges[c, 0]
        ranges2[c, 1] = q
    return _serial_sum(ech)


forces_filter_acc, forces_filter_acc_serial = parallel_and_serial(forces_filter_acc)


@njit(**NJIT)
def _filter_into(xd, species, ns, tab, rows, nbr, plo, phi, fb, k_uniform, factor, delta, rows2,
                 nbr2, qlo, masked, mask):
    """Pairs plo..phi of :func:`forces_filter_acc` into the force rows ``fb``, the kept ones
    written from slot ``qlo`` on; returns (energy, end slot)."""
    # literal flags at every call (see _pair_loop)
    if k_uniform > 0.0:
        if masked:
            return _pair_loop(False, True, xd, k_uniform, species, ns, tab, rows, nbr, plo, phi,
                              fb, factor, delta, rows2, nbr2, qlo, True, mask)
        return _pair_loop(False, True, xd, k_uniform, species, ns, tab, rows, nbr, plo, phi,
                          fb, factor, delta, rows2, nbr2, qlo, False, mask)
    if masked:
        return _pair_loop(True, True, xd, 1.0, species, ns, tab, rows, nbr, plo, phi, fb,
                          factor, delta, rows2, nbr2, qlo, True, mask)
    return _pair_loop(True, True, xd, 1.0, species, ns, tab, rows, nbr, plo, phi, fb, factor,
                      delta, rows2, nbr2, qlo, False, mask)


@njit(**NJIT_PAR)
def chunk_reach(nbr, ranges, bounds, n):
    """(C, 4) rows that each force chunk's second particles reach: for chunk c (pairs
    ``ranges[c, 0]..ranges[c, 1]`` of ``nbr``, first particles ``bounds[c]..bounds[c + 1]``),
    real rows ``reach[c, 0]..reach[c, 1]`` (from its first row, or its smallest second
    particle if lower, to its largest + 1) and ghosts ``reach[c, 2]..reach[c, 3]`` (ghost
    numbers, rows n + g; an empty range if none). FIRE passes each chunk's head pairs
    (:func:`chunk_heads`, :func:`head_ranges`): chunk c > 0 adds its head's forces into its
    own buffer only there (:func:`forces_ranges_acc`), and FIRE keeps only those rows zeroed
    and reads only those, so the buffers cost O(N^(2/3)) per chunk and step, not O(C N), and
    their other pages are never touched."""
    nchunk = ranges.shape[0]
    reach = np.empty((nchunk, 4), np.int64)
    for c in prange(nchunk):
        rlo = bounds[c]
        rhi = bounds[c]
        glo = np.int64(1) << 62
        ghi = np.int64(0)
        for p in range(ranges[c, 0], ranges[c, 1]):
            j = np.int64(nbr[p])
            if j < n:
                rlo = min(rlo, j)
                rhi = max(rhi, j + 1)
            else:
                glo = min(glo, j - n)
                ghi = max(ghi, j - n + 1)
        reach[c, 0] = rlo
        reach[c, 1] = rhi
        reach[c, 2] = min(glo, ghi)
        reach[c, 3] = ghi
    return reach


@njit(**NJIT)
def pair_ranges(start, bounds):
    """(C, 2) first and end pair of each force chunk of a CSR list: ``start[bounds[c]]``,
    ``start[bounds[c + 1]]``."""
    nchunk = bounds.shape[0] - 1
    r = np.empty((nchunk, 2), np.int64)
    for c in range(nchunk):
        r[c, 0] = start[bounds[c]]
        r[c, 1] = start[bounds[c + 1]]
    return r
