"""Graph kernels on pair lists: degrees, iterative rattler removal, union-find."""

from __future__ import annotations

import numpy as np
from numba import njit

from .._config import NJIT


@njit(**NJIT)
def degrees(n, i, j, mask):
    """Degree of every node (N,) counting pairs (i[p], j[p]) where ``mask[p]``."""
    deg = np.zeros(n, np.int64)
    for p in range(i.shape[0]):
        if mask[p]:
            deg[i[p]] += 1
            deg[j[p]] += 1
    return deg


@njit(**NJIT)
def csr_adjacency(n, bi, bj):
    """CSR adjacency (start (n+1,), bond ids (2m,)) of an undirected multigraph."""
    m = bi.shape[0]
    start = np.zeros(n + 1, np.int64)
    for e in range(m):
        start[bi[e] + 1] += 1
        start[bj[e] + 1] += 1
    for a in range(n):
        start[a + 1] += start[a]
    fill = start[:-1].copy()
    adj = np.empty(2 * m, np.int64)
    for e in range(m):
        adj[fill[bi[e]]] = e
        fill[bi[e]] += 1
        adj[fill[bj[e]]] = e
        fill[bj[e]] += 1
    return start, adj


@njit(**NJIT)
def strip_low_degree(n, i, j, zmin):
    """Iteratively remove nodes with fewer than ``zmin`` links among the remaining nodes.

    Returns a (N,) bool mask of the nodes that stay (the backbone). O(N + M) with a queue.
    """
    start, adj = csr_adjacency(n, i, j)
    deg = np.diff(start)
    alive = np.ones(n, np.bool_)
    queue = np.empty(n, np.int64)
    head = 0
    tail = 0
    for a in range(n):
        if deg[a] < zmin:
            alive[a] = False
            queue[tail] = a
            tail += 1
    while head < tail:
        a = queue[head]
        head += 1
        for q in range(start[a], start[a + 1]):
            e = adj[q]
            b = i[e] + j[e] - a
            if alive[b]:
                deg[b] -= 1
                if deg[b] < zmin:
                    alive[b] = False
                    queue[tail] = b
                    tail += 1
    return alive
