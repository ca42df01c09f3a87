"""Pebble-game machinery shared by the central-force and body-bar games: pebble searches,
union-find, a fresh pebble covering.

Both games keep, for every node, ``k`` pebbles (3 for a point in 3D, 6 for a rigid body). A
pebble is either free or covers one accepted (independent) bond; the bond is then directed away
from the node holding the pebble: ``peb[a, s] = e`` means the s-th pebble of node ``a`` covers
bond ``e``; ``-1`` is a free pebble. A pebble search from ``x`` follows these directed bonds
(breadth first, explicit queue) to a node with an available free pebble and reverses the path, so
that ``x`` gains one free pebble. ``npin[a]`` free pebbles of ``a`` are reserved (pinned) and not
available to searches. Everything here is iterative (no recursion) and allocation free in the
inner loops.

Used by :mod:`gelgrain._kernels.pebble_central` (3 pebbles per node) and
:mod:`gelgrain._kernels.pebble_bodybar` (6 per body). :func:`reorient` gives a fresh
breadth-first pebble covering, from which the central game's cluster sweeps start.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._config import NJIT


@njit(**NJIT)
def search_workspace(n):
    """The pins and scratch arrays of the pebble searches on ``n`` nodes, as the searches take
    them: (npin, seen, stamp, stack, fn, fs, visited); no pins, stamp 0."""
    return (np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(1, np.int64),
            np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, np.int64),
            np.empty(n, np.int64))


@njit(**NJIT)
def _nfree(peb, a):
    c = 0
    for s in range(peb.shape[1]):
        if peb[a, s] < 0:
            c += 1
    return c


@njit(**NJIT)
def _search(x, peb, bi, bj, npin, seen, stamp, dead, dead_id, stack, from_node, from_slot,
            visited):
    """Try to bring one available free pebble to ``x`` (x itself has none available).

    Nodes with ``dead[b] == dead_id`` are known to reach no free pebble and are not explored.
    Returns ``nv >= 0`` on success (the number is meaningless) or ``-(nv + 1)`` on failure,
    where ``visited[:nv]`` are the nodes explored by the failed search (x included).
    """
    k = peb.shape[1]
    seen[x] = stamp
    visited[0] = x
    nv = 1
    head = 0
    tail = 1
    stack[0] = x
    while head < tail:  # breadth first: the nearest free pebble, short paths
        a = stack[head]
        head += 1
        for s in range(k):
            e = peb[a, s]
            if e < 0:
                continue
            b = bi[e] + bj[e] - a
            if seen[b] == stamp or dead[b] == dead_id:
                continue
            seen[b] = stamp
            from_node[b] = a
            from_slot[b] = s
            if _nfree(peb, b) - npin[b] > 0:
                # reverse the path b -> ... -> x
                cur = b
                while cur != x:
                    p = from_node[cur]
                    ps = from_slot[cur]
                    ee = peb[p, ps]
                    for t in range(k):
                        if peb[cur, t] < 0:
                            peb[cur, t] = ee
                            break
                    peb[p, ps] = -1
                    cur = p
                return nv
            visited[nv] = b
            nv += 1
            stack[tail] = b
            tail += 1
    return -(nv + 1)


@njit(**NJIT)
def _request(x, peb, bi, bj, npin, seen, stamp, dead, dead_id, stack, fn, fs, visited):
    """One more available free pebble on ``x``; returns the :func:`_search` code (>=0 ok)."""
    if _nfree(peb, x) - npin[x] > 0:
        return 0
    stamp[0] += 1
    return _search(x, peb, bi, bj, npin, seen, stamp[0], dead, dead_id, stack, fn, fs, visited)


@njit(**NJIT)
def _gather(x, want, peb, bi, bj, npin, seen, stamp, dead, dead_id, stack, fn, fs, visited):
    """Bring free pebbles to ``x`` until it has ``want`` available; returns the last code."""
    while _nfree(peb, x) - npin[x] < want:
        stamp[0] += 1
        r = _search(x, peb, bi, bj, npin, seen, stamp[0], dead, dead_id, stack, fn, fs, visited)
        if r < 0:
            return r
    return 0


@njit(**NJIT)
def _find(parent, a):
    root = a
    while parent[root] != root:
        root = parent[root]
    while parent[a] != root:
        nxt = parent[a]
        parent[a] = root
        a = nxt
    return root


@njit(**NJIT)
def _probe(x, cid, peb, bi, bj, npin, seen, stamp, dead, stack, fn, fs, visited, floppy, queue,
           tail):
    """Cluster sweep step: node ``x`` is floppy relative to the pinned triple if a free pebble
    can reach it; otherwise every node its failed search visited joins cluster ``cid`` (marked
    ``dead`` and queued). Returns the new queue length."""
    if _nfree(peb, x) - npin[x] > 0:
        floppy[x] = cid
        return tail
    stamp[0] += 1
    r = _search(x, peb, bi, bj, npin, seen, stamp[0], dead, cid, stack, fn, fs, visited)
    if r >= 0:
        floppy[x] = cid
    else:
        for t in range(-r - 1):
            y = visited[t]
            if dead[y] != cid:
                dead[y] = cid
                queue[tail] = y
                tail += 1
    return tail


@njit(**NJIT)
def _bfs_rank(n, bi, bj, start, adj):
    """Breadth-first rank of every node (components in index order): a local node order."""
    rank = -np.ones(n, np.int64)
    queue = np.empty(n, np.int64)
    c = 0
    for s in range(n):
        if rank[s] >= 0:
            continue
        rank[s] = c
        queue[c] = s
        head = c
        c += 1
        while head < c:
            a = queue[head]
            head += 1
            for q in range(start[a], start[a + 1]):
                f = adj[q]
                b = bi[f] + bj[f] - a
                if rank[b] < 0:
                    rank[b] = c
                    queue[c] = b
                    c += 1
    return rank


@njit(**NJIT)
def reorient(n, bi, bj, start, adj, count, k):
    """A fresh pebble covering (n, k) of ``count[e]`` independent bars on each bond, placed in
    breadth-first order (bonds sorted by the rank of their nearer end), so that the free
    pebbles stay spread over the floppy regions. Any covering describes the same independent
    set, so the cluster sweeps give the same clusters from it; at N = 1e5 they ran 2.5x faster
    from this one than from the state the central game leaves.
    """
    m = bi.shape[0]
    rank = _bfs_rank(n, bi, bj, start, adj)
    key = np.empty(m, np.int64)
    for e in range(m):
        key[e] = min(rank[bi[e]], rank[bj[e]])
    order = np.argsort(key, kind="mergesort")
    peb = -np.ones((n, k), np.int64)
    npin, seen, stamp, stack, fn, fs, visited = search_workspace(n)
    dead = np.zeros(n, np.int64)
    for t in range(m):
        e = order[t]
        for _ in range(count[e]):
            # an independent set has a covering: one of the ends can always get a free pebble
            u = bi[e]
            if _nfree(peb, u) == 0 and _nfree(peb, bj[e]) > 0:
                u = bj[e]
            if _request(u, peb, bi, bj, npin, seen, stamp, dead, -1, stack, fn, fs,
                        visited) < 0:
                u = bi[e] + bj[e] - u
                _request(u, peb, bi, bj, npin, seen, stamp, dead, -1, stack, fn, fs, visited)
            for s in range(k):
                if peb[u, s] < 0:
                    peb[u, s] = e
                    break
    return peb
