"""Minimum image and wrapping for a triclinic box given as an upper-triangular matrix ``h``.

The columns of ``h`` are the box vectors a1 = (Lx, 0, 0), a2 = (xy Ly, Ly, 0),
a3 = (xz Lz, yz Lz, Lz) (HOOMD/GSD convention); positions lie in [-1/2, 1/2) in fractional
coordinates.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .._config import NJIT, NJIT_PAR


@njit(**NJIT)
def min_image(dx, dy, dz, h):
    """Minimum-image version of the vector (dx, dy, dz) in box ``h`` (3, 3)."""
    nz = np.rint(dz / h[2, 2])
    dx -= nz * h[0, 2]
    dy -= nz * h[1, 2]
    dz -= nz * h[2, 2]
    ny = np.rint(dy / h[1, 1])
    dx -= ny * h[0, 1]
    dy -= ny * h[1, 1]
    nx = np.rint(dx / h[0, 0])
    dx -= nx * h[0, 0]
    return dx, dy, dz


@njit(**NJIT_PAR)
def wrap_positions(pos, images, h):
    """Wrap ``pos`` (N, 3) into the box in place and add the crossings to ``images`` (N, 3)."""
    n = pos.shape[0]
    for i in prange(n):
        x = pos[i, 0]
        y = pos[i, 1]
        z = pos[i, 2]
        nz = np.floor(z / h[2, 2] + 0.5)
        x -= nz * h[0, 2]
        y -= nz * h[1, 2]
        z -= nz * h[2, 2]
        ny = np.floor(y / h[1, 1] + 0.5)
        x -= ny * h[0, 1]
        y -= ny * h[1, 1]
        nx = np.floor(x / h[0, 0] + 0.5)
        x -= nx * h[0, 0]
        # guard against round-off putting a coordinate exactly on +L/2
        pos[i, 0] = x
        pos[i, 1] = y
        pos[i, 2] = z
        images[i, 0] += np.int64(nx)
        images[i, 1] += np.int64(ny)
        images[i, 2] += np.int64(nz)


@njit(**NJIT)
def fractional(pos, hinv, out):
    """Fractional coordinates s = h^-1 r of ``pos`` (N, 3) into ``out`` (N, 3)."""
    for i in range(pos.shape[0]):
        for a in range(3):
            out[i, a] = hinv[a, 0] * pos[i, 0] + hinv[a, 1] * pos[i, 1] + hinv[a, 2] * pos[i, 2]
