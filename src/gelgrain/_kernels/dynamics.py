"""Overdamped (Brownian-free, T = 0) dynamics: dx/dt = F / gamma, explicit Euler steps."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .._config import FORCE_CHUNKS, NJIT, NJIT_PAR
from .cells import cell_grid, pair_bound2, top_two
from .fire import resort_and_build
from .pair import chunk_bounds, forces_sorted, uniform_repulsion, update_ghosts

_NCHUNK = 64


@njit(**NJIT_PAR)
def _euler(pos, f, ext, c, ref):
    """x += c (f + ext) for the N real particles (rows of ``ext``; ``pos`` and ``f`` may have
    ghost rows after them); returns (u_1 + u_2)^2, u_1 and u_2 the two largest displacements
    from ``ref`` (:func:`gelgrain._kernels.cells.pair_bound2`; rebuild above skin^2)."""
    n = ext.shape[0]
    part = np.zeros((_NCHUNK, 2))
    for ch in prange(_NCHUNK):
        best = 0.0
        second = 0.0
        for i in range(ch * n // _NCHUNK, (ch + 1) * n // _NCHUNK):
            d2 = 0.0
            for d in range(3):
                x = pos[i, d] + c * (f[i, d] + ext[i, d])
                pos[i, d] = x
                dd = x - ref[i, d]
                d2 += dd * dd
            best, second = top_two(d2, best, second)
        part[ch, 0] = best
        part[ch, 1] = second
    return pair_bound2(part)


@njit(**NJIT)
def overdamped_run(pos, images, diam, species, kmat, kamat, rcmat, shift, h, factor, skin,
                   dt, gamma, n_steps, ext):
    """Advance ``n_steps`` Euler steps in place with a constant external force ``ext`` (N, 3).

    Returns (energy, rebuilds, status). Particles are renumbered in cell order at every list
    rebuild (see :func:`gelgrain._kernels.fire.resort_and_build`) and put back at the end.
    """
    n = pos.shape[0]
    xd = np.empty((n, 4))
    xd[:, :3] = pos
    xd[:, 3] = 0.5 * diam
    nc = cell_grid(h, factor * np.max(diam) + skin)
    perm = np.arange(n)
    xd, img, spec, ex, perm, start, rows, nbr, gsrc, gshift, status = resort_and_build(
        xd, n, images.copy(), species.copy(), ext.copy(), perm, h, nc, factor, skin, 0)
    if status != 0:
        return np.nan, 0, status
    bounds = chunk_bounds(start, FORCE_CHUNKS)
    ng = gsrc.shape[0]
    fbuf = np.empty((FORCE_CHUNKS, n + ng, 3))
    f = np.zeros((n + ng, 3))
    ku = uniform_repulsion(kmat, kamat, spec)
    ref = xd[:n, :3].copy()
    lim2 = skin * skin  # against (u_1 + u_2)^2 of _euler
    rebuilds = 1
    c = dt / gamma
    e = 0.0
    for _ in range(n_steps):
        e = forces_sorted(xd, spec, kmat, kamat, rcmat, shift, start, rows, nbr, bounds, fbuf,
                          f, ku, n, gsrc)
        if not np.isfinite(e):
            status = 1
            break
        if _euler(xd, f, ex, c, ref) > lim2:
            cap = nbr.shape[0] + nbr.shape[0] // 10 + 1024
            xd, img, spec, ex, perm, start, rows, nbr, gsrc, gshift, status = resort_and_build(
                xd, n, img, spec, ex, perm, h, nc, factor, skin, cap)
            if status != 0:
                break
            bounds = chunk_bounds(start, FORCE_CHUNKS)
            ng = gsrc.shape[0]
            if f.shape[0] != n + ng:
                f = np.zeros((n + ng, 3))
                fbuf = np.empty((FORCE_CHUNKS, n + ng, 3))
            ref = xd[:n, :3].copy()
            rebuilds += 1
        else:
            update_ghosts(xd, n, gsrc, gshift)
    if status == 0:
        cap = nbr.shape[0] + nbr.shape[0] // 10 + 1024
        xd, img, spec, ex, perm, start, rows, nbr, gsrc, gshift, status = resort_and_build(
            xd, n, img, spec, ex, perm, h, nc, factor, skin, cap)
        if status == 0:
            bounds = chunk_bounds(start, FORCE_CHUNKS)
            ng = gsrc.shape[0]
            f = np.zeros((n + ng, 3))
            fbuf = np.empty((FORCE_CHUNKS, n + ng, 3))
            e = forces_sorted(xd, spec, kmat, kamat, rcmat, shift, start, rows, nbr, bounds,
                              fbuf, f, ku, n, gsrc)
    for q in range(n):
        i = perm[q]
        for a in range(3):
            pos[i, a] = xd[q, a]
            images[i, a] = img[q, a]
    return e, rebuilds, status
