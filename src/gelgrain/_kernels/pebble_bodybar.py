"""(6, 6) body-bar pebble game: frictional rigidity, 6 pebbles per grain.

Body-bar game (Tay's theorem; Lee & Streinu, Discrete Math. 308, 1425 (2008)): each body has 6
pebbles; a bar is independent iff 7 pebbles can be gathered on its two ends. The rigid bodies
clusters are found by pinning 6 pebbles on one body and sweeping (each body belongs to one
cluster).

:func:`reduce_two_contact` first replaces each grain held by exactly two contacts by a bar
between its neighbours (see :func:`gelgrain.analysis.rigidity.PebbleGame`). The pebble searches
are :mod:`gelgrain._kernels.pebble_search`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._config import NJIT
from .graph import csr_adjacency
from .pebble_search import _find, _gather, _probe, search_workspace


@njit(**NJIT)
def _union(uf, usize, a, b):
    ra = _find(uf, a)
    rb = _find(uf, b)
    if ra == rb:
        return ra
    if usize[ra] < usize[rb]:
        ra, rb = rb, ra
    uf[rb] = ra
    usize[ra] += usize[rb]
    return ra


@njit(**NJIT)
def _bb_bars_into(z, r0, bi, bj, start, adj, nind, uf):
    c = 0
    for q in range(start[z], start[z + 1]):
        f = adj[q]
        if nind[f] > 0 and _find(uf, bi[f] + bj[f] - z) == r0:
            c += nind[f]
    return c


@njit(**NJIT)
def _bb_accrete(u, v, bi, bj, start, adj, nind, uf, usize, queue):
    """After an independent bar u-v: a body with >= 6 independent bars into a tight set R
    makes R + body tight (6|R| - 6 + 6); tight sets sharing a body form a tight union. Grow
    from the new member, repeatedly (members of merged sets are not rescanned: the records
    only under-approximate the rigid components)."""
    for x, y in ((u, v), (v, u)):
        ry = _find(uf, y)
        if _find(uf, x) == ry or _bb_bars_into(x, ry, bi, bj, start, adj, nind, uf) < 6:
            continue
        _union(uf, usize, x, y)
        queue[0] = x
        head = 0
        tail = 1
        while head < tail:
            a = queue[head]
            head += 1
            ra = _find(uf, a)
            for q in range(start[a], start[a + 1]):
                f = adj[q]
                if nind[f] == 0:
                    continue
                z = bi[f] + bj[f] - a
                if _find(uf, z) == ra:
                    continue
                if _bb_bars_into(z, ra, bi, bj, start, adj, nind, uf) >= 6:
                    ra = _union(uf, usize, z, a)
                    if tail < queue.shape[0]:
                        queue[tail] = z
                        tail += 1


@njit(**NJIT)
def bodybar_play(n, bi, bj, mult):
    """Play the (6, 6) body-bar pebble game; each bond e stands for ``mult[e]`` parallel bars.

    Speed-ups that leave every decision as it is (the generic body-bar count is a matroid, Tay
    1984): a bar at a body with < 6 independent bars is independent (no tight set holds that
    body) and takes its free pebble without a search; tight sets found by failed searches, and
    grown by bodies with >= 6 bars into them, are kept in a union-find (tight sets sharing a
    body have a tight union), and a bar inside one is redundant at once.

    Returns:
        (nindep (m,) int64: independent bars of each bond, peb (n, 6)).
    """
    m = bi.shape[0]
    peb = -np.ones((n, 6), np.int64)
    npin, seen, stamp, stack, fn, fs, visited = search_workspace(n)
    dead = np.zeros(n, np.int64)
    nind = np.zeros(m, np.int64)
    ideg = np.zeros(n, np.int64)  # independent bars of each body
    start, adj = csr_adjacency(n, bi, bj)
    uf = np.arange(n)
    usize = np.ones(n, np.int64)
    aq = np.empty(n, np.int64)
    for e in range(m):
        u = bi[e]
        v = bj[e]
        for _ in range(mult[e]):
            if _find(uf, u) == _find(uf, v):
                break  # inside a tight set: redundant (and so are the further parallel bars)
            # a body with < 6 independent bars lies in no tight set (each body of a tight set
            # of >= 2 bodies has >= 6 bars in it): the bar is independent, and that body has
            # a free pebble to cover it
            if ideg[u] < 6 or ideg[v] < 6:
                x = u if ideg[u] < 6 else v
                for t in range(6):
                    if peb[x, t] < 0:
                        peb[x, t] = e
                        break
                nind[e] += 1
                ideg[u] += 1
                ideg[v] += 1
                _bb_accrete(u, v, bi, bj, start, adj, nind, uf, usize, aq)
                continue
            r = _gather(u, 6, peb, bi, bj, npin, seen, stamp, dead, -1, stack, fn, fs, visited)
            npin[u] = 6
            if r >= 0:
                r = _gather(v, 1, peb, bi, bj, npin, seen, stamp, dead, -1, stack, fn, fs,
                            visited)
            npin[u] = 0
            if r < 0:
                # the failed search's nodes with u form a tight set (6 |T| - 6 bars)
                for t in range(-r - 1):
                    _union(uf, usize, visited[t], u)
                break  # further parallel bars are redundant too
            for t in range(6):
                if peb[u, t] < 0:
                    peb[u, t] = e
                    break
            nind[e] += 1
            ideg[u] += 1
            ideg[v] += 1
            _bb_accrete(u, v, bi, bj, start, adj, nind, uf, usize, aq)
    return nind, peb


@njit(**NJIT)
def bodybar_clusters(n, bi, bj, start, adj, peb):
    """Rigid body clusters after :func:`bodybar_play` (``peb`` is modified).

    Returns:
        node_label (n,): cluster id of every body (a partition; a body without bonds is its own
        cluster), and cluster sizes (C,) in bodies.
    """
    npin, seen, stamp, stack, fn, fs, visited = search_workspace(n)
    dead = -np.ones(n, np.int64)
    floppy = -np.ones(n, np.int64)
    queue = np.empty(n, np.int64)
    label = -np.ones(n, np.int64)
    sizes = np.zeros(n, np.int64)
    nc = 0
    for u in range(n):
        if label[u] >= 0:
            continue
        cid = nc
        nc += 1
        _gather(u, 6, peb, bi, bj, npin, seen, stamp, dead, cid, stack, fn, fs, visited)
        npin[u] = 6
        dead[u] = cid
        queue[0] = u
        head = 0
        tail = 1
        while head < tail:
            a = queue[head]
            head += 1
            for q in range(start[a], start[a + 1]):
                f = adj[q]
                x = bi[f] + bj[f] - a
                if dead[x] == cid or floppy[x] == cid or label[x] >= 0:
                    continue
                tail = _probe(x, cid, peb, bi, bj, npin, seen, stamp, dead, stack, fn, fs,
                              visited, floppy, queue, tail)
        npin[u] = 0
        for t in range(tail):
            label[queue[t]] = cid
        sizes[cid] = tail
    return label, sizes[:nc].copy()


@njit(**NJIT)
def reduce_two_contact(n, bi, bj, start, adj):
    """Two-contact grains of a frictional network (see
    :func:`gelgrain.analysis.rigidity._reduce_two_contact_grains`).

    Grains with exactly two contacts are taken in index order; one whose two contacts are both
    still present and that carries no link bar yet is replaced by a link bar between its two
    (distinct) neighbours, which then carry a bar end.

    Returns:
        (alive (m,) bool: contacts kept, links (L, 2) int64 link bars, spinners (L,) int64 the
        reduced grains).
    """
    m = bi.shape[0]
    alive = np.ones(m, np.bool_)
    has_bar = np.zeros(n, np.bool_)
    links = np.empty((n, 2), np.int64)
    spin = np.empty(n, np.int64)
    nl = 0
    for i in range(n):
        if start[i + 1] - start[i] != 2 or has_bar[i]:
            continue
        e1 = adj[start[i]]
        e2 = adj[start[i] + 1]
        if not (alive[e1] and alive[e2]):
            continue
        j = bi[e1] + bj[e1] - i
        k = bi[e2] + bj[e2] - i
        if j == k:
            continue  # a doubled contact: no link bar (it would join a grain to itself)
        alive[e1] = False
        alive[e2] = False
        has_bar[j] = True
        has_bar[k] = True
        links[nl, 0] = j
        links[nl, 1] = k
        spin[nl] = i
        nl += 1
    return alive, links[:nl].copy(), spin[:nl].copy()
