"""Overdamped dynamics of a free-standing sample between flat harmonic walls (numba kernels).

The sample lives in a large periodic box (no grain interacts across it), so the engine's cell and
Verlet lists are reused. Per step, for every mobile grain i,

    gamma dx_i/dt = sum_j f_ij + f_i^walls - w_i e_z,

explicit Euler. Walls are planes with harmonic repulsion ``k_w (d_i/2 - distance)`` on
overlapping grains:

* the floor z = 0 (normal +z);
* optionally a horizontal top plate at z_p(t) = z_p0 - v t (normal -z);
* optionally two side plates x = x_l + g z and x = x_r + g z (normals +-(1, 0, -g)/sqrt(1+g^2)),
  tilting with shear strain g(t) = g_0 + gdot t about their bottom edge.

Grains flagged immobile follow the affine simple shear ``dx = gdot z dt`` (grains gripped by the
tilting plates) and ignore forces.

Coated bonds: without bond states (``use_bonds`` False) a coated pair attracts whenever
s <= r < r_c s (the paper's rule, same as :func:`gelgrain._kernels.pair.forces_full`). With bond
states, each entry p of the half list (one entry per pair, i < j) carries ``bond[p]`` in {0, 1}:
a coated pair bonds when it touches (r < s), a bond is lost when r >= r_c s and, while stretched
(s <= r < r_c s), breaks with probability ``p_break = dt / tau`` per step; attraction acts only
on bonded pairs. The random number of a pair and step is a counter-based hash of (seed, step,
min(i, j), max(i, j)) (:func:`pair_uniform`), independent of list order and thread count. Bond
states are carried over list rebuilds by :func:`transfer_bonds` (a bonded pair is always inside
both lists, since the list range factor s + skin >= r_c s).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .._config import NJIT, NJIT_PAR
from .box import wrap_positions
from .cells import build_list, pair_displacement_bound2, shift_table

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_G = np.uint64(0x9E3779B97F4A7C15)


@njit(**NJIT)
def _mix(x):
    x = (x ^ (x >> np.uint64(30))) * _M1
    x = (x ^ (x >> np.uint64(27))) * _M2
    return x ^ (x >> np.uint64(31))


@njit(**NJIT)
def pair_uniform(seed, step, a, b):
    """Uniform number in [0, 1) from (seed, step, a, b) (splitmix64 chain), symmetric if a < b."""
    x = _mix(np.uint64(seed) + _G)
    x = _mix(x ^ (np.uint64(step) * _G))
    x = _mix(x ^ (np.uint64(a) + _G))
    x = _mix(x ^ (np.uint64(b) * _M1))
    return np.float64(x >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@njit(**NJIT)
def _half_chunk(pos, diam, species, kmat, kamat, rcmat, start, nbr, code, t, bond, use_bonds,
                p_break, seed, step, i0, i1, f):
    """Newton-3 pair forces of the rows i0 <= i < i1 of a half list (j > i), added to ``f``;
    bond states updated by the rule of the module doc."""
    for i in range(i0, i1):
        xi = pos[i, 0]
        yi = pos[i, 1]
        zi = pos[i, 2]
        di = diam[i]
        si = species[i]
        fx = 0.0
        fy = 0.0
        fz = 0.0
        for p in range(start[i], start[i + 1]):
            j = nbr[p]
            k = code[p]
            dx = pos[j, 0] + t[k, 0] - xi
            dy = pos[j, 1] + t[k, 1] - yi
            dz = pos[j, 2] + t[k, 2] - zi
            r = np.sqrt(dx * dx + dy * dy + dz * dz)
            sj = species[j]
            s = 0.5 * (di + diam[j])
            ext = r - s
            ka = kamat[si, sj]
            inwell = r < rcmat[si, sj] * s
            if use_bonds and ka > 0.0:
                b = bond[p]
                if ext < 0.0:
                    b = 1
                elif not inwell:
                    b = 0
                elif b == 1 and p_break > 0.0:
                    if pair_uniform(seed, step, i, j) < p_break:
                        b = 0
                bond[p] = b
                inwell = inwell and b == 1
            # no early exit for coef == 0 (entries in the skin): the unpredictable branch
            # costs more than adding zeros (1.45x slower measured)
            coef = kmat[si, sj] if ext < 0.0 else (ka if inwell else 0.0)
            c2 = coef * ext / r
            gx = c2 * dx
            gy = c2 * dy
            gz = c2 * dz
            fx += gx
            fy += gy
            fz += gz
            f[j, 0] -= gx
            f[j, 1] -= gy
            f[j, 2] -= gz
        f[i, 0] += fx
        f[i, 1] += fy
        f[i, 2] += fz


@njit(**NJIT_PAR)
def pair_forces_half(pos, diam, species, kmat, kamat, rcmat, start, nbr, code, t, bond,
                     use_bonds, p_break, seed, step, fbuf, f):
    """Pair forces ``f`` (N, 3) from a half list (rows i < j) with Newton's third law.

    The rows are cut into ``fbuf.shape[0]`` contiguous chunks of equal entry counts, each
    accumulated in its own buffer ``fbuf[c]`` (C, N, 3) and summed in a fixed order, so the
    result does not depend on the thread count. Bond states and break draws by the rule of the
    module doc (one entry per pair: the draw of (i, j) with i < j).
    """
    n = pos.shape[0]
    nch = fbuf.shape[0]
    m = start[n]
    bounds = np.empty(nch + 1, np.int64)
    bounds[0] = 0
    bounds[nch] = n
    for c in range(1, nch):
        bounds[c] = np.searchsorted(start, (m * c) // nch)
    for c in prange(nch):
        buf = fbuf[c]
        for i in range(n):
            buf[i, 0] = 0.0
            buf[i, 1] = 0.0
            buf[i, 2] = 0.0
        _half_chunk(pos, diam, species, kmat, kamat, rcmat, start, nbr, code, t, bond,
                    use_bonds, p_break, seed, step, bounds[c], bounds[c + 1], buf)
    for i in prange(n):
        for a in range(3):
            acc = 0.0
            for c in range(nch):
                acc += fbuf[c, i, a]
            f[i, a] = acc


@njit(**NJIT)
def init_bonds(pos, diam, species, kamat, rcmat, start, nbr, code, t):
    """Bond state of every list entry: 1 for coated pairs with r < r_c s, else 0 (int8)."""
    n = pos.shape[0]
    bond = np.zeros(nbr.shape[0], np.int8)
    for i in range(n):
        for p in range(start[i], start[i + 1]):
            j = nbr[p]
            k = code[p]
            if kamat[species[i], species[j]] <= 0.0:
                continue
            dx = pos[j, 0] + t[k, 0] - pos[i, 0]
            dy = pos[j, 1] + t[k, 1] - pos[i, 1]
            dz = pos[j, 2] + t[k, 2] - pos[i, 2]
            s = 0.5 * (diam[i] + diam[j]) * rcmat[species[i], species[j]]
            if dx * dx + dy * dy + dz * dz < s * s:
                bond[p] = 1
    return bond


@njit(**NJIT)
def transfer_bonds(start_old, nbr_old, bond_old, start_new, nbr_new):
    """Bond states of a new list copied from the old one by neighbour identity (0 if new)."""
    n = start_new.shape[0] - 1
    bond = np.zeros(nbr_new.shape[0], np.int8)
    for i in range(n):
        for p in range(start_new[i], start_new[i + 1]):
            j = nbr_new[p]
            for q in range(start_old[i], start_old[i + 1]):
                if nbr_old[q] == j:
                    bond[p] = bond_old[q]
                    break
    return bond


@njit(**NJIT)
def count_bonds(pos, diam, species, kamat, rcmat, start, nbr, code, t, bond, use_bonds):
    """Number of active coated bonds (pairs counted once)."""
    n = pos.shape[0]
    m = 0
    for i in range(n):
        for p in range(start[i], start[i + 1]):
            j = nbr[p]
            if j <= i or kamat[species[i], species[j]] <= 0.0:
                continue
            k = code[p]
            dx = pos[j, 0] + t[k, 0] - pos[i, 0]
            dy = pos[j, 1] + t[k, 1] - pos[i, 1]
            dz = pos[j, 2] + t[k, 2] - pos[i, 2]
            s = 0.5 * (diam[i] + diam[j]) * rcmat[species[i], species[j]]
            if dx * dx + dy * dy + dz * dz < s * s and (bond[p] == 1 or not use_bonds):
                m += 1
    return m


@njit(**NJIT_PAR)
def wall_forces(pos, diam, kw, use_plate, zp, use_side, xl, xr, g, f):
    """Add the wall forces to ``f``; return (floor force, plate force, left, right) magnitudes.

    Floor: z = 0, normal +z. Plate: z = zp, normal -z. Side plates: x = xl + g z (normal +n) and
    x = xr + g z (normal -n), n = (1, 0, -g) / sqrt(1 + g^2).
    """
    n = pos.shape[0]
    ff = 0.0
    fp = 0.0
    fl = 0.0
    fr = 0.0
    inv = 1.0 / np.sqrt(1.0 + g * g)
    for i in prange(n):
        ri = 0.5 * diam[i]
        z = pos[i, 2]
        o = ri - z
        if o > 0.0:
            f[i, 2] += kw * o
            ff += kw * o
        if use_plate:
            o = z + ri - zp
            if o > 0.0:
                f[i, 2] -= kw * o
                fp += kw * o
        if use_side:
            dist = (pos[i, 0] - xl - g * z) * inv
            o = ri - dist
            if o > 0.0:
                f[i, 0] += kw * o * inv
                f[i, 2] -= kw * o * g * inv
                fl += kw * o
            dist = (xr + g * z - pos[i, 0]) * inv
            o = ri - dist
            if o > 0.0:
                f[i, 0] -= kw * o * inv
                f[i, 2] += kw * o * g * inv
                fr += kw * o
    return ff, fp, fl, fr


@njit(**NJIT_PAR)
def _move(pos, f, weight, mobile, c, shear_dx):
    """Euler step: mobile grains x += c (f - w e_z); immobile ones x += shear_dx z."""
    n = pos.shape[0]
    fmax2 = 0.0
    for i in prange(n):
        if mobile[i]:
            fz = f[i, 2] - weight[i]
            pos[i, 0] += c * f[i, 0]
            pos[i, 1] += c * f[i, 1]
            pos[i, 2] += c * fz
            m2 = f[i, 0] * f[i, 0] + f[i, 1] * f[i, 1] + fz * fz
            fmax2 = max(fmax2, m2)
        else:
            pos[i, 0] += shear_dx * pos[i, 2]
    return fmax2


@njit(**NJIT)
def run_chunk(pos, images, diam, species, kmat, kamat, rcmat, h, factor, skin, start, nbr, code,
              bond, ref, weight, mobile, kw, dt, gamma, n_steps, step0, use_plate, zp0, v,
              use_side, xl, xr, g0, gdot, use_bonds, p_break, seed, rec_every, rec, nchunks):
    """Advance ``n_steps`` steps in place starting at global step ``step0``.

    The Verlet list is a half list (``build_list(..., half=True)``: rows i < j) and the pair
    forces use Newton's third law over ``nchunks`` force buffers (:func:`pair_forces_half`).

    Plate height z_p = zp0 - v dt (step - step0) and shear strain g = g0 + gdot dt (step -
    step0) at each step. Every ``rec_every`` steps (after the step) a row of ``rec`` (rows,
    6) gets (step, z_p, F_plate, F_floor, g, max |F_total| of mobile grains).

    Returns ``(start, nbr, code, bond, rebuilds, status, fmax)``; status 1: non-finite
    positions, 2: neighbour list error (box too small).
    """
    n = pos.shape[0]
    t = shift_table(h)
    f = np.zeros((n, 3))
    fbuf = np.zeros((nchunks, n, 3))
    lim2 = skin * skin  # against (u_1 + u_2)^2, see cells.pair_bound2
    c = dt / gamma
    rebuilds = 0
    fmax2 = 0.0
    irec = 0
    for it in range(n_steps):
        step = step0 + it
        zp = zp0 - v * dt * it
        g = g0 + gdot * dt * it
        pair_forces_half(pos, diam, species, kmat, kamat, rcmat, start, nbr, code, t, bond,
                         use_bonds, p_break, seed, step, fbuf, f)
        ff, fp, _, _ = wall_forces(pos, diam, kw, use_plate, zp, use_side, xl, xr, g, f)
        fmax2 = _move(pos, f, weight, mobile, c, gdot * dt)
        if not np.isfinite(fmax2):
            return start, nbr, code, bond, rebuilds, 1, np.nan
        if rec_every > 0 and (it + 1) % rec_every == 0 and irec < rec.shape[0]:
            rec[irec, 0] = step + 1
            rec[irec, 1] = zp
            rec[irec, 2] = fp
            rec[irec, 3] = ff
            rec[irec, 4] = g
            rec[irec, 5] = np.sqrt(fmax2)
            irec += 1
        if pair_displacement_bound2(pos, ref) > lim2:
            wrap_positions(pos, images, h)
            s2, n2, c2, status = build_list(pos, diam, h, factor, skin, True)
            if status != 0:
                return start, nbr, code, bond, rebuilds, status, np.sqrt(fmax2)
            if use_bonds:
                bond = transfer_bonds(start, nbr, bond, s2, n2)
            else:
                bond = np.zeros(n2.shape[0], np.int8)
            start, nbr, code = s2, n2, c2
            ref[:, :] = pos
            rebuilds += 1
    return start, nbr, code, bond, rebuilds, 0, np.sqrt(fmax2)
