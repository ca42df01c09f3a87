"""Pebble game of 3D central-force (bar-joint) rigidity: 3 pebbles per node.

Central-force game in 3D (Jacobs & Thorpe PRL 75, 4051 (1995); Jacobs & Hendrickson J. Comput.
Phys. 137, 346 (1997); Chubynsky & Thorpe PRE 76, 041135 (2007)). The independence test of a new
bond (u, v) implements the 3D Maxwell count ``b(V') <= 3|V'| - 6`` for every node subset with
|V'| >= 3 and ``b <= 1`` for a pair:

1. gather 3 free pebbles on u and pin them, then 3 on v (fails only for a second bond between
   the same pair: a pair of nodes with one bar keeps 5 degrees of freedom);
2. "seventh pebble": with the 6 pebbles pinned, every independent neighbour w of u must still be
   able to collect one free pebble. A failure means that w, u, v lie in a subset that already
   holds 3|V'| - 6 independent bonds (a rigid region); the new bond is then redundant and the
   nodes visited by the failed search (with u and v) are its overconstrained (stressed) region.
   A tight subset containing u and v contains at least 3 neighbours of u, so testing the
   neighbours of u is enough.

This count is necessary but not sufficient for 3D bar-joint rigidity (the "double banana" passes
it and is flexible), so the game is exact only when no such configuration occurs; on diluted
lattices and packings its errors are tiny (Chubynsky & Thorpe 2007).

Rigid cluster decomposition (central force): for an unlabelled independent bond (u, v), pin
3 pebbles on u and 2 on v (a bar has 5 trivial motions), find a neighbour w of u that can get a
6th pebble but not a 7th one (w is rigid with the bar), pin 1 pebble on w and sweep outwards
from the pinned triple: a node is in the rigid cluster iff it cannot get a free pebble; every
node visited by a failed search is rigid as well and becomes a dead end for later searches. A
node (and a bond lying along a hinge axis) can belong to several rigid clusters in 3D; the
kernels label each bond and node by the largest cluster containing it.

Speed (central game; none of this changes a decision, only which searches are made): a bond
with an end of < 3 independent bonds is independent unless it doubles a bar (every node of a
tight set of >= 4 nodes has >= 3 bonds in it) and takes that end's free pebble without a
search; the tight regions found by failed searches are kept in a union-find (regions sharing
>= 3 nodes merge) and grown by accretion (a node with 3 independent bonds into a region joins
it), so a bond with both ends in one region is redundant at once; the seventh-pebble step tests
one neighbour of u inside u's region and all outside it. ``stressed`` (failed-search regions
plus the regions holding shortcut-caught redundant bonds, then peeled of nodes with <= 3
stressed bonds, which balance no self-stress in 3D) matched the null space exactly on the
packings tested. The cluster sweeps start from a fresh breadth-first pebble covering
(:func:`gelgrain._kernels.pebble_search.reorient`). At N = 1e5, alpha = 0.8 the game takes
17 s with these shortcuts and 139 s without (sweeps 36 s; 2 cores under contention), with the
same independent set and clusters.

The pebble searches are :mod:`gelgrain._kernels.pebble_search`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._config import NJIT
from .pebble_search import _find, _gather, _nfree, _probe, _request, search_workspace


@njit(**NJIT)
def _in_region(a, r0, rid, rparent):
    return rid[a] >= 0 and _find(rparent, rid[a]) == r0


@njit(**NJIT)
def _bars_into(y, r0, bi, bj, start, adj, status, rid, rparent):
    """Independent bonds from node ``y`` to nodes of the region with root ``r0``."""
    c = 0
    for q in range(start[y], start[y + 1]):
        f = adj[q]
        if status[f] == 1 and _in_region(bi[f] + bj[f] - y, r0, rid, rparent):
            c += 1
    return c


@njit(**NJIT)
def _accrete(queue, tail, r0, bi, bj, start, adj, status, rid, rparent, rsize, acc, acc_id, jt,
             now):
    """Grow the recorded rigid region ``r0`` by every node with >= 3 independent bonds into
    it (a tight set R plus a node with 3 bars to it is tight: 3|R| - 6 + 3 = 3(|R| + 1) - 6),
    repeatedly, from the new members ``queue[:tail]``. A node recorded in a larger region keeps
    that one (membership records only ever under-approximate rigidity)."""
    head = 0
    while head < tail:
        a = queue[head]
        head += 1
        for q in range(start[a], start[a + 1]):
            f = adj[q]
            if status[f] != 1:
                continue
            y = bi[f] + bj[f] - a
            if acc[y] == acc_id or _in_region(y, r0, rid, rparent):
                continue
            if _bars_into(y, r0, bi, bj, start, adj, status, rid, rparent) < 3:
                continue
            acc[y] = acc_id
            rsize[r0] += 1
            if rid[y] < 0 or rsize[_find(rparent, rid[y])] <= rsize[r0]:
                rid[y] = r0
                jt[y] = now
                queue[tail] = y
                tail += 1


@njit(**NJIT)
def _accrete_bond(u, v, bi, bj, start, adj, status, rid, rparent, rsize, acc, acc_id, queue, jt,
                  now):
    """After the independent bond u-v: each end may now have 3 bars into the other's region."""
    for x, y in ((u, v), (v, u)):
        if rid[y] < 0:
            continue
        r0 = _find(rparent, rid[y])
        if _in_region(x, r0, rid, rparent) or rsize[r0] < 3:
            continue
        if _bars_into(x, r0, bi, bj, start, adj, status, rid, rparent) >= 3:
            acc_id += 1
            acc[x] = acc_id
            rsize[r0] += 1
            if rid[x] < 0 or rsize[_find(rparent, rid[x])] <= rsize[r0]:
                rid[x] = r0
                jt[x] = now
                queue[0] = x
                _accrete(queue, 1, r0, bi, bj, start, adj, status, rid, rparent, rsize, acc,
                         acc_id, jt, now)
    return acc_id


