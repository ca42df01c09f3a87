"""Escaped particles of FIRE's two-level list: the few fast movers, handled apart.

A Verlet list stays exact while the two largest displacements since its build add up to less
than its skin, so the very fastest particles decide when all the lists are rebuilt, and the
fastest get faster with N (extreme values): at N = 32768 the two largest displacements reach
the skin 0.3 after ~180 FIRE steps, the 33rd and 34th largest only after ~800.

So, at each filtering of the inner list (:func:`gelgrain._kernels.fire.fire_minimize`), the
particles that moved more than a threshold since the outer list's build, or since the last
filtering, are *escaped* (:func:`escape_scan`, at most a cap of them until the next build):

* their pairs are left out of the inner list (:func:`gelgrain._kernels.cells.filter_pairs`
  with the escape mask, ghosts included), and their reference positions set to NaN, so that
  the lists' displacement bounds are over the others (a NaN never compares larger);
* their pairs come from a side list instead (:func:`side_build`): every particle closer than
  factor (r_e + r_j) + sigma to an escaped e, found from the outer list's cells (built with
  skin s: the search is exact while sigma + u_S <= the cells' width - the largest cutoff, u_S
  the largest displacement of the others since the build) and among the escaped themselves
  (all pairs), each with its periodic shift;
* the side list is exact while u_E1 + max(u_S + w, u_E2) <= sigma, u_E1 >= u_E2 the escaped
  particles' two largest displacements since it was built (:func:`escaped_moves`), u_S the
  others' largest since the last filtering and w its value when the side list was built;
  beyond, the side list alone is built again;
* their forces are added after the main kernel's (:func:`side_forces`, serial, a fixed
  order: results do not depend on the thread count).

The rest stays as it was: the others' lists live as long as their own displacements allow.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._config import NJIT, NJIT_NP
from .box import _frac
from .cells import _wrap_cell, cell_index, top_two
from .pair import _coef


@njit(**NJIT)
def escape_scan(xd, n, ref_o, ref, th_o2, th_f2, mask, gsrc, elist, ne):
    """Escape the particles not yet escaped (``mask[i] == 0``) whose squared displacement from
    ``ref_o`` exceeds ``th_o2`` or from ``ref`` exceeds ``th_f2`` [length^2], if they all fit
    in ``elist`` (appended from ``ne`` on, in index order): flagged in ``mask`` (N + G,) with
    their ghosts (``gsrc``, sorted by source), their rows of ``ref_o`` and ``ref`` (N, 3) set
    to NaN. If they do not fit, none is escaped. Returns (ne, (u_1 + u_2)^2, u_1): the new
    count, and the two largest displacements from ``ref_o`` of the particles not escaped."""
    cap = elist.shape[0]
    best = 0.0
    second = 0.0
    cbest = 0.0
    csecond = 0.0
    m = ne
    for i in range(n):
        if mask[i] != 0:
            continue
        a0 = xd[i, 0] - ref_o[i, 0]
        a1 = xd[i, 1] - ref_o[i, 1]
        a2 = xd[i, 2] - ref_o[i, 2]
        do2 = a0 * a0 + a1 * a1 + a2 * a2
        b0 = xd[i, 0] - ref[i, 0]
        b1 = xd[i, 1] - ref[i, 1]
        b2 = xd[i, 2] - ref[i, 2]
        df2 = b0 * b0 + b1 * b1 + b2 * b2
        if do2 > th_o2 or df2 > th_f2:
            if m < cap:
                elist[m] = i
            m += 1
            cbest, csecond = top_two(do2, cbest, csecond)
        else:
            best, second = top_two(do2, best, second)
    if m > cap:
        # too many: none escaped, the bound over all of them
        best, second = top_two(cbest, best, second)
        best, second = top_two(csecond, best, second)
        m = ne
    for a in range(ne, m):
        i = elist[a]
        mask[i] = 1
        for d in range(3):
            ref_o[i, d] = np.nan
            ref[i, d] = np.nan
        for g in range(np.searchsorted(gsrc, i), np.searchsorted(gsrc, i + 1)):
            mask[n + g] = 1
    u1 = np.sqrt(best)
    u2 = np.sqrt(second)
    return m, (u1 + u2) * (u1 + u2), u1


@njit(**NJIT)
def nan_rows(ref, elist, ne):
    """Rows ``elist[:ne]`` of ``ref`` set to NaN (left out of the displacement bounds)."""
    for a in range(ne):
        for d in range(3):
            ref[elist[a], d] = np.nan


@njit(**NJIT)
def escaped_moves(xd, elist, ne, xs):
    """(u_E1, u_E2): the two largest displacements of the escaped particles ``elist[:ne]``
    from ``xs`` (their positions when the side list was built, in ``elist``'s order)."""
    best = 0.0
    second = 0.0
    for a in range(ne):
        e = elist[a]
        d0 = xd[e, 0] - xs[a, 0]
        d1 = xd[e, 1] - xs[a, 1]
        d2 = xd[e, 2] - xs[a, 2]
        best, second = top_two(d0 * d0 + d1 * d1 + d2 * d2, best, second)
    return np.sqrt(best), np.sqrt(second)


@njit(**NJIT)
def side_build(xd, h, t, nc, cstart, mask, elist, ne, xs, factor, sigma, sa, sb, ssh):
    """The side list of the escaped particles ``elist[:ne]``: the pairs (e, j) closer than
    factor (r_e + r_j) + ``sigma`` [length] now, j not escaped, from the 27 cells around e of
    the outer list's build (``cstart`` (cells + 1,): cell c holds particles cstart[c] ..
    cstart[c + 1] in the current numbering; ``nc`` (3,) cells per box vector, at least 3;
    ``t`` (27, 3) :func:`gelgrain._kernels.cells.shift_table`: a neighbour cell across the
    box's faces brings its image shift), and the pairs of escaped particles in neighbouring
    cells now (each pair once). Each pair gets the shift to add to the second particle's
    position into ``ssh``; the escaped particles' positions go to ``xs`` (ne, 3). Returns the
    number of pairs: if more than ``sa`` holds, only those that fit were stored (the caller
    enlarges the arrays and calls again). Exact while the particles not escaped moved less
    than the cells' width minus the largest cutoff minus sigma since the build (positions
    are not wrapped in between, so a particle's cell image stays its own)."""
    n0, n1, n2 = nc[0], nc[1], nc[2]
    m = 0
    cap = sa.shape[0]
    w = np.empty((ne, 3))  # the escaped particles' positions wrapped into the box
    ec = np.empty((ne, 3), np.int64)  # and their cells
    for a in range(ne):
        e = elist[a]
        x0 = xd[e, 0]
        x1 = xd[e, 1]
        x2 = xd[e, 2]
        re = xd[e, 3]
        xs[a, 0] = x0
        xs[a, 1] = x1
        xs[a, 2] = x2
        f0, f1, f2 = _frac(x0, x1, x2, h)
        k0 = np.floor(f0 + 0.5)
        k1 = np.floor(f1 + 0.5)
        k2 = np.floor(f2 + 0.5)
        # h (k0, k1, k2): x_e minus its wrapped position
        b0 = h[0, 0] * k0 + h[0, 1] * k1 + h[0, 2] * k2
        b1 = h[1, 1] * k1 + h[1, 2] * k2
        b2 = h[2, 2] * k2
        w[a, 0] = x0 - b0
        w[a, 1] = x1 - b1
        w[a, 2] = x2 - b2
        c = cell_index(f0 - k0, f1 - k1, f2 - k2, n0, n1, n2)
        c2 = c % n2
        c1 = (c // n2) % n1
        c0 = c // (n1 * n2)
        ec[a, 0] = c0
        ec[a, 1] = c1
        ec[a, 2] = c2
        for d0 in range(-1, 2):
            g0, i0 = _wrap_cell(c0 + d0, n0)
            for d1 in range(-1, 2):
                g1, i1 = _wrap_cell(c1 + d1, n1)
                for d2 in range(-1, 2):
                    g2, i2 = _wrap_cell(c2 + d2, n2)
                    code = 9 * (i0 + 1) + 3 * (i1 + 1) + (i2 + 1)
                    t0 = t[code, 0]
                    t1 = t[code, 1]
                    t2 = t[code, 2]
                    cell = (g0 * n1 + g1) * n2 + g2
                    y0 = t0 - w[a, 0]
                    y1 = t1 - w[a, 1]
                    y2 = t2 - w[a, 2]
                    for j in range(cstart[cell], cstart[cell + 1]):
                        dx = xd[j, 0] + y0
                        dy = xd[j, 1] + y1
                        dz = xd[j, 2] + y2
                        cut = factor * (re + xd[j, 3]) + sigma
                        if dx * dx + dy * dy + dz * dz < cut * cut and mask[j] == 0:
                            if m < cap:
                                sa[m] = e
                                sb[m] = j
                                ssh[m, 0] = t0 + b0
                                ssh[m, 1] = t1 + b1
                                ssh[m, 2] = t2 + b2
                            m += 1
    # pairs of escaped particles: those in neighbouring cells now, with the cells' image,
    # each once (b after a in elist's order), from the escaped particles sorted by cell
    ecell = np.empty(ne, np.int64)
    for a in range(ne):
        ecell[a] = (ec[a, 0] * n1 + ec[a, 1]) * n2 + ec[a, 2]
    order = np.argsort(ecell, kind="mergesort")
    sc = ecell[order]
    for a in range(ne):
        ea = elist[a]
        for d0 in range(-1, 2):
            g0, i0 = _wrap_cell(ec[a, 0] + d0, n0)
            for d1 in range(-1, 2):
                g1, i1 = _wrap_cell(ec[a, 1] + d1, n1)
                for d2 in range(-1, 2):
                    g2, i2 = _wrap_cell(ec[a, 2] + d2, n2)
                    code = 9 * (i0 + 1) + 3 * (i1 + 1) + (i2 + 1)
                    cell = (g0 * n1 + g1) * n2 + g2
                    for q in range(np.searchsorted(sc, cell),
                                   np.searchsorted(sc, cell, side="right")):
                        b = order[q]
                        if b <= a:
                            continue
                        eb = elist[b]
                        dx = w[b, 0] + t[code, 0] - w[a, 0]
                        dy = w[b, 1] + t[code, 1] - w[a, 1]
                        dz = w[b, 2] + t[code, 2] - w[a, 2]
                        cut = factor * (xd[ea, 3] + xd[eb, 3]) + sigma
                        if dx * dx + dy * dy + dz * dz < cut * cut:
                            if m < cap:
                                sa[m] = ea
                                sb[m] = eb
                                ssh[m, 0] = dx - (xd[eb, 0] - xd[ea, 0])
                                ssh[m, 1] = dy - (xd[eb, 1] - xd[ea, 1])
                                ssh[m, 2] = dz - (xd[eb, 2] - xd[ea, 2])
                            m += 1
    return m


@njit(**NJIT_NP)
def _side_loop(general, xd, f, sa, sb, ssh, m, species, ns, tab, k):
    """The pairs of :func:`side_forces`; ``general`` a literal (one loop each). The pairs of
    one escaped particle follow each other: its force is a running sum, added once it
    changes (no store-to-load chain through f[a])."""
    e = 0.0
    if m == 0:
        return e
    prev = sa[0]
    fx = 0.0
    fy = 0.0
    fz = 0.0
    for p in range(m):
        a = sa[p]
        b = sb[p]
        if a != prev:
            f[prev, 0] += fx
            f[prev, 1] += fy
            f[prev, 2] += fz
            fx = 0.0
            fy = 0.0
            fz = 0.0
            prev = a
        dx = xd[b, 0] + ssh[p, 0] - xd[a, 0]
        dy = xd[b, 1] + ssh[p, 1] - xd[a, 1]
        dz = xd[b, 2] + ssh[p, 2] - xd[a, 2]
        c, t = _coef(general, dx * dx + dy * dy + dz * dz, xd[a, 3] + xd[b, 3], a, b, species,
                     ns, tab, k)
        e += t
        fx += c * dx
        fy += c * dy
        fz += c * dz
        f[b, 0] -= c * dx
        f[b, 1] -= c * dy
        f[b, 2] -= c * dz
    f[prev, 0] += fx
    f[prev, 1] += fy
    f[prev, 2] += fz
    return e


@njit(**NJIT_NP)
def side_forces(xd, f, sa, sb, ssh, m, species, ns, tab, k_uniform):
    """Forces of the side list's ``m`` pairs added into ``f`` (both particles, real rows), in
    order; returns their energy. The same pair terms as the main kernel
    (:func:`gelgrain._kernels.pair._coef`: the plain repulsion of stiffness ``k_uniform`` if
    > 0, else the species table ``tab`` of ``ns`` species)."""
    if k_uniform > 0.0:
        return 0.5 * k_uniform * _side_loop(False, xd, f, sa, sb, ssh, m, species, ns, tab,
                                            k_uniform)
    return 0.5 * _side_loop(True, xd, f, sa, sb, ssh, m, species, ns, tab, 1.0)
