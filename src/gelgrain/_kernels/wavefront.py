"""Row blocks of the force chunks, for FIRE's wavefront step.

A plain FIRE step makes three passes over the particles: the update (positions, velocities,
zeroed forces), the pair forces, the dot products. Once the arrays outgrow the last-level
cache (about 300 bytes per grain by count: N ~ 10^5 on a 32 MB L3) each pass brings them in
from memory again. The wavefront step (:func:`gelgrain._kernels.fire._wave_chunk`) makes the
first two one sweep: it updates the particles just ahead of the rows whose pairs it computes,
so the forces find the positions (and the zeroed forces) still in cache.

The rows of each force chunk (:func:`gelgrain._kernels.pair.chunk_bounds`) are cut into
blocks of ``BLOCK`` rows. Before block k of chunk c the sweep must have updated every particle
that the block's pairs touch: the block's rows, their second particles, and the sources of
their ghosts (:func:`gelgrain._kernels.cells.ghost_rows`). :func:`block_needs` finds, from the
outer list (a superset of every inner list filtered from it), for each block the end of the
particles of its own chunk it needs, and for each chunk the prefix of its particles that
other chunks' pairs touch: the prefixes are updated first (in a team, before a barrier), then
each chunk sweeps on. The energy is summed block by block in every FIRE force pass
(:func:`gelgrain._kernels.pair.forces_ranges_acc` over :func:`block_pairs`), so the wavefront
step and the plain passes give bitwise the same results.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._config import NJIT

# rows per block: ~1000 pairs, ~20 KB of positions and forces
BLOCK = 256


@njit(**NJIT)
def n_blocks(bounds):
    """Blocks per chunk: that of the largest chunk (``bounds`` (C + 1,))."""
    nb = 1
    for c in range(bounds.shape[0] - 1):
        nb = max(nb, (bounds[c + 1] - bounds[c] + BLOCK - 1) // BLOCK)
    return nb


@njit(**NJIT)
def block_needs(start, nbr, bounds, n, gsrc):
    """(need (C, B), ext (C,)) of the list ``start`` / ``nbr`` (CSR, ghost rows: entry j >= n
    is ghost j - n of source ``gsrc[j - n]``) split into the chunks ``bounds``: ``need[c, k]``
    is one past the largest particle of chunk c that block k of the chunk touches (its rows,
    second particles and ghost sources in the chunk; at least the block's end), ``ext[c]`` one
    past the largest particle of chunk c touched by another chunk's pairs (at least
    ``bounds[c]``)."""
    nfc = bounds.shape[0] - 1
    nb = n_blocks(bounds)
    need = np.empty((nfc, nb), np.int64)
    ext = bounds[:nfc].copy()
    for c in range(nfc):
        lo = bounds[c]
        hi = bounds[c + 1]
        for k in range(nb):
            r0 = min(lo + k * BLOCK, hi)
            r1 = min(r0 + BLOCK, hi)
            m = r1
            for p in range(start[r0], start[r1]):
                j = np.int64(nbr[p])
                s = j if j < n else gsrc[j - n]
                if lo <= s < hi:
                    m = max(m, s + 1)
                else:
                    b = np.searchsorted(bounds, s, side="right") - 1
                    ext[b] = max(ext[b], s + 1)
            need[c, k] = m
    return need, ext


@njit(**NJIT)
def block_pairs(rows, ranges, bounds, nb):
    """(C, nb + 1) first pair of each block of each chunk in a list whose chunk c holds the
    pairs ``ranges[c, 0]``..``ranges[c, 1]`` of ``rows``, sorted by row (the outer list or an
    inner list filtered from it); ``[c, nb]`` is the chunk's end."""
    nfc = bounds.shape[0] - 1
    bp = np.empty((nfc, nb + 1), np.int64)
    for c in range(nfc):
        p0 = ranges[c, 0]
        seg = rows[p0:ranges[c, 1]]
        for k in range(nb + 1):
            bp[c, k] = p0 + np.searchsorted(seg, min(bounds[c] + k * BLOCK, bounds[c + 1]))
    return bp
