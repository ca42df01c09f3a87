"""Wrapping into a triclinic box given as an upper-triangular matrix ``h``.

The columns of ``h`` are the box vectors a1 = (Lx, 0, 0), a2 = (xy Ly, Ly, 0),
a3 = (xz Lz, yz Lz, Lz) (HOOMD/GSD convention); positions lie in [-1/2, 1/2) in fractional
coordinates.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .._config import NJIT, NJIT_NP, NJIT_PAR


@njit(**NJIT_NP)
def _frac(dx, dy, dz, h):
    """Fractional coordinates of (dx, dy, dz) for an upper-triangular ``h``."""
    sz = dz / h[2, 2]
    sy = (dy - h[1, 2] * sz) / h[1, 1]
    sx = (dx - h[0, 1] * sy - h[0, 2] * sz) / h[0, 0]
    return sx, sy, sz


@njit(**NJIT_NP)
def wrap_one(pos, images, h, i):
    """Wrap row i of ``pos`` into the box in place, add the crossing to ``images[i]``; returns
    the wrapped fractional coordinates (each in [-1/2, 1/2) up to rounding). Numpy's error
    model: compiled with Python's, every call from a loop over particles kept numba's
    reference counting (36 ns per call, see docs/architecture.md)."""
    sx, sy, sz = _frac(pos[i, 0], pos[i, 1], pos[i, 2], h)
    nx = np.floor(sx + 0.5)
    ny = np.floor(sy + 0.5)
    nz = np.floor(sz + 0.5)
    pos[i, 0] -= h[0, 0] * nx + h[0, 1] * ny + h[0, 2] * nz
    pos[i, 1] -= h[1, 1] * ny + h[1, 2] * nz
    pos[i, 2] -= h[2, 2] * nz
    images[i, 0] += np.int64(nx)
    images[i, 1] += np.int64(ny)
    images[i, 2] += np.int64(nz)
    return sx - nx, sy - ny, sz - nz


@njit(**NJIT_PAR)
def wrap_positions(pos, images, h):
    """Wrap ``pos`` (N, 3+) into the box in place and add the crossings to ``images`` (N, 3)."""
    for i in prange(pos.shape[0]):
        wrap_one(pos, images, h, i)


@njit(**NJIT)
def wrap_positions_serial(pos, images, h):
    """Serial :func:`wrap_positions` (no thread start-up cost; used when building a Packing)."""
    for i in range(pos.shape[0]):
        wrap_one(pos, images, h, i)