@njit(**NJIT)
def _num_tests(u, bi, bj, start, adj, status, rid, rparent):
    """Neighbour tests step 2 of :func:`central_play` makes from ``u``: its independent
    neighbours outside its recorded rigid region, plus one for those inside."""
    ru = _find(rparent, rid[u]) if rid[u] >= 0 else -1
    c = 0
    own = 0
    for q in range(start[u], start[u + 1]):
        f = adj[q]
        if status[f] != 1:
            continue
        w = bi[f] + bj[f] - u
        if ru >= 0 and rid[w] >= 0 and _find(rparent, rid[w]) == ru:
            own = 1
        else:
            c += 1
    return c + own


@njit(**NJIT)
def central_play(n, bi, bj, start, adj):
    """Play the 3D central-force pebble game on bonds in the given order.

    Args:
        n: number of nodes; bi, bj (m,) int64 bond ends (bi != bj); start, adj: CSR adjacency
            from :func:`gelgrain._kernels.graph.csr_adjacency`.

    Returns:
        (independent (m,) bool, stressed (m,) bool, peb (n, 3) final pebble state).
        ``stressed`` marks bonds in the overconstrained regions (every redundant bond and the
        bonds of the region found by its failed search).
    """
    m = bi.shape[0]
    peb = -np.ones((n, 3), np.int64)
    npin, seen, stamp, stack, fn, fs, visited = search_workspace(n)
    status = -np.ones(m, np.int64)  # -1 unplayed, 1 independent, 0 redundant
    stressed = np.zeros(m, np.bool_)
    dead = np.zeros(n, np.int64)
    region = np.zeros(n, np.int64)  # stamp of the stressed region
    reg_id = 0
    # rigid regions found so far: rid[a] = largest tight region recorded for node a. Rigidity
    # only grows as bonds are added, so a bond inside a recorded region is redundant at once.
    # Two rigid regions sharing 3 nodes form one rigid region: regions are merged in a
    # union-find (rparent) when a new one shares >= 3 nodes with an old one.
    rid = -np.ones(n, np.int64)
    rsize = np.zeros(m + 2, np.int64)
    rparent = np.arange(m + 2)
    rcount = np.zeros(m + 2, np.int64)
    rstamp = -np.ones(m + 2, np.int64)
    ideg = np.zeros(n, np.int64)  # independent bonds of each node
    # last redundant bond (+1) caught by the shortcut inside each region; jt: when a node was
    # recorded in its region (bond index + 1)
    rstress = np.zeros(m + 2, np.int64)
    jt = np.zeros(n, np.int64)
    acc = np.zeros(n, np.int64)  # accretion stamps
    acc_id = 0
    aq = np.empty(n, np.int64)
    for e in range(m):
        u = bi[e]
        v = bj[e]
        if rid[u] >= 0 and rid[v] >= 0 and _find(rparent, rid[u]) == _find(rparent, rid[v]):
            status[e] = 0
            stressed[e] = True
            rstress[_find(rparent, rid[u])] = e + 1
            continue
        # an end with < 3 independent bonds lies in no tight set of >= 4 nodes (every node of
        # one has >= 3 bonds in it), and a tight triple would need the bar u-v: the bond is
        # independent unless it doubles a bar; that end has a free pebble to cover it
        if ideg[u] < 3 or ideg[v] < 3:
            x = u if ideg[u] < 3 else v
            y = u + v - x
            dup = False
            for q in range(start[x], start[x + 1]):
                f = adj[q]
                if status[f] == 1 and bi[f] + bj[f] - x == y:
                    dup = True
                    break
            if not dup:
                for t in range(3):
                    if peb[x, t] < 0:
                        peb[x, t] = e
                        break
                status[e] = 1
                ideg[u] += 1
                ideg[v] += 1
                acc_id = _accrete_bond(u, v, bi, bj, start, adj, status, rid, rparent, rsize,
                                       acc, acc_id, aq, jt, e + 1)
                continue
        # test from the endpoint with fewer neighbour tests (scanned in step 2): a node's
        # neighbours inside its own recorded rigid region need only one test
        if _num_tests(v, bi, bj, start, adj, status, rid, rparent) \
                < _num_tests(u, bi, bj, start, adj, status, rid, rparent):
            u, v = v, u
        ru = _find(rparent, rid[u]) if rid[u] >= 0 else -1
        ok = True
        nreg = 0
        r = _gather(u, 3, peb, bi, bj, npin, seen, stamp, dead, -1, stack, fn, fs, visited)
        npin[u] = 3
        if r >= 0:
            r = _gather(v, 3, peb, bi, bj, npin, seen, stamp, dead, -1, stack, fn, fs, visited)
        if r < 0:
            ok = False
            nreg = 0  # the pair already carries a bar: region = {u, v}
        else:
            npin[v] = 3
            tested_own = False
            for q in range(start[u], start[u + 1]):
                f = adj[q]
                if status[f] != 1:
                    continue
                w = bi[f] + bj[f] - u
                if w == v:
                    continue
                if ru >= 0 and rid[w] >= 0 and _find(rparent, rid[w]) == ru:
                    # w in u's rigid region R: a tight set V' with u, v meets R in u, w
                    # alone (then u has >= 2 more neighbours in V' outside R, tested) or in
                    # >= 3 nodes (then V' + R is tight and holds every neighbour in R)
                    if tested_own:
                        continue
                    tested_own = True
                r = _request(w, peb, bi, bj, npin, seen, stamp, dead, -1, stack, fn, fs, visited)
                if r < 0:
                    ok = False
                    nreg = -r - 1
                    break
        npin[u] = 0
        npin[v] = 0
        if ok:
            for t in range(3):
                if peb[u, t] < 0:
                    peb[u, t] = e
                    break
            status[e] = 1
            ideg[u] += 1
            ideg[v] += 1
            acc_id = _accrete_bond(u, v, bi, bj, start, adj, status, rid, rparent, rsize, acc,
                                   acc_id, aq, jt, e + 1)
        else:
            status[e] = 0
            reg_id += 1
            region[u] = reg_id
            region[v] = reg_id
            for t in range(nreg):
                region[visited[t]] = reg_id
            stressed[e] = True
            size = nreg + 2
            for t in range(nreg + 2):  # count shared nodes with the old regions
                a = u if t == nreg else (v if t == nreg + 1 else visited[t])
                if rid[a] >= 0:
                    r0 = _find(rparent, rid[a])
                    if rstamp[r0] != reg_id:
                        rstamp[r0] = reg_id
                        rcount[r0] = 0
                    rcount[r0] += 1
            for t in range(nreg + 2):
                a = u if t == nreg else (v if t == nreg + 1 else visited[t])
                if rid[a] >= 0:
                    r0 = _find(rparent, rid[a])
                    if r0 != reg_id and rcount[r0] >= 3:
                        size += rsize[r0] - rcount[r0]
                        rparent[r0] = reg_id
                        rstress[reg_id] = max(rstress[reg_id], rstress[r0])
            rsize[reg_id] = size
            for t in range(nreg + 2):
                a = u if t == nreg else (v if t == nreg + 1 else visited[t])
                if rid[a] < 0 or rsize[_find(rparent, rid[a])] < size:
                    rid[a] = reg_id
                    jt[a] = e + 1
            # bonds inside the region (played ones) are overconstrained
            for t in range(nreg + 2):
                a = u if t == nreg else (v if t == nreg + 1 else visited[t])
                for q in range(start[a], start[a + 1]):
                    f = adj[q]
                    if status[f] >= 0 and region[bi[f] + bj[f] - a] == reg_id:
                        stressed[f] = True
            if size >= 3:
                tail = 0
                for t in range(nreg + 2):
                    a = u if t == nreg else (v if t == nreg + 1 else visited[t])
                    if rid[a] == reg_id:
                        aq[tail] = a
                        tail += 1
                acc_id += 1
                _accrete(aq, tail, reg_id, bi, bj, start, adj, status, rid, rparent, rsize, acc,
                         acc_id, jt, e + 1)
    # a redundant bond caught inside a recorded region stresses that region's bonds
    for f in range(m):
        a = rid[bi[f]]
        b = rid[bj[f]]
        if a >= 0 and b >= 0:
            ra = _find(rparent, a)
            if ra == _find(rparent, b) and max(jt[bi[f]], jt[bj[f]]) <= rstress[ra]:
                stressed[f] = True
    _peel_stressed(n, bi, bj, start, adj, stressed, aq)
    return status == 1, stressed, peb


