"""FIRE energy minimisation with the whole loop, neighbour-list rebuilds included, in numba.

Two variants share one kernel:

* ``variant = 0``: FIRE of Bitzek et al., PRL 97, 170201 (2006), velocity-Verlet MD steps
  (the form used by JAX MD ``fire_descent`` and LAMMPS ``fire/old``).
* ``variant = 1``: FIRE 2.0 of Guenole et al., Comput. Mater. Sci. 175, 109584 (2020):
  semi-implicit Euler, half step back on P <= 0, initial delay, minimum time step.

Stop reasons (returned as an int): 1 max |F_i| < ftol, 2 total energy < etol, 3 step cap.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .._config import NJIT, NJIT_PAR
from .box import wrap_positions
from .cells import build_list, max_displacement2, shift_table, spatial_order
from .pair import forces_full

REASON_FORCE = 1
REASON_ENERGY = 2
REASON_MAX_STEPS = 3

# indices into the params array
P_DT0, P_DTMAX, P_DTMIN, P_NMIN, P_FINC, P_FDEC, P_ALPHA0, P_FALPHA, P_MASS = range(9)
N_PARAMS = 9

_NCHUNK = 64


@njit(**NJIT_PAR)
def _dots(f, v):
    """Return (F.v, |F|^2, |v|^2, max_i |F_i|^2) in one parallel pass."""
    n = f.shape[0]
    part = np.zeros((_NCHUNK, 4))
    for c in prange(_NCHUNK):
        lo = c * n // _NCHUNK
        hi = (c + 1) * n // _NCHUNK
        p = 0.0
        ff = 0.0
        vv = 0.0
        fm = 0.0
        for i in range(lo, hi):
            f0 = f[i, 0]
            f1 = f[i, 1]
            f2 = f[i, 2]
            fi2 = f0 * f0 + f1 * f1 + f2 * f2
            p += f0 * v[i, 0] + f1 * v[i, 1] + f2 * v[i, 2]
            ff += fi2
            vv += v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2]
            if fi2 > fm:
                fm = fi2
        part[c, 0] = p
        part[c, 1] = ff
        part[c, 2] = vv
        part[c, 3] = fm
    return (np.sum(part[:, 0]), np.sum(part[:, 1]), np.sum(part[:, 2]), np.max(part[:, 3]))


@njit(**NJIT_PAR)
def _axpy_mix(pos, v, f, dt, inv_m, a, b, mode):
    """In-place vector updates of one MD step.

    mode 0 (Verlet position): x += dt v + dt^2/2 f/m
    mode 1 (Verlet velocity half): v += dt/2 f/m
    mode 2 (mix): v = a v + b f
    mode 3 (Euler): v += dt f/m; v = a v + b f (b applies after), x += dt v
    mode 4 (half step back): x -= dt/2 v; v = 0
    """
    n = pos.shape[0]
    for i in prange(n):
        for d in range(3):
            if mode == 0:
                pos[i, d] += dt * v[i, d] + 0.5 * dt * dt * f[i, d] * inv_m
            elif mode == 1:
                v[i, d] += 0.5 * dt * f[i, d] * inv_m
            elif mode == 2:
                v[i, d] = a * v[i, d] + b * f[i, d]
            elif mode == 3:
                vv = v[i, d] + dt * f[i, d] * inv_m
                vv = a * vv + b * f[i, d]
                v[i, d] = vv
                pos[i, d] += dt * vv
            else:
                pos[i, d] -= 0.5 * dt * v[i, d]
                v[i, d] = 0.0


@njit(**NJIT)
def fire_minimize(pos, images, diam, species, kmat, kamat, rcmat, shift, h, factor, skin,
                  ftol, etol, max_steps, params, variant):
    """Minimise the energy in place. Returns (steps, reason, energy, fmax, rebuilds, status).

    The particles are sorted by cell internally (memory locality) and put back in their order
    at the end, so the caller sees no reordering.
    """
    order = spatial_order(pos, h, factor * np.max(diam) + skin)
    p_pos = pos[order]
    p_img = images[order]
    p_diam = diam[order]
    p_spec = species[order]
    out = _fire_core(p_pos, p_img, p_diam, p_spec, kmat, kamat, rcmat, shift, h, factor, skin,
                     ftol, etol, max_steps, params, variant)
    pos[order] = p_pos
    images[order] = p_img
    return out


@njit(**NJIT)
def _fire_core(pos, images, diam, species, kmat, kamat, rcmat, shift, h, factor, skin,
               ftol, etol, max_steps, params, variant):
    n = pos.shape[0]
    t = shift_table(h)
    wrap_positions(pos, images, h)
    start, nbr, code, status = build_list(pos, diam, h, factor, skin, False)
    if status != 0:
        return 0, 0, np.nan, np.nan, 0, status
    ref = pos.copy()
    f = np.zeros((n, 3))
    ep = np.zeros(n)
    v = np.zeros((n, 3))
    e = forces_full(pos, diam, species, kmat, kamat, rcmat, shift, start, nbr, code, t, f, ep)
    dt = params[P_DT0]
    dtmax = params[P_DTMAX]
    dtmin = params[P_DTMIN]
    nmin = params[P_NMIN]
    finc = params[P_FINC]
    fdec = params[P_FDEC]
    alpha0 = params[P_ALPHA0]
    falpha = params[P_FALPHA]
    inv_m = 1.0 / params[P_MASS]
    alpha = alpha0
    npos = 0
    rebuilds = 1
    lim2 = (0.5 * skin) ** 2
    reason = REASON_MAX_STEPS
    ftol2 = ftol * ftol
    fmax2 = 0.0
    step = 0
    while True:
        p, ff, vv, fmax2 = _dots(f, v)
        if not (np.isfinite(e) and np.isfinite(ff)):
            return step, 0, e, np.sqrt(fmax2), rebuilds, 1
        if e < etol:
            reason = REASON_ENERGY
            break
        if fmax2 < ftol2:
            reason = REASON_FORCE
            break
        if step >= max_steps:
            reason = REASON_MAX_STEPS
            break
        if variant == 1:
            # FIRE 2.0
            if p > 0.0:
                npos += 1
                if npos > nmin:
                    dt = min(dt * finc, dtmax)
                    alpha *= falpha
            else:
                npos = 0
                if step >= nmin:
                    if dt * fdec >= dtmin:
                        dt *= fdec
                    alpha = alpha0
                _axpy_mix(pos, v, f, dt, inv_m, 0.0, 0.0, 4)
                vv = 0.0
            # semi-implicit Euler with mixing when P > 0
            if p > 0.0 and ff > 0.0:
                # |v| after the velocity update is not known before it; use the standard
                # approximation of mixing with the pre-update norms (as LAMMPS does)
                a = 1.0 - alpha
                b = alpha * np.sqrt(vv / ff)
            else:
                a = 1.0
                b = 0.0
            _axpy_mix(pos, v, f, dt, inv_m, a, b, 3)
        else:
            # classic FIRE with velocity Verlet
            _axpy_mix(pos, v, f, dt, inv_m, 0.0, 0.0, 0)
            _axpy_mix(pos, v, f, dt, inv_m, 0.0, 0.0, 1)
        if max_displacement2(pos, ref) > lim2:
            wrap_positions(pos, images, h)
            start, nbr, code, status = build_list(pos, diam, h, factor, skin, False)
            if status != 0:
                return step, 0, e, np.sqrt(fmax2), rebuilds, status
            ref[:, :] = pos
            rebuilds += 1
        e = forces_full(pos, diam, species, kmat, kamat, rcmat, shift, start, nbr, code, t, f, ep)
        if variant == 0:
            _axpy_mix(pos, v, f, dt, inv_m, 0.0, 0.0, 1)
            p, ff, vv, fmax2 = _dots(f, v)
            if ff > 0.0:
                _axpy_mix(pos, v, f, dt, inv_m, 1.0 - alpha, alpha * np.sqrt(vv / ff), 2)
            p, ff, vv, fmax2 = _dots(f, v)
            if p > 0.0:
                npos += 1
                if npos > nmin:
                    dt = min(dt * finc, dtmax)
                    alpha *= falpha
            else:
                npos = 0
                dt *= fdec
                alpha = alpha0
                v[:, :] = 0.0
        step += 1
    wrap_positions(pos, images, h)
    return step, reason, e, np.sqrt(fmax2), rebuilds, 0
