"""Union-find with periodic image offsets, wrap-vector rank and the Newman-Ziff site sweep.

Every node x stores ``off[x]``, the integer cell offset of x relative to its parent in the
unwrapped embedding of its cluster (Newman & Ziff, PRE 64, 016706, 2001, section on periodic
wrapping; Livraghi et al., J. Chem. Theory Comput. 17, 6759, 2021). An edge (a, b, img) means that
the copy of b in cell ``cell(a) + img`` touches a (pair vector ``r_b + h @ img - r_a``). A union
of two nodes that already share a root closes a loop whose net cell displacement
``w = off(a) + img - off(b)`` is a *wrap vector*; w != 0 means the loop winds around the torus.
The rank of the wrap vectors of a cluster (0..3) is its percolation dimension. Each root keeps an
integer basis (up to 3 independent wrap vectors): independence is tested exactly in integers
(cross product for two vectors, determinant for three).

Arrays: ``parent`` (N,) int64, ``off`` (N, 3) int64, ``size``/``edges``/``minidx``/``rank`` (N,)
int64, ``basis`` (N, 3, 3) int64 (row k = k-th basis vector of that root).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._config import NJIT


@njit(**NJIT)
def _init(n):
    parent = np.arange(n).astype(np.int64)
    off = np.zeros((n, 3), np.int64)
    size = np.ones(n, np.int64)
    edges = np.zeros(n, np.int64)
    minidx = np.arange(n).astype(np.int64)
    rank = np.zeros(n, np.int64)
    basis = np.zeros((n, 3, 3), np.int64)
    return parent, off, size, edges, minidx, rank, basis


@njit(**NJIT)
def _find(parent, off, x, acc):
    """Root of x with path halving; writes cell(x) - cell(root) into ``acc`` (3,)."""
    acc[0] = 0
    acc[1] = 0
    acc[2] = 0
    cur = x
    while parent[cur] != cur:
        p = parent[cur]
        gp = parent[p]
        # off[p] is zero when p is the root, so this is a no-op on the last hop
        off[cur, 0] += off[p, 0]
        off[cur, 1] += off[p, 1]
        off[cur, 2] += off[p, 2]
        parent[cur] = gp
        acc[0] += off[cur, 0]
        acc[1] += off[cur, 1]
        acc[2] += off[cur, 2]
        cur = gp
    return cur


@njit(**NJIT)
def _independent(basis, rank, r, v0, v1, v2):
    """True if (v0, v1, v2) is linearly independent of the first rank[r] rows of basis[r]."""
    k = rank[r]
    if k == 0:
        return v0 != 0 or v1 != 0 or v2 != 0
    if k == 1:
        a0 = basis[r, 0, 0]
        a1 = basis[r, 0, 1]
        a2 = basis[r, 0, 2]
        c0 = a1 * v2 - a2 * v1
        c1 = a2 * v0 - a0 * v2
        c2 = a0 * v1 - a1 * v0
        return c0 != 0 or c1 != 0 or c2 != 0
    if k == 2:
        a0 = basis[r, 0, 0]
        a1 = basis[r, 0, 1]
        a2 = basis[r, 0, 2]
        b0 = basis[r, 1, 0]
        b1 = basis[r, 1, 1]
        b2 = basis[r, 1, 2]
        det = (a0 * (b1 * v2 - b2 * v1) - a1 * (b0 * v2 - b2 * v0) + a2 * (b0 * v1 - b1 * v0))
        return det != 0
    return False


@njit(**NJIT)
def _add_wrap(basis, rank, r, v0, v1, v2):
    if _independent(basis, rank, r, v0, v1, v2):
        k = rank[r]
        basis[r, k, 0] = v0
        basis[r, k, 1] = v1
        basis[r, k, 2] = v2
        rank[r] = k + 1


@njit(**NJIT)
def _union(parent, off, size, edges, minidx, rank, basis, a, b, i0, i1, i2, acc_a, acc_b):
    """Join the sets of a and b through the edge (a, b, img); count the edge. Returns the root."""
    ra = _find(parent, off, a, acc_a)
    rb = _find(parent, off, b, acc_b)
    w0 = acc_a[0] + i0 - acc_b[0]
    w1 = acc_a[1] + i1 - acc_b[1]
    w2 = acc_a[2] + i2 - acc_b[2]
    if ra == rb:
        edges[ra] += 1
        if rank[ra] < 3 and (w0 != 0 or w1 != 0 or w2 != 0):
            _add_wrap(basis, rank, ra, w0, w1, w2)
        return ra
    # w = cell(rb) - cell(ra); attach the smaller tree under the larger one
    if size[ra] < size[rb]:
        ra, rb = rb, ra
        w0 = -w0
        w1 = -w1
        w2 = -w2
    parent[rb] = ra
    off[rb, 0] = w0
    off[rb, 1] = w1
    off[rb, 2] = w2
    size[ra] += size[rb]
    edges[ra] += edges[rb] + 1
    if minidx[rb] < minidx[ra]:
        minidx[ra] = minidx[rb]
    for k in range(rank[rb]):
        if rank[ra] >= 3:
            break
        _add_wrap(basis, rank, ra, basis[rb, k, 0], basis[rb, k, 1], basis[rb, k, 2])
    return ra


@njit(**NJIT)
def label_clusters(n, i, j, img, node_mask):
    """Connected components of the nodes in ``node_mask`` through the edges (i, j, img).

    Edges with an endpoint outside the mask are ignored.

    Returns:
        root (N,) int64: the root of each masked node, -1 for the others;
        offsets (N, 3) int64: cell(x) - cell(root) (unwrapped position r_x + h @ offsets[x]);
        size, edges, minidx, rank (N,) int64 and basis (N, 3, 3) int64, valid at roots.
    """
    parent, off, size, edges, minidx, rank, basis = _init(n)
    acc_a = np.zeros(3, np.int64)
    acc_b = np.zeros(3, np.int64)
    for p in range(i.shape[0]):
        a = i[p]
        b = j[p]
        if node_mask[a] and node_mask[b]:
            _union(parent, off, size, edges, minidx, rank, basis, a, b,
                   img[p, 0], img[p, 1], img[p, 2], acc_a, acc_b)
    root = np.full(n, -1, np.int64)
    offsets = np.zeros((n, 3), np.int64)
    for x in range(n):
        if node_mask[x]:
            r = _find(parent, off, x, acc_a)
            root[x] = r
            offsets[x, 0] = acc_a[0]
            offsets[x, 1] = acc_a[1]
            offsets[x, 2] = acc_a[2]
    return root, offsets, size, edges, minidx, rank, basis


@njit(**NJIT)
def pairs_to_csr(n, i, j, img):
    """Symmetric CSR adjacency from half pairs: (start (N+1,), nbr (2M,), nimg (2M, 3)).

    For a stored neighbour b of a, ``cell(b) = cell(a) + nimg``.
    """
    m = i.shape[0]
    start = np.zeros(n + 1, np.int64)
    for p in range(m):
        start[i[p] + 1] += 1
        start[j[p] + 1] += 1
    for a in range(n):
        start[a + 1] += start[a]
    fill = start[:-1].copy()
    nbr = np.empty(2 * m, np.int64)
    nimg = np.empty((2 * m, 3), np.int64)
    for p in range(m):
        a = i[p]
        b = j[p]
        q = fill[a]
        nbr[q] = b
        nimg[q, 0] = img[p, 0]
        nimg[q, 1] = img[p, 1]
        nimg[q, 2] = img[p, 2]
        fill[a] += 1
        q = fill[b]
        nbr[q] = a
        nimg[q, 0] = -img[p, 0]
        nimg[q, 1] = -img[p, 1]
        nimg[q, 2] = -img[p, 2]
        fill[b] += 1
    return start, nbr, nimg


@njit(**NJIT)
def _snapshot(n, occ, parent, off, size, edges, minidx, rank, acc):
    """Largest cluster among occupied nodes (ties: smallest member index).

    Returns (size, edges, rank, root, max rank over all clusters, number of clusters).
    """
    best = -1
    bsize = 0
    bmin = n
    maxrank = 0
    ncl = 0
    for x in range(n):
        if occ[x] and parent[x] == x:
            ncl += 1
            if rank[x] > maxrank:
                maxrank = rank[x]
            s = size[x]
            if s > bsize or (s == bsize and minidx[x] < bmin):
                best = x
                bsize = s
                bmin = minidx[x]
    if best < 0:
        return 0, 0, 0, -1, 0, 0
    return bsize, edges[best], rank[best], best, maxrank, ncl


@njit(**NJIT)
def newman_ziff(n, start, nbr, nimg, order, snap_k, threshold):
    """Newman-Ziff site addition on a fixed contact network, with the rigid proxy alongside.

    Sites become coated in the sequence ``order`` (a permutation of 0..N-1). After k additions
    the coated set is ``order[:k]``, the same set the direct method gets for round(alpha N) = k.
    A coated site is rigid when it has at least ``threshold`` coated neighbours; since coated
    degrees only grow, the rigid set grows too and is tracked by a second union-find whose
    edges are the coated contacts between rigid sites.

    Args:
        n: number of sites.
        start, nbr, nimg: symmetric CSR adjacency (see :func:`pairs_to_csr`).
        order: (N,) int64 addition order.
        snap_k: (S,) int64 ascending numbers of coated sites at which to record snapshots.
        threshold: rigid when the coated degree >= threshold.

    Returns:
        largest (N+1,) int64: largest connectivity-cluster size after k additions;
        largest_rigid (N+1,) int64: largest rigid-cluster size after k additions;
        snaps (S, 10) int64, per snapshot: [largest size, its edges, its wrap rank, max wrap
        rank of any cluster, number of clusters, largest rigid size, its wrap rank, max rigid wrap
        rank, number of rigid clusters, number of rigid sites];
        snap_axes (S, 2, 3) bool: the largest cluster (0) and largest rigid cluster (1) wrap along
        box axis a (some wrap vector has a nonzero component a).
    """
    parent, off, size, edges, minidx, rank, basis = _init(n)
    rparent, roff, rsize, redges, rminidx, rrank, rbasis = _init(n)
    occ = np.zeros(n, np.bool_)
    rigid = np.zeros(n, np.bool_)
    deg = np.zeros(n, np.int64)
    maxdeg = 0
    for a in range(n):
        if start[a + 1] - start[a] > maxdeg:
            maxdeg = start[a + 1] - start[a]
    newly = np.empty(maxdeg + 1, np.int64)
    acc_a = np.zeros(3, np.int64)
    acc_b = np.zeros(3, np.int64)
    largest = np.zeros(n + 1, np.int64)
    largest_r = np.zeros(n + 1, np.int64)
    ns = snap_k.shape[0]
    snaps = np.zeros((ns, 10), np.int64)
    axes = np.zeros((ns, 2, 3), np.bool_)
    cmax = 0
    rmax = 0
    nrigid = 0
    si = 0
    while si < ns and snap_k[si] == 0:
        si += 1
    for k in range(n):
        s = order[k]
        occ[s] = True
        if cmax < 1:
            cmax = 1
        nnew = 0
        for q in range(start[s], start[s + 1]):
            t = nbr[q]
            if occ[t] and t != s:
                deg[s] += 1
                deg[t] += 1
                r = _union(parent, off, size, edges, minidx, rank, basis, s, t,
                           nimg[q, 0], nimg[q, 1], nimg[q, 2], acc_a, acc_b)
                if size[r] > cmax:
                    cmax = size[r]
                if deg[t] == threshold:
                    newly[nnew] = t
                    nnew += 1
        if deg[s] >= threshold:
            newly[nnew] = s
            nnew += 1
        for u_i in range(nnew):
            u = newly[u_i]
            rigid[u] = True
            nrigid += 1
            if rmax < 1:
                rmax = 1
            for q in range(start[u], start[u + 1]):
                v = nbr[q]
                if rigid[v] and v != u:
                    r = _union(rparent, roff, rsize, redges, rminidx, rrank, rbasis, u, v,
                               nimg[q, 0], nimg[q, 1], nimg[q, 2], acc_a, acc_b)
                    if rsize[r] > rmax:
                        rmax = rsize[r]
        largest[k + 1] = cmax
        largest_r[k + 1] = rmax
        while si < ns and snap_k[si] == k + 1:
            cs, ce, cr, croot, cmr, cn = _snapshot(n, occ, parent, off, size, edges, minidx,
                                                   rank, acc_a)
            rs, _re, rr, rroot, rmr, rn = _snapshot(n, rigid, rparent, roff, rsize, redges,
                                                    rminidx, rrank, acc_a)
            snaps[si, 0] = cs
            snaps[si, 1] = ce
            snaps[si, 2] = cr
            snaps[si, 3] = cmr
            snaps[si, 4] = cn
            snaps[si, 5] = rs
            snaps[si, 6] = rr
            snaps[si, 7] = rmr
            snaps[si, 8] = rn
            snaps[si, 9] = nrigid
            for ax in range(3):
                if croot >= 0:
                    for b in range(rank[croot]):
                        if basis[croot, b, ax] != 0:
                            axes[si, 0, ax] = True
                if rroot >= 0:
                    for b in range(rrank[rroot]):
                        if rbasis[rroot, b, ax] != 0:
                            axes[si, 1, ax] = True
            si += 1
    return largest, largest_r, snaps, axes
