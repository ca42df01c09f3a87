"""FIRE's list management: the rebuild (wrap, renumbering in cell order, ghost-row half list),
the outer list's layout, and the list events of the two-level list (inner-list filterings,
hand-overs to the outer list, escapes of the fastest movers and their side list;
:func:`gelgrain._kernels.fire.driver.fire_minimize` has the rules).
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

from ..._config import NJIT, NJIT_PAR
from ..box import wrap_one, wrap_positions
from ..cells import (
    _stable_order,
    build_list,
    build_sorted_half,
    cell_index,
    ghost_rows,
    pair_displacement_bound2,
    pair_rows,
    perpendicular_widths,
    shift_table,
    split_rows,
)
from ..escape import escape_scan, side_build
from ..pair import chunk_bounds, chunk_layout, head_splits, update_ghosts
from ..wavefront import block_needs, block_pairs, n_blocks
from .passes import zero_reach
from .records import Grains, Outer

# an inner list that lasted fewer steps than this is not filtered again until the next build
# (a filtering costs about 0.7 force evaluations and saves about 0.3 per step)
_FAST_STEPS = 4
# escaped particles of the two-level list (module escape): escaped at a filtering when they
# moved more than _ESC_OUTER skin since the outer list's build or _ESC_INNER inner since the
# last filtering; side-list skin _ESC_SIDE skin; at most max(_ESC_MIN, N / _ESC_FRACTION)
_ESC_OUTER = 1.0 / 3.0
_ESC_INNER = 0.3
_ESC_SIDE = 1.0 / 3.0
_ESC_MIN = 8
_ESC_FRACTION = 512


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
        # (np.bool_(True), not the literal True: the specialization the Python callers use)
        start, nb0, cd0, status = build_list(xs[:n], 2.0 * xs[:n, 3], h, factor, skin,
                                             np.bool_(True))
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
def _outer(start, rows, nbr, gsrc, gshift, cstart, nchunk, n, may_sweep):
    """The :class:`~.records.Outer` of a list built from the cells: its ``nchunk`` force
    chunks, each chunk's head rows (their forces go to its buffer, the others' into f;
    pair.py), the buffers' reach (the heads' pairs), the first pair past each head, and the
    force chunks' row blocks (module wavefront: what each block needs updated, only if the
    run may sweep, ``may_sweep``)."""
    bounds = chunk_bounds(start, nchunk)
    heads, hs, reach = chunk_layout(start, rows, nbr, bounds, n, gsrc.shape[0])
    need, ext = _block_needs_if(may_sweep, start, nbr, bounds, n, gsrc)
    return Outer(start, rows, nbr, gsrc, gshift, cstart, bounds, heads, hs, reach, need, ext)


@njit(**NJIT)
def _list_choice(step, disp2, us, lim2, lim, on, last_list, xd, n, gsrc, ref, ref_o, mask,
                 elist, ne, u1o, w_side, sigma, cf):
    """What the list event of this step does, once the update moved the particles past the
    list's bound (``disp2`` > ``lim2``) or the side list's (``us``: the others' bound, as in
    escape): (full, refilter, side, outer, on, lim, ne, u1o, w_side). ``full``: rebuild
    from the cells; ``refilter``: filter the inner list again (the fastest movers escape
    now, escape_scan); ``side``: rebuild the side list; ``outer``: fast motion, a filtering
    would not pay: the outer list alone (if it is still valid, and none escaped) until the
    next build (``ref`` reset to the outer list's positions)."""
    full = True
    refilter = False
    side = False
    outer = False
    if disp2 <= lim2:
        # the side list alone, unless the outer list's cells no longer cover the others'
        # displacements since its build
        full = sigma + u1o + us > cf.slack
        side = not full
        w_side = us
    elif on:
        if step - last_list < _FAST_STEPS:
            left = cf.skin - np.sqrt(pair_displacement_bound2(xd[:n, :3], ref_o))
            on = False
            full = left <= 0.0 or ne > 0
            if not full:
                outer = True
                lim = cf.skin
                ref[:, :] = ref_o
        else:
            # an inner list filtered now stays exact while its own bound stays below both
            # inner and what the outer list has left, skin - (u_1 + u_2) since its build,
            # over the particles not escaped (the fast movers escape now)
            if cf.esc_on:
                ne, b2o, u1o = escape_scan(xd, n, ref_o, ref, cf.th_o2, cf.th_f2, mask, gsrc,
                                           elist, ne)
            else:
                b2o = pair_displacement_bound2(xd[:n, :3], ref_o)
            left = cf.skin - np.sqrt(b2o)
            full = left < 0.5 * cf.inner or (ne > 0 and sigma + u1o > cf.slack)
            refilter = not full
            side = refilter and ne > 0
            w_side = 0.0
            lim = min(cf.inner, left)
    return full, refilter, side, outer, on, lim, ne, u1o, w_side


@njit(**NJIT)
def _rebuild(step, g, o, n, on, last_list, rows_i, nbr_i, f, fbuf, mask, ne, ref, ref_o, cf):
    """A list build from the cells at ``step``: the grains renumbered, the outer list and its
    layout (:func:`_outer`), the force arrays grown if the ghosts no longer fit (``mask``
    cleared if particles had escaped, ``ne``), a new reach of the buffers zeroed, and the
    inner list again (``on``; ``rows_i``, ``nbr_i`` grown) unless the last outer list lasted
    only a few steps. Returns (status, g, o, on, lim, rows_i, nbr_i, f, fbuf, mask); the
    reference positions ``ref`` and ``ref_o`` are set in place."""
    cap = o.nbr.shape[0] + o.nbr.shape[0] // 10 + 1024
    xd, images, species, v, perm, start, rows, nbr, gsrc, gshift, status, cstart = (
        _resort_build(g.xd, n, g.images, g.species, g.v, g.perm, cf.h, cf.nc, cf.factor,
                      cf.skin, cap))
    g = Grains(xd, images, species, v, perm)
    if status != 0:
        return status, g, o, on, cf.skin, rows_i, nbr_i, f, fbuf, mask
    o = _outer(start, rows, nbr, gsrc, gshift, cstart, cf.nchunk, n, cf.may_sweep)
    ng = o.gsrc.shape[0]
    if f.shape[0] < n + ng:
        f = np.zeros((n + ng + ng // 4 + 64, 3))
        fbuf = np.empty((cf.nchunk - 1, f.shape[0], 3))
        mask = np.zeros(f.shape[0], np.uint8)
    elif ne > 0:
        mask[:] = 0
    zero_reach(fbuf, o.reach, n)
    lim = cf.skin
    # the inner list again, unless the last outer list lasted only a few steps
    on = cf.two and (on or step - last_list >= 2 * _FAST_STEPS)
    if on:
        if rows_i.shape[0] < o.rows.shape[0]:
            rows_i = np.empty_like(o.rows)
            nbr_i = np.empty_like(o.nbr)
        ref_o[:, :] = g.xd[:n, :3]
        lim = cf.inner
    ref[:, :] = g.xd[:n, :3]
    return status, g, o, on, lim, rows_i, nbr_i, f, fbuf, mask


@njit(**NJIT)
def _side_list(xd, o, mask, elist, ne, xs, sigma, sa, sb, ssh, cf):
    """The side list of the escaped particles ``elist[:ne]`` (escape.side_build), its arrays
    (sa, sb, ssh) grown if they were too short: (nsp, sa, sb, ssh)."""
    nsp = side_build(xd, cf.h, cf.tshift, cf.nc, o.cstart, mask, elist, ne, xs, cf.factor,
                     sigma, sa, sb, ssh)
    if nsp > sa.shape[0]:
        sa = np.empty(2 * nsp, np.int64)
        sb = np.empty(2 * nsp, np.int64)
        ssh = np.empty((2 * nsp, 3))
        nsp = side_build(xd, cf.h, cf.tshift, cf.nc, o.cstart, mask, elist, ne, xs, cf.factor,
                         sigma, sa, sb, ssh)
    return nsp, sa, sb, ssh
