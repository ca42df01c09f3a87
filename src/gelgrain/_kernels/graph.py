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
def strip_low_degree(n, i, j, zmin):
    """Iteratively remove nodes with fewer than ``zmin`` links among the remaining nodes.

    Returns a (N,) bool mask of the nodes that stay (the backbone). O(N + M) with a queue.
    """
    deg = np.zeros(n, np.int64)
    m = i.shape[0]
    for p in range(m):
        deg[i[p]] += 1
        deg[j[p]] += 1
    # CSR adjacency
    start = np.zeros(n + 1, np.int64)
    for p in range(m):
        start[i[p] + 1] += 1
        start[j[p] + 1] += 1
    for a in range(n):
        start[a + 1] += start[a]
    fill = start[:-1].copy()
    adj = np.empty(2 * m, np.int64)
    for p in range(m):
        adj[fill[i[p]]] = j[p]
        fill[i[p]] += 1
        adj[fill[j[p]]] = i[p]
        fill[j[p]] += 1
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
            b = adj[q]
            if alive[b]:
                deg[b] -= 1
                if deg[b] < zmin:
                    alive[b] = False
                    queue[tail] = b
                    tail += 1
    return alive