@njit(**NJIT)
def _has_parallel(a, bi, bj, start, adj, stressed):
    """Two stressed bonds of node ``a`` join the same pair of nodes."""
    for q1 in range(start[a], start[a + 1]):
        f1 = adj[q1]
        if not stressed[f1]:
            continue
        for q2 in range(q1 + 1, start[a + 1]):
            f2 = adj[q2]
            if stressed[f2] and bi[f1] + bj[f1] == bi[f2] + bj[f2]:
                return True
    return False


@njit(**NJIT)
def _peel_stressed(n, bi, bj, start, adj, stressed, queue):
    """Drop from ``stressed`` the bonds at nodes with at most 3 stressed bonds, repeatedly: in
    3D a node held by <= 3 bars in general position balances no self-stress (the region
    records overshoot by such isostatic appendages)."""
    sdeg = np.zeros(n, np.int64)
    for f in range(bi.shape[0]):
        if stressed[f]:
            sdeg[bi[f]] += 1
            sdeg[bj[f]] += 1
    tail = 0
    for a in range(n):
        if 0 < sdeg[a] <= 3:
            queue[tail] = a
            tail += 1
    head = 0
    while head < tail:
        a = queue[head]
        head += 1
        if sdeg[a] == 0 or _has_parallel(a, bi, bj, start, adj, stressed):
            continue  # parallel bars balance each other: keep them
        for q in range(start[a], start[a + 1]):
            f = adj[q]
            if not stressed[f]:
                continue
            stressed[f] = False
            b = bi[f] + bj[f] - a
            sdeg[a] -= 1
            sdeg[b] -= 1
            if sdeg[b] == 3:
                queue[tail] = b
                tail += 1


