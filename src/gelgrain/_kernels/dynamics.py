"""Overdamped (Brownian-free, T = 0) dynamics: dx/dt = F / gamma, explicit Euler steps."""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .._config import FORCE_CHUNKS, NJIT, NJIT_PAR
from .box import wrap_positions
from .cells import build_list, shift_table, spatial_order
from .pair import chunk_bounds, forces_auto, uniform_repulsion

_NCHUNK = 64


@njit(**NJIT_PAR)
def _euler(pos, f, ext, c, ref):
    """x += c (f + ext); returns the largest squared displacement from ``ref``."""
    n = pos.shape[0]
    part = np.zeros(_NCHUNK)
    for ch in prange(_NCHUNK):
        best = 0.0
        for i in range(ch * n // _NCHUNK, (ch + 1) * n // _NCHUNK):
            d2 = 0.0
            for d in range(3):
                x = pos[i, d] + c * (f[i, d] + ext[i, d])
                pos[i, d] = x
                dd = x - ref[i, d]
                d2 += dd * dd
            if d2 > best:
                best = d2
        part[ch] = best
    return np.max(part)


@njit(**NJIT)
def overdamped_run(pos, images, diam, species, kmat, kamat, rcmat, shift, h, factor, skin,
                   dt, gamma, n_steps, ext):
    """Advance ``n_steps`` Euler steps in place with a constant external force ``ext`` (N, 3).

    Returns (energy, rebuilds, status). Particles are sorted by cell internally and restored.
    """
    order = spatial_order(pos, h, factor * np.max(diam) + skin)
    p_pos = pos[order]
    p_img = images[order]
    out = _overdamped_core(p_pos, p_img, diam[order], species[order], kmat, kamat, rcmat, shift,
                           h, factor, skin, dt, gamma, n_steps, ext[order])
    pos[order] = p_pos
    images[order] = p_img
    return out


@njit(**NJIT)
def _overdamped_core(pos, images, diam, species, kmat, kamat, rcmat, shift, h, factor, skin,
                     dt, gamma, n_steps, ext):
    n = pos.shape[0]
    t = shift_table(h)
    xd = np.empty((n, 4))
    xd[:, :3] = pos
    xd[:, 3] = 0.5 * diam
    wrap_positions(xd, images, h)
    start, nbr, code, status = build_list(xd, diam, h, factor, skin, True)
    if status != 0:
        return np.nan, 0, status
    bounds = chunk_bounds(start, FORCE_CHUNKS)
    fbuf = np.empty((FORCE_CHUNKS, n, 3))
    ku = uniform_repulsion(kmat, kamat, species)
    ref = xd.copy()
    f = np.zeros((n, 3))
    lim2 = (0.5 * skin) ** 2
    rebuilds = 1
    c = dt / gamma
    e = 0.0
    status = 0
    for _ in range(n_steps):
        e = forces_auto(xd, species, kmat, kamat, rcmat, shift, start, nbr, code, t, bounds, fbuf,
                        f, ku)
        if not np.isfinite(e):
            status = 1
            break
        if _euler(xd, f, ext, c, ref) > lim2:
            wrap_positions(xd, images, h)
            start, nbr, code, status = build_list(xd, diam, h, factor, skin, True)
            if status != 0:
                break
            bounds = chunk_bounds(start, FORCE_CHUNKS)
            ref[:, :] = xd
            rebuilds += 1
    if status == 0:
        wrap_positions(xd, images, h)
        start, nbr, code, status = build_list(xd, diam, h, factor, skin, True)
        bounds = chunk_bounds(start, FORCE_CHUNKS)
        e = forces_auto(xd, species, kmat, kamat, rcmat, shift, start, nbr, code, t, bounds, fbuf,
                        f, ku)
    pos[:, :] = xd[:, :3]
    return e, rebuilds, status
