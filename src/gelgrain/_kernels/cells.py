"""Cell lists and Verlet neighbour lists in a triclinic periodic box.

A neighbour list is stored in CSR form: ``start`` (N + 1), ``nbr`` (M) and ``code`` (M, int8).
``code`` encodes the periodic image of the neighbour, k = 9 (ix + 1) + 3 (iy + 1) + (iz + 1) with
ix, iy, iz in {-1, 0, 1}: the pair vector is ``pos[j] + h @ (ix, iy, iz) - pos[i]``. Because the
image is stored, the inner force loop needs no minimum-image arithmetic, and the same list stays
valid while the box deforms (the 27 shift vectors are recomputed from the current ``h``).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .._config import NJIT, NJIT_NP, NJIT_PAR, U1, U2, U3, U4
from .prefetch import PAIR_AHEAD, prefetch


@njit(**NJIT)
def box_volume(h):
    """Volume of the box ``h`` (3, 3; box vectors as columns) [length^3]."""
    a1 = np.ascontiguousarray(h[:, 0])
    a2 = np.ascontiguousarray(h[:, 1])
    a3 = np.ascontiguousarray(h[:, 2])
    return abs(np.dot(a1, np.cross(a2, a3)))


@njit(**NJIT)
def perpendicular_widths(h):
    """Distances between opposite faces of the box ``h`` (3, 3), as an array (3,)."""
    a1 = np.ascontiguousarray(h[:, 0])
    a2 = np.ascontiguousarray(h[:, 1])
    a3 = np.ascontiguousarray(h[:, 2])
    vol = box_volume(h)
    w = np.empty(3)
    w[0] = vol / np.linalg.norm(np.cross(a2, a3))
    w[1] = vol / np.linalg.norm(np.cross(a3, a1))
    w[2] = vol / np.linalg.norm(np.cross(a1, a2))
    return w


@njit(**NJIT)
def half_pairs_estimate(xd, n, h, factor, skin):
    """The expected length of the half list of rows 0..n of ``xd`` (N, 4: positions, radii)
    in the box ``h`` (3, 3): N/2 rho (4 pi / 3) <s^3>, s = factor (r_i + r_j) + skin the pair
    cutoff [length] and rho = N / V the number density [1 / length^3], <s^3> over
    independent pairs of radii (from the radii's first three moments). That is the count of
    an ideal gas, and within a few per cent of a relaxed packing's (whose shell out to
    s ~ 1.3 diameters holds on average as many grains as the bulk density gives: 5.8 half
    pairs per grain at phi = 0.66, the list's 5.82). A capacity hint for the first build
    (:func:`build_sorted_half` makes a counting pass when its hint is too small)."""
    if n < 2:
        return 0
    m1 = 0.0
    m2 = 0.0
    m3 = 0.0
    for i in range(n):
        r = xd[i, 3]
        m1 += r
        m2 += r * r
        m3 += r * r * r
    m1 /= n
    m2 /= n
    m3 /= n
    # (a + b) of two independent radii: moments 1, 2, 3
    s1 = 2.0 * m1
    s2 = 2.0 * m2 + 2.0 * m1 * m1
    s3 = 2.0 * m3 + 6.0 * m1 * m2
    c = skin
    f = factor
    es3 = c ** 3 + 3.0 * c * c * f * s1 + 3.0 * c * f * f * s2 + f ** 3 * s3
    return np.int64(0.5 * n * (n / box_volume(h)) * (4.0 * np.pi / 3.0) * es3)


@njit(**NJIT)
def shift_table(h):
    """The 27 image shift vectors h @ (ix, iy, iz), indexed by the image code, shape (27, 3)."""
    t = np.empty((27, 3))
    for ix in range(-1, 2):
        for iy in range(-1, 2):
            for iz in range(-1, 2):
                k = 9 * (ix + 1) + 3 * (iy + 1) + (iz + 1)
                for a in range(3):
                    t[k, a] = h[a, 0] * ix + h[a, 1] * iy + h[a, 2] * iz
    return t


@njit(**NJIT)
def _stable_order(cell, counts):
    """Counting sort: ``counts[c + 1]`` (particles in cell c) becomes the prefix sum (cell c
    holds places counts[c]..counts[c + 1]); returns ``order`` (old index of each place),
    stable within a cell."""
    n = cell.shape[0]
    for c in range(counts.shape[0] - 1):
        counts[c + 1] += counts[c]
    fill = counts[:-1].copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        order[fill[cell[i]]] = i
        fill[cell[i]] += 1
    return order


@njit(**NJIT)
def _bin_particles(pos, h, nc):
    """Cell index of every particle and a counting sort of the particles by cell."""
    n = pos.shape[0]
    hinv = np.linalg.inv(h)
    cell = np.empty(n, np.int64)
    ncell = nc[0] * nc[1] * nc[2]
    counts = np.zeros(ncell + 1, np.int64)
    n0, n1, n2 = nc[0], nc[1], nc[2]
    for i in range(n):
        x, y, z = pos[i, 0], pos[i, 1], pos[i, 2]
        s0 = hinv[0, 0] * x + hinv[0, 1] * y + hinv[0, 2] * z
        s1 = hinv[1, 0] * x + hinv[1, 1] * y + hinv[1, 2] * z
        s2 = hinv[2, 0] * x + hinv[2, 1] * y + hinv[2, 2] * z
        c = cell_index(s0, s1, s2, n0, n1, n2)
        cell[i] = c
        counts[c + 1] += 1
    order = _stable_order(cell, counts)
    return cell, counts, order


@njit(**NJIT)
def _pair_cut2(di, dj, factor, skin):
    c = 0.5 * (di + dj) * factor + skin
    return c * c


@njit(**NJIT_PAR)
def _cell_pass(pos, diam, h, nc, cell, cstart, order, factor, skin, half, start, nbr, code, fill):
    """Count (``fill`` False) or store (``fill`` True) the neighbours of every particle."""
    n = pos.shape[0]
    t = shift_table(h)
    for i in prange(n):
        ci = cell[i]
        cz = ci % nc[2]
        cy = (ci // nc[2]) % nc[1]
        cx = ci // (nc[1] * nc[2])
        xi = pos[i, 0]
        yi = pos[i, 1]
        zi = pos[i, 2]
        di = diam[i]
        cnt = 0
        p = start[i]
        for ox in range(-1, 2):
            jx = cx + ox
            ix = 0
            if jx < 0:
                jx += nc[0]
                ix = -1
            elif jx >= nc[0]:
                jx -= nc[0]
                ix = 1
            for oy in range(-1, 2):
                jy = cy + oy
                iy = 0
                if jy < 0:
                    jy += nc[1]
                    iy = -1
                elif jy >= nc[1]:
                    jy -= nc[1]
                    iy = 1
                for oz in range(-1, 2):
                    jz = cz + oz
                    iz = 0
                    if jz < 0:
                        jz += nc[2]
                        iz = -1
                    elif jz >= nc[2]:
                        jz -= nc[2]
                        iz = 1
                    k = 9 * (ix + 1) + 3 * (iy + 1) + (iz + 1)
                    cj = (jx * nc[1] + jy) * nc[2] + jz
                    for q in range(cstart[cj], cstart[cj + 1]):
                        j = order[q]
                        if half:
                            if j <= i:
                                continue
                        elif j == i:
                            continue
                        dx = pos[j, 0] + t[k, 0] - xi
                        dy = pos[j, 1] + t[k, 1] - yi
                        dz = pos[j, 2] + t[k, 2] - zi
                        if dx * dx + dy * dy + dz * dz < _pair_cut2(di, diam[j], factor, skin):
                            if fill:
                                nbr[p] = j
                                code[p] = k
                                p += 1
                            else:
                                cnt += 1
        if not fill:
            start[i + 1] = cnt


@njit(**NJIT_PAR)
def _brute_pass(pos, diam, h, factor, skin, half, start, nbr, code, fill):
    """Same as :func:`_cell_pass` by an all-pairs search (boxes with fewer than 3 cells)."""
    n = pos.shape[0]
    hinv = np.linalg.inv(h)
    t = shift_table(h)
    for i in prange(n):
        cnt = 0
        p = start[i]
        for j in range(n):
            if half:
                if j <= i:
                    continue
            elif j == i:
                continue
            m = np.empty(3, np.int64)
            for a in range(3):
                ds = 0.0
                for b in range(3):
                    ds += hinv[a, b] * (pos[j, b] - pos[i, b])
                m[a] = -np.int64(np.rint(ds))
                if m[a] > 1:
                    m[a] = 1
                elif m[a] < -1:
                    m[a] = -1
            k = 9 * (m[0] + 1) + 3 * (m[1] + 1) + (m[2] + 1)
            dx = pos[j, 0] + t[k, 0] - pos[i, 0]
            dy = pos[j, 1] + t[k, 1] - pos[i, 1]
            dz = pos[j, 2] + t[k, 2] - pos[i, 2]
            if dx * dx + dy * dy + dz * dz < _pair_cut2(diam[i], diam[j], factor, skin):
                if fill:
                    nbr[p] = j
                    code[p] = k
                    p += 1
                else:
                    cnt += 1
        if not fill:
            start[i + 1] = cnt


@njit(**NJIT)
def build_list(pos, diam, h, factor, skin, half):
    """Build a CSR neighbour list of all pairs with r < factor (d_i + d_j)/2 + skin.

    ``pos`` must already be wrapped into the box. Returns ``(start, nbr, code, status)``; status
    is 2 when the largest cutoff exceeds half of a perpendicular box width.
    """
    # bool(half): a kernel's constant ``True`` (numba types it as a literal) and a Python
    # bool compile the list's passes once, not once each (only this wrapper compiles twice)
    return _build_list(pos, diam, h, factor, skin, bool(half))


@njit(**NJIT)
def _build_list(pos, diam, h, factor, skin, half):
    """:func:`build_list` (``half`` a bool, not a literal)."""
    n = pos.shape[0]
    rmax = factor * np.max(diam) + skin
    w = perpendicular_widths(h)
    start = np.zeros(n + 1, np.int64)
    if rmax >= 0.5 * np.min(w):
        return start, np.empty(0, np.int64), np.empty(0, np.int8), 2
    nc = np.empty(3, np.int64)
    for a in range(3):
        nc[a] = max(1, np.int64(np.floor(w[a] / rmax)))
    dummy_i = np.empty(0, np.int64)
    dummy_c = np.empty(0, np.int8)
    use_cells = nc[0] >= 3 and nc[1] >= 3 and nc[2] >= 3
    if use_cells:
        cell, cstart, order = _bin_particles(pos, h, nc)
        _cell_pass(pos, diam, h, nc, cell, cstart, order, factor, skin, half, start, dummy_i,
                   dummy_c, False)
    else:
        _brute_pass(pos, diam, h, factor, skin, half, start, dummy_i, dummy_c, False)
    for i in range(n):
        start[i + 1] += start[i]
    m = start[n]
    nbr = np.empty(m, np.int64)
    code = np.empty(m, np.int8)
    if use_cells:
        _cell_pass(pos, diam, h, nc, cell, cstart, order, factor, skin, half, start, nbr, code,
                   True)
    else:
        _brute_pass(pos, diam, h, factor, skin, half, start, nbr, code, True)
    return start, nbr, code, 0


@njit(**NJIT)
def top_two(d2, best, second):
    """The two largest of ``best >= second`` and ``d2``, as (largest, second largest)."""
    if d2 > second:
        if d2 > best:
            return d2, best
        return best, d2
    return best, second


@njit(**NJIT)
def pair_bound2(part):
    """(u_1 + u_2)^2 from per-chunk (largest, second largest) squared displacements: u_1, u_2
    the two largest displacements of all particles. A pair i != j that was farther apart than
    its cutoff + skin at the last rebuild is still outside its cutoff while u_i + u_j <=
    u_1 + u_2 < skin, so this rebuild test is exact and less strict than 2 u_1 < skin (one
    fast rattler no longer forces rebuilds on its own)."""
    b1 = 0.0
    b2 = 0.0
    for c in range(part.shape[0]):
        for k in range(2):
            b1, b2 = top_two(part[c, k], b1, b2)
    u = np.sqrt(b1) + np.sqrt(b2)
    return u * u


@njit(**NJIT_PAR)
def pair_displacement_bound2(pos, ref):
    """(u_1 + u_2)^2 for the two largest displacements between ``pos`` and ``ref`` (N, 3): a
    Verlet list with skin ``skin`` stays valid while this is below skin^2 (see
    :func:`pair_bound2`)."""
    n = pos.shape[0]
    nchunk = 64
    part = np.zeros((nchunk, 2))
    for c in prange(nchunk):
        best = 0.0
        second = 0.0
        for i in range(c * n // nchunk, (c + 1) * n // nchunk):
            dx = pos[i, 0] - ref[i, 0]
            dy = pos[i, 1] - ref[i, 1]
            dz = pos[i, 2] - ref[i, 2]
            d2 = dx * dx + dy * dy + dz * dz
            best, second = top_two(d2, best, second)
        part[c, 0] = best
        part[c, 1] = second
    return pair_bound2(part)


@njit(**NJIT)
def spatial_order(pos, h, cell_size):
    """A permutation of the particles sorted by cell (x-major), for memory locality."""
    w = perpendicular_widths(h)
    nc = np.empty(3, np.int64)
    for a in range(3):
        nc[a] = max(1, np.int64(np.floor(w[a] / cell_size)))
    _, _, order = _bin_particles(pos, h, nc)
    return order


@njit(**NJIT)
def list_to_pairs(start, nbr, code):
    """Expand a CSR list to pair arrays ``(i, j, image)`` with image (M, 3) int64."""
    m = nbr.shape[0]
    img = np.empty((m, 3), np.int64)
    for p in range(m):
        c = np.int64(code[p])
        img[p, 0] = c // 9 - 1
        img[p, 1] = (c // 3) % 3 - 1
        img[p, 2] = c % 3 - 1
    return pair_rows(start).astype(np.int64), nbr.copy(), img


# ------------------------------------------------------------------------------------------
# Sorted half-shell lists (FIRE / overdamped engine).
#
# The engine renumbers the particles in cell order at every rebuild (so particle indices and
# memory follow space), then lists every pair once with a 13 + 1 cell half-shell stencil. A
# row of particle i holds first the pairs without a periodic shift (image code 13: the same
# cell or a neighbour cell that does not wrap), then the shifted ones, from ``mid[i]`` on; the
# force loop over the first part needs no shift look-up. Each row depends only on the
# positions, so the list is the same for any thread count. The row of i may hold j < i (the
# pair's owner is the particle in the lower cell of the stencil), so unlike ``build_list(...,
# half=True)`` it is not an i < j list; Newton-3 force kernels do not care.

IMAGE_NONE = 13  # image code of the zero shift


@njit(**NJIT)
def cell_grid(h, rmax):
    """Cells per box vector (3,) int64 with every cell at least ``rmax`` wide."""
    w = perpendicular_widths(h)
    nc = np.empty(3, np.int64)
    for a in range(3):
        nc[a] = max(1, np.int64(np.floor(w[a] / rmax)))
    return nc


@njit(**NJIT)
def cell_index(s0, s1, s2, n0, n1, n2):
    """Cell (x-major, z fastest) of fractional coordinates (s0, s1, s2) in [-1/2, 1/2) on an
    n0 x n1 x n2 grid (clamped: rounding at the faces stays inside)."""
    c0 = min(max(np.int64(np.floor((s0 + 0.5) * n0)), 0), n0 - 1)
    c1 = min(max(np.int64(np.floor((s1 + 0.5) * n1)), 0), n1 - 1)
    c2 = min(max(np.int64(np.floor((s2 + 0.5) * n2)), 0), n2 - 1)
    return (c0 * n1 + c1) * n2 + c2


@njit(**NJIT)
def _wrap_cell(j, n):
    """Cell index ``j`` (one step outside 0..n-1 at most) wrapped, with its image -1, 0, 1."""
    if j < 0:
        return j + n, -1
    if j >= n:
        return j - n, 1
    return j, 0


@njit(**NJIT_NP)
def _stencil_ranges(ci, nc, cstart, rlo, rhi, rcode, tl, th, tk):
    """The forward half shell of cell ``ci`` as particle ranges: cells adjacent in z are
    adjacent in the cell order, so the 13 forward cells make 5 ranges away from the z faces
    ((0, 0, 1) joined to the own cell by the caller, (0, 1, -1..1), (1, -1..1, -1..1)).

    Fills ``rlo``, ``rhi`` (particle index ranges) and ``rcode`` (image codes), unshifted
    first; returns ``(n_ranges, n_plain, a_joined)``, ``a_joined`` true when the (0, 0, 1) cell
    is unshifted and left to the caller (range ``cstart[ci + 1]..cstart[ci + 2]``). ``tl``,
    ``th``, ``tk`` (16,) are scratch (the caller's, so that no array is allocated per cell).
    Numpy's error model, as the other per-cell and per-particle helpers (n1, n2 > 0: no
    ZeroDivisionError branch is needed).
    """
    n0 = nc[0]
    n1 = nc[1]
    n2 = nc[2]
    cz = ci % n2
    cy = (ci // n2) % n1
    cx = ci // (n1 * n2)
    # pieces (tl, th, tk): (first cell, last cell, code), at most 2 per group of 3 z-cells
    m = 0
    a_joined = cz + 1 < n2
    for g in range(5):
        if g == 0:
            ox, oy, z0, z1 = 0, 0, 1, 1
        elif g == 1:
            ox, oy, z0, z1 = 0, 1, -1, 1
        else:
            ox, oy, z0, z1 = 1, g - 3, -1, 1
        if g == 0 and a_joined:
            continue
        jx, ix = _wrap_cell(cx + ox, n0)
        jy, iy = _wrap_cell(cy + oy, n1)
        base = (jx * n1 + jy) * n2
        prev_jz = -2
        prev_iz = -2
        for oz in range(z0, z1 + 1):
            jz, iz = _wrap_cell(cz + oz, n2)
            if m > 0 and jz == prev_jz + 1 and iz == prev_iz:
                th[m - 1] = base + jz
            else:
                tl[m] = base + jz
                th[m] = base + jz
                tk[m] = 9 * (ix + 1) + 3 * (iy + 1) + (iz + 1)
                m += 1
            prev_jz = jz
            prev_iz = iz
    r = 0
    for shifted in range(2):
        for q in range(m):
            if (tk[q] != IMAGE_NONE) == (shifted == 1):
                rlo[r] = cstart[tl[q]]
                rhi[r] = cstart[th[q] + 1]
                rcode[r] = tk[q]
                r += 1
        if shifted == 0:
            nplain = r
    return r, nplain, a_joined


@njit(**NJIT)
def _candidate_buffers(nb):
    """Buffers of :func:`_shell_rows` for ``nb`` candidates: x, y, z, radius, index, image
    code, pair flag."""
    return (np.empty(nb), np.empty(nb), np.empty(nb), np.empty(nb), np.empty(nb, np.int32),
            np.empty(nb, np.int8), np.empty(nb, np.uint64))


@njit(**NJIT_NP)
def _gather_candidates(x, t, nr, nplain, rlo, rhi, rcode, bx, by, bz, br, bj, bk):
    """Copy the stencil ranges' particles (positions shifted by their image, radii, indices,
    image codes) into the contiguous candidate buffers; returns (count, unshifted count)."""
    m = 0
    mplain = 0
    for q in range(nr):
        if q == nplain:
            mplain = m
        k = rcode[q]
        sx = t[k, 0]
        sy = t[k, 1]
        sz = t[k, 2]
        for j in range(np.uint64(rlo[q]), np.uint64(rhi[q])):
            c = U4 * j
            bx[m] = x[c] + sx
            by[m] = x[c + U1] + sy
            bz[m] = x[c + U2] + sz
            br[m] = x[c + U3]
            bj[m] = j
            bk[m] = k
            m += 1
    if nplain == nr:
        mplain = m
    return m, mplain


@njit(**NJIT_NP)
def _shell_rows(xd, t, nc, cstart, factor, skin, c_lo, c_hi, start, mid, nbr, code, p0, cap):
    """Scan cells c_lo..c_hi: write the rows of their particles from slot ``p0`` on.

    The candidates of a cell (the ranges of :func:`_stencil_ranges`, the same for all its
    particles) are first copied into contiguous buffers, shifted by their image; then for
    each particle one loop LLVM vectorises tests them all (flags), and a second writes the
    pairs. Every candidate is written to slot ``min(p, cap)`` and ``p`` advances when it is a
    pair (no data-dependent branch), so slot ``cap`` must exist and is scratch; the count goes
    on past ``cap``, so the return value is the slot after the last pair whether or not all
    fitted (a counting pass passes ``cap = p0``, a single scratch slot). Indices are
    unsigned (no wrap-around code in the loops).
    ``start[i]`` and ``mid[i]`` are set for every particle of the cells.
    """
    x = xd.reshape(xd.shape[0] * 4)
    rlo = np.empty(16, np.int64)
    rhi = np.empty(16, np.int64)
    rcode = np.empty(16, np.int64)
    tl = np.empty(16, np.int64)
    th = np.empty(16, np.int64)
    tk = np.empty(16, np.int64)
    nb = 256
    bx, by, bz, br, bj, bk, flag = _candidate_buffers(nb)
    ucap = np.uint64(cap)
    p = np.uint64(p0)
    for ci in range(c_lo, c_hi):
        nr, nplain, a_joined = _stencil_ranges(ci, nc, cstart, rlo, rhi, rcode, tl, th, tk)
        need = 0
        for q in range(nr):
            need += rhi[q] - rlo[q]
        if need > nb:
            nb = 2 * need
            bx, by, bz, br, bj, bk, flag = _candidate_buffers(nb)
        if nr > 0 and cstart[ci + 1] > cstart[ci]:
            m, mplain = _gather_candidates(x, t, nr, nplain, rlo, rhi, rcode, bx, by, bz, br,
                                           bj, bk)
        else:
            m, mplain = 0, 0
        um = np.uint64(m)
        ump = np.uint64(mplain)
        a1 = cstart[ci + 2] if a_joined else cstart[ci + 1]
        for i in range(np.uint64(cstart[ci]), np.uint64(cstart[ci + 1])):
            b = U4 * i
            xi = x[b]
            yi = x[b + U1]
            zi = x[b + U2]
            ri = x[b + U3]
            start[i] = p
            # own cell j > i (and the (0, 0, 1) cell when unshifted), no shift
            for j in range(i + U1, np.uint64(a1)):
                c = U4 * j
                dx = x[c] - xi
                dy = x[c + U1] - yi
                dz = x[c + U2] - zi
                cut = factor * (ri + x[c + U3]) + skin
                w = min(p, ucap)  # branch-free: slot ``cap`` is scratch
                nbr[w] = j
                p += np.uint64(dx * dx + dy * dy + dz * dz < cut * cut)
            # the cell's candidates: test all (vectorised), then write the pairs
            for q in range(um):
                dx = bx[q] - xi
                dy = by[q] - yi
                dz = bz[q] - zi
                cut = factor * (ri + br[q]) + skin
                flag[q] = np.uint64(dx * dx + dy * dy + dz * dz < cut * cut)
            # unshifted: codes stay IMAGE_NONE (``code`` is filled with it)
            for q in range(ump):
                w = min(p, ucap)
                nbr[w] = bj[q]
                p += flag[q]
            mid[i] = p
            for q in range(ump, um):
                w = min(p, ucap)
                nbr[w] = bj[q]
                code[w] = bk[q]
                p += flag[q]
            # the free slot may hold a rejected shifted candidate's code: reset it for the
            # next row's unshifted pairs
            code[min(p, ucap)] = IMAGE_NONE
    return np.int64(p)


@njit(**NJIT_PAR)
def _shell_chunks(xd, t, nc, cstart, factor, skin, cb, off, caps, start, mid, nbr, code,
                  used):
    """Run :func:`_shell_rows` on every cell chunk ``cb[c]..cb[c+1]`` into its slot range."""
    nch = cb.shape[0] - 1
    for c in prange(nch):
        used[c] = _shell_rows(xd, t, nc, cstart, factor, skin, cb[c], cb[c + 1], start, mid,
                              nbr, code, off[c], off[c] + caps[c]) - off[c]


@njit(**NJIT)
def build_sorted_half(xd, h, nc, cstart, factor, skin, cap_hint):
    """Half-shell list of particles already sorted by cell (``cstart`` from the counting sort
    of :func:`_bin_particles`, or of FIRE's rebuild, :func:`gelgrain._kernels.fire._resort_build`).

    ``xd`` (N, 4) holds wrapped positions and radii; pairs with r < factor (r_i + r_j) + skin
    are listed once. Needs at least 3 cells per direction. One pass when ``cap_hint`` (e.g.
    1.1 times the previous list length) is large enough, else a counting pass first.

    Returns ``(start (N+1,), mid (N,), nbr (M,) int32, code (M,) int8)``.
    """
    n = xd.shape[0]
    t = shift_table(h)
    ncell = nc[0] * nc[1] * nc[2]
    nch = min(64, ncell)
    cb = np.empty(nch + 1, np.int64)
    for c in range(nch + 1):
        cb[c] = (ncell * c) // nch
    start = np.empty(n + 1, np.int64)
    mid = np.empty(n, np.int64)
    used = np.zeros(nch, np.int64)
    off = np.zeros(nch, np.int64)
    caps = np.zeros(nch, np.int64)
    scratch_n = np.empty(nch, np.int32)
    scratch_c = np.empty(nch, np.int8)
    if cap_hint > 0:
        # capacity split by particle count, plus slack per chunk
        tot = 0
        for c in range(nch):
            npart = cstart[cb[c + 1]] - cstart[cb[c]]
            caps[c] = (cap_hint * npart) // max(n, 1) + 64
            off[c] = tot
            tot += caps[c] + 1  # + the scratch slot of _shell_rows
        nbr = np.empty(tot, np.int32)
        code = np.full(tot, IMAGE_NONE, np.int8)
        _shell_chunks(xd, t, nc, cstart, factor, skin, cb, off, caps, start, mid, nbr, code,
                      used)
        ok = True
        for c in range(nch):
            if used[c] > caps[c]:
                ok = False
        if not ok:
            cap_hint = 0
    if cap_hint <= 0:
        # counting pass: chunk c writes only into its scratch slot c
        for c in range(nch):
            off[c] = c
            caps[c] = 0
        _shell_chunks(xd, t, nc, cstart, factor, skin, cb, off, caps, start, mid, scratch_n,
                      scratch_c, used)
        tot = 0
        for c in range(nch):
            caps[c] = used[c]
            off[c] = tot
            tot += used[c] + 1
        nbr = np.empty(tot, np.int32)
        code = np.full(tot, IMAGE_NONE, np.int8)
        _shell_chunks(xd, t, nc, cstart, factor, skin, cb, off, caps, start, mid, nbr, code,
                      used)
    # compact the chunk ranges (destinations never pass their sources)
    dest = 0
    for c in range(nch):
        shift = off[c] - dest
        if shift != 0:
            for q in range(used[c]):
                nbr[dest + q] = nbr[off[c] + q]
                code[dest + q] = code[off[c] + q]
            for i in range(cstart[cb[c]], cstart[cb[c + 1]]):
                start[i] -= shift
                mid[i] -= shift
        dest += used[c]
    start[n] = dest
    # views (no copy: the 10% slack of cap_hint is cheaper than new pages to fault in)
    return start, mid, nbr[:dest], code[:dest]


@njit(**NJIT)
def split_rows(start, nbr, code):
    """Reorder each row of a CSR list so that unshifted pairs (code 13) come first.

    Returns ``(mid, nbr (int32), code)`` in the layout of :func:`build_sorted_half`; used for
    boxes with fewer than 3 cells per direction, where the list comes from :func:`build_list`.
    """
    n = start.shape[0] - 1
    m = nbr.shape[0]
    nb = np.empty(m, np.int32)
    cd = np.empty(m, np.int8)
    mid = np.empty(n, np.int64)
    for i in range(n):
        p = start[i]
        for q in range(start[i], start[i + 1]):
            if code[q] == IMAGE_NONE:
                nb[p] = nbr[q]
                cd[p] = code[q]
                p += 1
        mid[i] = p
        for q in range(start[i], start[i + 1]):
            if code[q] != IMAGE_NONE:
                nb[p] = nbr[q]
                cd[p] = code[q]
                p += 1
    return mid, nb, cd


@njit(**NJIT)
def ghost_rows(n, start, mid, nbr, code, t):
    """Turn a split list's boundary-crossing pairs into pairs with ghost particles.

    The shifted entries p of row i (``mid[i] <= p < start[i + 1]``, image code ``code[p]``)
    point at the periodic images of their particles ``nbr[p]``; each distinct image (source,
    code) gets one ghost ``g``, shared by all the entries that see it: ``nbr[p]`` becomes
    ``n + g``, the ghost's source is ``gsrc[g]`` and its shift ``gshift[g] = t[code[p]]``, so
    that a ghost at ``x[gsrc[g]] + gshift[g]`` stands for the image. The force kernels then
    need no shift look-ups. Ghosts are numbered by source (then by first use in row order),
    so a particle's ghosts are consecutive (FIRE's dot pass,
    :func:`gelgrain._kernels.fire._half_kick_dots`, folds them per chunk of sources, in a
    fixed order). One ghost per image,
    not per pair, makes about 3x fewer ghost rows to move and fold every step. Returns
    ``(nbr (M,) int32, gsrc (G,) int64, gshift (G, 3))``, ``nbr`` changed in place; rows
    keep their order and ``start``.
    """
    cnt = np.zeros(n + 1, np.int64)
    for i in range(n):
        for p in range(mid[i], start[i + 1]):
            cnt[nbr[p] + 1] += 1
    for j in range(n):
        cnt[j + 1] += cnt[j]
    ns = cnt[n]
    # the shifted entries bucketed by source, in row order
    ent = np.empty(ns, np.int64)
    fill = cnt[:n].copy()
    for i in range(n):
        for p in range(mid[i], start[i + 1]):
            j = nbr[p]
            ent[fill[j]] = p
            fill[j] += 1
    out = nbr  # in place
    gsrc = np.empty(ns, np.int64)
    gshift = np.empty((ns, 3))
    owner = np.full(t.shape[0], -1, np.int64)  # source whose ghost of code k is gid[k]
    gid = np.zeros(t.shape[0], np.int64)
    g = 0
    for j in range(n):
        for e in range(cnt[j], cnt[j + 1]):
            p = ent[e]
            k = code[p]
            if owner[k] != j:
                owner[k] = j
                gid[k] = g
                gsrc[g] = j
                gshift[g, 0] = t[k, 0]
                gshift[g, 1] = t[k, 1]
                gshift[g, 2] = t[k, 2]
                g += 1
            out[p] = n + gid[k]
    return out, gsrc[:g].copy(), gshift[:g].copy()


@njit(**NJIT)
def pair_rows(start):
    """The row (first particle) of every entry of a CSR list: ``rows[p] = i`` for
    ``start[i] <= p < start[i + 1]``, int32 (M,). The force kernels loop over the pairs with it
    (one flat loop instead of one per row, see :mod:`gelgrain._kernels.pair`). Built as a
    prefix sum of row-start marks (no loop per row: rows are short, their ends mispredict)."""
    n = start.shape[0] - 1
    m = start[n]
    rows = np.zeros(m, np.int32)
    for i in range(1, n):
        if start[i] < m:
            rows[start[i]] += 1
    acc = np.int32(0)
    for p in range(m):
        acc += rows[p]
        rows[p] = acc
    return rows


@njit(**NJIT_NP)
def _filter_range(x, rows, nbr, factor, delta, plo, phi, rows2, nbr2):
    """Pairs plo..phi of :func:`filter_pairs`, compacted into rows2, nbr2 from plo on;
    returns their number."""
    q = np.uint64(plo)
    last = np.uint64(phi - 1)
    ahead = np.uint64(PAIR_AHEAD)
    for p in range(np.uint64(plo), np.uint64(phi)):
        # the second particle of the pair PAIR_AHEAD entries on (see .prefetch)
        prefetch(x, U4 * np.uint64(nbr[min(p + ahead, last)]))
        i = np.uint64(rows[p])
        j = np.uint64(nbr[p])
        a = U4 * i
        b = U4 * j
        dx = x[b] - x[a]
        dy = x[b + U1] - x[a + U1]
        dz = x[b + U2] - x[a + U2]
        c = factor * (x[a + U3] + x[b + U3]) + delta
        rows2[q] = rows[p]
        nbr2[q] = nbr[p]
        q += U1 if dx * dx + dy * dy + dz * dz < c * c else np.uint64(0)
    return np.int64(q) - plo


@njit(**NJIT_PAR)
def filter_pairs(xd, start, rows, nbr, factor, delta, bounds, rows2, nbr2, ranges):
    """The pairs of a ghost-row list (``start`` (N + 1,), ``rows``, ``nbr`` (M,), positions
    and radii ``xd`` (N + G, 4)) closer than factor (r_i + r_j) + ``delta`` now, in their
    order, per force chunk: chunk c (rows ``bounds[c]`` .. ``bounds[c + 1]``,
    :func:`gelgrain._kernels.pair.chunk_bounds`) keeps its pairs where they were, compacted
    to the front, into ``rows2`` and ``nbr2`` (room for M), and ``ranges[c]`` (C, 2) gets
    their first and end entry (the force kernel's pair ranges,
    :func:`gelgrain._kernels.pair.forces_ranges_acc`; the gaps between chunks are not read).
    Returns the number of pairs kept. Branch-free (every pair is written, the count advances
    by the test), in parallel over the chunks, with no copy to close the gaps.

    The two-level list of FIRE (:func:`gelgrain._kernels.fire.fire_minimize`): with U_o the
    bound (u_1 + u_2) of the displacements since the outer list was built with skin s, at the
    filtering, the inner list stays exact while the bound since the filtering stays below
    min(delta, s - U_o): a pair filtered out was farther than cutoff + delta, a pair not in
    the outer list farther than cutoff + s - U_o."""
    x = xd.reshape(xd.shape[0] * 4)
    nch = bounds.shape[0] - 1
    for c in prange(nch):
        plo = start[bounds[c]]
        k = _filter_range(x, rows, nbr, factor, delta, plo, start[bounds[c + 1]], rows2, nbr2)
        ranges[c, 0] = plo
        ranges[c, 1] = plo + k
    tot = 0
    for c in range(nch):
        tot += ranges[c, 1] - ranges[c, 0]
    return tot
