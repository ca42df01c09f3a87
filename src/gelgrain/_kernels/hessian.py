"""Second derivatives of a pair energy: sparse Hessian, strain mixed derivative, affine term.

Every pair (i, j) with vector r = r_j - r_i (minimum image), distance r and derivatives
u' = du/dr, u'' = d2u/dr2 contributes the 3x3 stiffness

    k = u'' n n^T + (u'/r) (I - n n^T),        n = r / |r|,

which is d2u / dr dr. The Hessian has off-diagonal blocks H_ij = H_ji = -k and diagonal blocks
H_ii = sum_j k. Under a homogeneous deformation r -> (I + e) r with a symmetric strain e written
in Voigt components e_I (engineering shears: e_4 = 2 e_yz, e_5 = 2 e_xz, e_6 = 2 e_xy), the pair
vector moves by dr/de_I = E_I r with E_I the symmetric unit strains (0.5 off the diagonal for
the shears). Then

    d2U / dR_j de_I = + k E_I r,     d2U / dR_i de_I = - k E_I r,
    d2U / de_I de_J = sum_pairs (E_I r)^T k (E_J r)

(the parametrisation is linear in e, so there is no first-derivative term; the second is the
Born term (u'' - u'/r) r_a r_b r_c r_d / r^2 plus the prestress term (u'/r) (E_I r).(E_J r)).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .._config import NJIT
from .pair import pair_terms


@njit(**NJIT)
def pair_derivatives(i, j, dist, s, species, kmat, kamat, rcmat, shift):
    """u' [energy/length] and u'' [energy/length^2] of every pair of the engine's interaction."""
    m = i.shape[0]
    du = np.zeros(m)
    d2u = np.zeros(m)
    for p in range(m):
        a = species[i[p]]
        b = species[j[p]]
        _, g, h = pair_terms(dist[p], s[p], kmat[a, b], kamat[a, b], rcmat[a, b], shift)
        du[p] = g
        d2u[p] = h
    return du, d2u


@njit(**NJIT)
def _strain_vectors(x, y, z, out):
    """out[I] = E_I r for the six Voigt unit strains (engineering shear convention)."""
    for a in range(6):
        for b in range(3):
            out[a, b] = 0.0
    out[0, 0] = x
    out[1, 1] = y
    out[2, 2] = z
    out[3, 1] = 0.5 * z
    out[3, 2] = 0.5 * y
    out[4, 0] = 0.5 * z
    out[4, 2] = 0.5 * x
    out[5, 0] = 0.5 * y
    out[5, 1] = 0.5 * x


@njit(**NJIT)
def assemble(n, i, j, vec, dist, du, d2u):
    """Hessian triplets, mixed derivative, affine term and virial of a list of pairs.

    Args:
        n: number of particles (indices in i, j are 0..n-1).
        i, j: (M,) int64 pair indices.
        vec: (M, 3) pair vectors r_j - r_i [length].
        dist: (M,) distances [length], > 0.
        du, d2u: (M,) u' and u'' of each pair.

    Returns:
        rows, cols, vals: COO triplets of the (3n, 3n) Hessian (18 M + 9 n entries; duplicates
        are summed by scipy).
        xi: (3n, 6) Xi = -d2U/dR de.
        affine: (6, 6) d2U/de2 [energy].
        w: (3, 3) sum over pairs of (u'/r) r r^T [energy] (minus the pair virial).
    """
    m = i.shape[0]
    nnz = 18 * m + 9 * n
    rows = np.empty(nnz, np.int64)
    cols = np.empty(nnz, np.int64)
    vals = np.empty(nnz)
    diag = np.zeros((n, 3, 3))
    xi = np.zeros((3 * n, 6))
    affine = np.zeros((6, 6))
    w = np.zeros((3, 3))
    kk = np.empty((3, 3))
    ev = np.empty((6, 3))
    kev = np.empty((6, 3))
    q = 0
    for p in range(m):
        r = dist[p]
        x = vec[p, 0]
        y = vec[p, 1]
        z = vec[p, 2]
        nv = (x / r, y / r, z / r)
        t = du[p] / r
        c = d2u[p] - t
        for a in range(3):
            for b in range(3):
                kk[a, b] = c * nv[a] * nv[b]
            kk[a, a] += t
        pi = i[p]
        pj = j[p]
        for a in range(3):
            for b in range(3):
                v = kk[a, b]
                diag[pi, a, b] += v
                diag[pj, a, b] += v
                rows[q] = 3 * pi + a
                cols[q] = 3 * pj + b
                vals[q] = -v
                q += 1
                rows[q] = 3 * pj + a
                cols[q] = 3 * pi + b
                vals[q] = -v
                q += 1
        _strain_vectors(x, y, z, ev)
        for s in range(6):
            for a in range(3):
                acc = 0.0
                for b in range(3):
                    acc += kk[a, b] * ev[s, b]
                kev[s, a] = acc
                xi[3 * pj + a, s] -= acc
                xi[3 * pi + a, s] += acc
        for s1 in range(6):
            for s2 in range(6):
                acc = 0.0
                for a in range(3):
                    acc += ev[s1, a] * kev[s2, a]
                affine[s1, s2] += acc
        rv = (x, y, z)
        for a in range(3):
            for b in range(3):
                w[a, b] += t * rv[a] * rv[b]
    for pi in range(n):
        for a in range(3):
            for b in range(3):
                rows[q] = 3 * pi + a
                cols[q] = 3 * pi + b
                vals[q] = diag[pi, a, b]
                q += 1
    return rows, cols, vals, xi, affine, w


@njit(**NJIT)
def block_jacobi(n, rows, cols, vals, shift):
    """Inverses of the 3x3 diagonal blocks of a COO matrix (plus ``shift`` on the diagonal).

    Returns (n, 3, 3), symmetric positive definite: a block that is singular or indefinite (a
    particle with fewer than three independent contacts, or compressive prestress) gets
    identity / (its largest eigenvalue), or the identity when it has no stiffness at all.
    """
    blocks = np.zeros((n, 3, 3))
    for q in range(rows.shape[0]):
        a = rows[q]
        b = cols[q]
        pa = a // 3
        if pa == b // 3:
            blocks[pa, a - 3 * pa, b - 3 * pa] += vals[q]
    out = np.zeros((n, 3, 3))
    for p in range(n):
        for a in range(3):
            blocks[p, a, a] += shift
        lam, vecs = np.linalg.eigh(blocks[p])
        if lam[2] > 0.0 and lam[0] > 1e-8 * lam[2]:
            for a in range(3):
                for b in range(3):
                    acc = 0.0
                    for c in range(3):
                        acc += vecs[a, c] * vecs[b, c] / lam[c]
                    out[p, a, b] = acc
        else:
            inv = 1.0 / lam[2] if lam[2] > 0.0 else 1.0
            for a in range(3):
                out[p, a, a] = inv
    return out
