"""Naive O(N^2) NumPy references for the kernels (obviously correct, slow)."""

from __future__ import annotations

import numpy as np


def min_image(d, h):
    s = d @ np.linalg.inv(h).T
    s -= np.rint(s)
    return s @ h.T


def all_pairs(pos, h):
    """All i<j pair vectors r_j - r_i under the minimum image: (i, j, vec)."""
    n = len(pos)
    i, j = np.triu_indices(n, 1)
    vec = min_image(pos[j] - pos[i], h)
    return i, j, vec


def energy_forces(pos, diam, typeid, h, k=1.0, k_att=0.1, rc=1.05, coated_type=1, shift=False):
    """Harmonic repulsion + coated-coated well, all pairs."""
    i, j, vec = all_pairs(pos, h)
    r = np.linalg.norm(vec, axis=1)
    s = 0.5 * (diam[i] + diam[j])
    att = (typeid[i] == coated_type) & (typeid[j] == coated_type) & (k_att > 0)
    eps = np.where(att & shift, 0.5 * k_att * ((rc - 1) * s) ** 2, 0.0)
    rep = r < s
    well = att & (r >= s) & (r < rc * s)
    u = (np.where(rep, 0.5 * k * (r - s) ** 2 - eps, 0.0)
         + np.where(well, 0.5 * k_att * (r - s) ** 2 - eps, 0.0))
    du = np.where(rep, k * (r - s), 0.0) + np.where(well, k_att * (r - s), 0.0)
    # force on j = -du * rhat (rhat from i to j); on i the opposite
    fj = -(du / np.where(r > 0, r, 1.0))[:, None] * vec
    f = np.zeros_like(pos)
    np.add.at(f, j, fj)
    np.add.at(f, i, -fj)
    w = np.einsum("pa,pb->ab", vec, fj)
    return float(u.sum()), f, w


def pair_set(pos, diam, h, factor):
    i, j, vec = all_pairs(pos, h)
    r = np.linalg.norm(vec, axis=1)
    s = 0.5 * (diam[i] + diam[j])
    m = r < factor * s
    return set(zip(i[m].tolist(), j[m].tolist(), strict=True))


def overdamped_euler(pos, diam, typeid, h, ext, dt, gamma, steps):
    """Naive explicit Euler x += dt/gamma (F + ext), all-pairs forces of :func:`energy_forces`:
    (final unwrapped positions, their energy)."""
    x = pos.copy()
    for _ in range(steps):
        _, f, _ = energy_forces(x, diam, typeid, h)
        x = x + dt / gamma * (f + ext)
    return x, energy_forces(x, diam, typeid, h)[0]
