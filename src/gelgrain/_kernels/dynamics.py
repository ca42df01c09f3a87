"""Overdamped (Brownian-free, T = 0) dynamics: dx/dt = (F + F_ext) / gamma, explicit Euler.

The steps run in FIRE's loop (:func:`gelgrain._kernels.fire.fire_minimize`, variant
``VARIANT_OVERDAMPED``): the same force kernel, fused passes, ghost rows and two-level
neighbour list, so the dynamics is as fast per step as the minimiser.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._config import NJIT
from .fire import N_PARAMS, N_STATE, P_DT0, P_MASS, VARIANT_OVERDAMPED, fire_minimize


@njit(**NJIT)
def overdamped_run(pos, images, diam, species, kmat, kamat, rcmat, shift, h, factor, skin,
                   inner, dt, gamma, n_steps, ext, nchunk, serial, team, wave_mode):
    """Advance ``n_steps`` Euler steps x += dt / gamma (F + ext) in place, ``ext`` (N, 3) a
    constant external force, ``dt`` [time], ``gamma`` [force time / length]; pairs listed
    within factor (r_i + r_j) + ``skin`` and, with 0 < ``inner`` < ``skin``, a shorter inner
    list as in :func:`gelgrain._kernels.fire.fire_minimize` [length]; ``nchunk`` force
    chunks; ``serial``: numba runs on one thread (the passes' serial twins); ``team``: threads of
    the persistent region of the plain steps (0: none; :func:`gelgrain._config.team_threads`);
    ``wave_mode``: its wavefront steps (:func:`gelgrain._config.wave_mode`).

    Returns (energy at the final positions, rebuilds, filters, status, escaped); status 1: a
    non-finite energy or force (the positions reached are still written back).
    """
    params = np.zeros(N_PARAMS)
    params[P_DT0] = dt
    params[P_MASS] = gamma
    state = np.zeros(N_STATE)
    # (the variant as an int64 value, not a literal: the minimiser's own specialization, not
    # a second compile of the whole loop)
    out = fire_minimize(pos, images, diam, species, kmat, kamat, rcmat, shift, h, factor, skin,
                        inner, 0.0, -np.inf, n_steps, params, np.int64(VARIANT_OVERDAMPED),
                        ext.copy(), state, nchunk, serial, team, wave_mode)
    return out[2], out[4], out[5], out[6], out[7]