@njit(**NJIT)
def central_clusters(n, bi, bj, start, adj, independent, peb):
    """Rigid cluster decomposition after :func:`central_play` (``peb`` is modified).

    Returns:
        (bond_label (m,), node_label (n,), cluster_nodes (C,), cluster_bonds (C,)): each bond
        and node carries the id of the largest rigid cluster (in nodes) containing it; nodes
        without bonds get -1. Clusters are numbered in discovery order.
    """
    m = bi.shape[0]
    npin, seen, stamp, stack, fn, fs, visited = search_workspace(n)
    dead = -np.ones(n, np.int64)  # = cluster id for nodes known rigid in that cluster
    floppy = -np.ones(n, np.int64)
    queue = np.empty(n, np.int64)
    blabel = -np.ones(m, np.int64)
    bsize = np.zeros(m, np.int64)
    nlabel = -np.ones(n, np.int64)
    nsize = np.zeros(n, np.int64)
    cl_nodes = np.zeros(m + 1, np.int64)
    cl_bonds = np.zeros(m + 1, np.int64)
    mem_node = np.empty(2 * m + n, np.int64)
    mem_cid = np.empty(2 * m + n, np.int64)
    nmem = 0
    nc = 0
    for e in range(m):
        if not independent[e] or blabel[e] >= 0:
            continue
        u = bi[e]
        v = bj[e]
        cid = nc
        nc += 1
        _gather(u, 3, peb, bi, bj, npin, seen, stamp, dead, cid, stack, fn, fs, visited)
        npin[u] = 3
        _gather(v, 2, peb, bi, bj, npin, seen, stamp, dead, cid, stack, fn, fs, visited)
        npin[v] = 2
        w = -1
        for q in range(start[u], start[u + 1]):
            f = adj[q]
            if not independent[f]:
                continue
            x = bi[f] + bj[f] - u
            if x == v:
                continue
            r = _request(x, peb, bi, bj, npin, seen, stamp, dead, cid, stack, fn, fs, visited)
            if r < 0:  # cannot even get the 6th: rigid (not expected in a sparse state)
                w = x
                break
            npin[x] += 1
            r = _request(x, peb, bi, bj, npin, seen, stamp, dead, cid, stack, fn, fs, visited)
            npin[x] -= 1
            if r < 0:
                w = x
                break
        if w < 0:
            npin[u] = 0
            npin[v] = 0
            cl_nodes[cid] = 2
            _label_cluster(cid, 2, u, v, -1, queue, 0, bi, bj, start, adj, dead, blabel, bsize,
                           nlabel, nsize, cl_bonds)
            continue
        # pin the triple and sweep
        if _nfree(peb, w) - npin[w] < 1:
            _request(w, peb, bi, bj, npin, seen, stamp, dead, cid, stack, fn, fs, visited)
        npin[w] = 1
        dead[u] = cid
        dead[v] = cid
        dead[w] = cid
        queue[0] = u
        queue[1] = v
        queue[2] = w
        head = 0
        tail = 3
        while head < tail:
            a = queue[head]
            head += 1
            for q in range(start[a], start[a + 1]):
                f = adj[q]
                if not independent[f]:
                    continue
                x = bi[f] + bj[f] - a
                if dead[x] == cid or floppy[x] == cid:
                    continue
                tail = _probe(x, cid, peb, bi, bj, npin, seen, stamp, dead, stack, fn, fs,
                              visited, floppy, queue, tail)
        npin[u] = 0
        npin[v] = 0
        npin[w] = 0
        cl_nodes[cid] = tail
        _label_cluster(cid, tail, u, v, w, queue, tail, bi, bj, start, adj, dead, blabel, bsize,
                       nlabel, nsize, cl_bonds)
        for t in range(tail):
            if nmem == mem_node.shape[0]:
                mem_node = _grow_array(mem_node)
                mem_cid = _grow_array(mem_cid)
            mem_node[nmem] = queue[t]
            mem_cid[nmem] = cid
            nmem += 1
    nc = _hinge_clusters(n, bi, bj, start, adj, blabel, bsize, nlabel, nsize, cl_nodes,
                         cl_bonds, nc, mem_node[:nmem], mem_cid[:nmem], dead, queue)
    return blabel, nlabel, cl_nodes[:nc].copy(), cl_bonds[:nc].copy()


