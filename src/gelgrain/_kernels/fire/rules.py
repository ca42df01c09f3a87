"""FIRE's decision rules: the velocity mixing and time-step adaptation of the two minimisers,
the stop tests, and the layout of the ``params`` and ``state`` arrays.

* ``variant = 0``: FIRE of Bitzek et al., PRL 97, 170201 (2006), velocity-Verlet MD steps
  (the form used by JAX MD ``fire_descent`` and LAMMPS ``fire/old``): the mixing of the next
  update is decided after a step (:func:`_fire_decide`).
* ``variant = 1``: FIRE 2.0 of Guenole et al., Comput. Mater. Sci. 175, 109584 (2020):
  semi-implicit Euler, half step back on P <= 0, initial delay, minimum time step; decided
  before a step (:func:`_fire2_decide`).
* ``variant = 2`` (``VARIANT_OVERDAMPED``): overdamped Euler steps at a fixed dt, nothing to
  decide.

The driver and every member of the thread team take the same decisions from the same sums,
through these functions, so their runs are bitwise the same.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..._config import NJIT

REASON_FORCE = 1
REASON_ENERGY = 2
REASON_MAX_STEPS = 3
# not a stop reason: the energy or the forces are not finite (status 1)
STOP_NOT_FINITE = -1

VARIANT_OVERDAMPED = 2

# update modes of the passes (gelgrain._kernels.fire.passes._update_chunk)
MODE_VERLET, MODE_EULER, MODE_OVERDAMPED = range(3)

# indices into the params array
P_DT0, P_DTMAX, P_DTMIN, P_NMIN, P_FINC, P_FDEC, P_ALPHA0, P_FALPHA, P_MASS = range(9)
N_PARAMS = 9

# indices into the state array carried between calls
S_DT, S_ALPHA, S_NPOS, S_MIXA, S_MIXB, S_ZERO, S_STEPS = range(7)
N_STATE = 7


@njit(**NJIT)
def _stop(e, ff, fmax2, step, max_steps, etol, ftol2):
    """The stop tests before a step, in order: STOP_NOT_FINITE (E or |F|^2 not finite),
    REASON_ENERGY (E < etol), REASON_FORCE (max |F_i|^2 < ftol^2), REASON_MAX_STEPS (the step
    cap); 0: go on."""
    if not (np.isfinite(e) and np.isfinite(ff)):
        return STOP_NOT_FINITE
    if e < etol:
        return REASON_ENERGY
    if fmax2 < ftol2:
        return REASON_FORCE
    if step >= max_steps:
        return REASON_MAX_STEPS
    return 0


@njit(**NJIT)
def _downhill(dt, alpha, npos, params):
    """Both variants on P > 0: one more step downhill; past N_min of them in a row, dt grows
    (up to dt_max) and alpha shrinks. Returns (dt, alpha, N_P>0)."""
    npos += 1
    if npos > params[P_NMIN]:
        dt = min(dt * params[P_FINC], params[P_DTMAX])
        alpha *= params[P_FALPHA]
    return dt, alpha, npos


@njit(**NJIT)
def _fire2_decide(p, ff, vv, dt, alpha, npos, steps, params):
    """FIRE 2.0's decision before a step (Guenole 2020, as in LAMMPS min_style fire), on
    P = F.v, |F|^2, |v|^2 of the last: returns the new (dt, alpha, N_P>0) and the update's
    mixing a, b and half step back. ``steps``: steps made before this one."""
    halfback = False
    if p > 0.0:
        dt, alpha, npos = _downhill(dt, alpha, npos, params)
        a = 1.0 - alpha
        b = alpha * np.sqrt(vv / ff) if ff > 0.0 else 0.0
    else:
        npos = 0
        if steps >= params[P_NMIN]:
            if dt * params[P_FDEC] >= params[P_DTMIN]:
                dt *= params[P_FDEC]
            alpha = params[P_ALPHA0]
        halfback = steps > 0
        a = 1.0
        b = 0.0
    return dt, alpha, npos, a, b, halfback


@njit(**NJIT)
def _fire_decide(p, ff, vv, dt, alpha, npos, params):
    """Classic FIRE's decision after a step (Bitzek 2006, JAX MD ordering): the mixing a, b
    of the next update, then adapt on P after mixing. Returns the new (dt, alpha, N_P>0,
    a, b, zero); ``zero``: the next update zeroes the velocities instead."""
    if ff > 0.0:
        mix_a = 1.0 - alpha
        mix_b = alpha * np.sqrt(vv / ff)
        pm = mix_a * p + alpha * np.sqrt(vv * ff)
    else:
        mix_a = 1.0
        mix_b = 0.0
        pm = p
    zero = False
    if pm > 0.0:
        dt, alpha, npos = _downhill(dt, alpha, npos, params)
    else:
        npos = 0
        dt *= params[P_FDEC]
        alpha = params[P_ALPHA0]
        zero = True
    return dt, alpha, npos, mix_a, mix_b, zero


@njit(**NJIT)
def _next_update(variant, p, ff, vv, dt, alpha, npos, steps, mix_a, mix_b, zero, params):
    """The update of the next step: (dt, alpha, N_P>0, a, b, halfback, mode) for
    :func:`gelgrain._kernels.fire.passes._update` from the last step's P, |F|^2, |v|^2 (FIRE
    2.0 decides now; classic FIRE applies its pending mixing ``mix_a``, ``mix_b``, or zeroes
    the velocities, ``zero``, a = b = 0). ``steps``: steps made before this one."""
    a = 0.0
    b = 0.0
    halfback = False
    mode = MODE_VERLET
    if variant == VARIANT_OVERDAMPED:
        mode = MODE_OVERDAMPED
    elif variant == 1:
        dt, alpha, npos, a, b, halfback = _fire2_decide(p, ff, vv, dt, alpha, npos, steps,
                                                        params)
        mode = MODE_EULER
    elif not zero:
        a = mix_a
        b = mix_b
    return dt, alpha, npos, a, b, halfback, mode


@njit(**NJIT)
def _after_step(variant, p, ff, vv, dt, alpha, npos, mix_a, mix_b, zero, params):
    """FIRE's scalars after a step: classic FIRE decides its next mixing and adapts dt and
    alpha (:func:`_fire_decide`); the others keep them. Returns (dt, alpha, N_P>0, mix_a,
    mix_b, zero)."""
    if variant == 0:
        return _fire_decide(p, ff, vv, dt, alpha, npos, params)
    return dt, alpha, npos, mix_a, mix_b, zero


@njit(**NJIT)
def _put_fire_scalars(a, dt, alpha, npos, mix_a, mix_b, zero):
    """Store FIRE's scalars at S_DT..S_ZERO of ``a`` (``state`` or the team's array)."""
    a[S_DT] = dt
    a[S_ALPHA] = alpha
    a[S_NPOS] = npos
    a[S_MIXA] = mix_a
    a[S_MIXB] = mix_b
    a[S_ZERO] = 1.0 if zero else 0.0


@njit(**NJIT)
def _fire_scalars(a):
    """(dt, alpha, N_P>0, mix_a, mix_b, zero) from a FIRE state array (``state`` or the
    team's, which share indices S_DT..S_ZERO)."""
    return (a[S_DT], a[S_ALPHA], np.int64(a[S_NPOS]), a[S_MIXA], a[S_MIXB],
            a[S_ZERO] != 0.0)