@njit(**NJIT)
def _grow_array(a):
    b = np.empty(2 * a.shape[0], a.dtype)
    b[: a.shape[0]] = a
    return b


@njit(**NJIT)
def _hinge_clusters(n, bi, bj, start, adj, blabel, bsize, nlabel, nsize, cl_nodes, cl_bonds, nc,
                    mem_node, mem_cid, dead, queue):
    """Rigid clusters made rigid by a hinge: node u bonded to v and w, where v and w belong to
    a common rigid cluster C (so |v - w| is fixed) that does not contain u. The triangle
    (u, v, w) is then rigid although its bonds form no tight subgraph; it grows by every node
    bonded to at least 3 of its members. Returns the new number of clusters.

    Such clusters share the hinge v-w with C; the sweeps of :func:`central_clusters`, which
    find maximal tight subgraphs, cannot see them (they are what the null space calls rigid).
    """
    # CSR of memberships (clusters with >= 3 nodes), per node
    ms = np.zeros(n + 1, np.int64)
    for t in range(mem_node.shape[0]):
        ms[mem_node[t] + 1] += 1
    for a in range(n):
        ms[a + 1] += ms[a]
    fill = ms[:-1].copy()
    mc = np.empty(mem_node.shape[0], np.int64)
    for t in range(mem_node.shape[0]):
        mc[fill[mem_node[t]]] = mem_cid[t]
        fill[mem_node[t]] += 1
    for a in range(n):
        mc[ms[a]:ms[a + 1]] = np.sort(mc[ms[a]:ms[a + 1]])
    cnt = np.zeros(n, np.int64)
    cstamp = -np.ones(n, np.int64)
    for u in range(n):
        for q1 in range(start[u], start[u + 1]):
            f1 = adj[q1]
            v = bi[f1] + bj[f1] - u
            for q2 in range(q1 + 1, start[u + 1]):
                f2 = adj[q2]
                w = bi[f2] + bj[f2] - u
                if w == v or (blabel[f1] == blabel[f2] and bsize[f1] >= 3):
                    continue
                # common cluster of v and w not containing u
                shared = -1
                i1 = ms[v]
                i2 = ms[w]
                while i1 < ms[v + 1] and i2 < ms[w + 1]:
                    if mc[i1] < mc[i2]:
                        i1 += 1
                    elif mc[i1] > mc[i2]:
                        i2 += 1
                    else:
                        c = mc[i1]
                        inside = False
                        for i3 in range(ms[u], ms[u + 1]):
                            if mc[i3] == c:
                                inside = True
                        if not inside:
                            shared = c
                            break
                        i1 += 1
                        i2 += 1
                if shared < 0:
                    continue
                cid = nc
                if cid >= cl_nodes.shape[0]:
                    return nc  # out of label space (cannot happen: < m clusters)
                nc += 1
                dead[u] = cid
                dead[v] = cid
                dead[w] = cid
                queue[0] = u
                queue[1] = v
                queue[2] = w
                tail = 3
                head = 0
                while head < tail:
                    a = queue[head]
                    head += 1
                    for q in range(start[a], start[a + 1]):
                        f = adj[q]
                        x = bi[f] + bj[f] - a
                        if dead[x] == cid:
                            continue
                        if cstamp[x] != cid:
                            cstamp[x] = cid
                            cnt[x] = 0
                        cnt[x] += 1
                        if cnt[x] >= 3:
                            dead[x] = cid
                            queue[tail] = x
                            tail += 1
                cl_nodes[cid] = tail
                _label_cluster(cid, tail, u, v, w, queue, tail, bi, bj, start, adj, dead, blabel,
                               bsize, nlabel, nsize, cl_bonds)
    return nc


@njit(**NJIT)
def _label_cluster(cid, size, u, v, w, queue, nq, bi, bj, start, adj, dead, blabel, bsize,
                   nlabel, nsize, cl_bonds):
    """Label the bonds with both ends in the cluster (nodes ``queue[:nq]`` or the bar u-v)."""
    if nq == 0:  # a lone bar: the bonds between u and v
        for q in range(start[u], start[u + 1]):
            f = adj[q]
            if bi[f] + bj[f] - u == v:
                cl_bonds[cid] += 1
                if bsize[f] < size:
                    bsize[f] = size
                    blabel[f] = cid
        for a in (u, v):
            if nsize[a] < size:
                nsize[a] = size
                nlabel[a] = cid
        return
    for t in range(nq):
        a = queue[t]
        if nsize[a] < size:
            nsize[a] = size
            nlabel[a] = cid
        for q in range(start[a], start[a + 1]):
            f = adj[q]
            b = bi[f] + bj[f] - a
            if dead[b] == cid and a < b:
                cl_bonds[cid] += 1
                if bsize[f] < size:
                    bsize[f] = size
                    blabel[f] = cid
