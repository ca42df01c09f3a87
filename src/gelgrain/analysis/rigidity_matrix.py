"""Numerical (first-order) rigidity: sparse rigidity matrices, their rank, self-stresses and the
rigid-cluster decomposition from the null space. Ground truth for the pebble games of
:mod:`gelgrain.analysis.rigidity`, meant for up to a few thousand nodes (dense SVD).

Central forces (bar-joint framework): one row per bond e = (i, j) with unit vector
n_e = (r_j - r_i)/|r_j - r_i| (the minimum-image bond vector in a periodic box): the row has
-n_e in the 3 columns of i and +n_e in those of j, so ``R @ v`` is the rate of change of the
bond lengths under the velocities v (3N,). Its null space holds the infinitesimal motions
(global translations, in a finite framework also rotations, and the floppy modes); its left null
space holds the self-stresses (bond tensions in equilibrium with zero force).

Frictional contacts (body-bar): every grain has 6 degrees of freedom (v_i, w_i), a contact
between i and j at point p (on the line of centres, at r d_i/(d_i + d_j) from i) gives 3 rows:
the relative velocity of the material points at p, ``v_j + w_j x (p - r_j) - v_i - w_i x (p -
r_i) = 0``.

Tolerances: singular values below ``rtol * s_max`` count as zero (``rtol = 1e-9`` default; the
packings tested show a gap of many decades between the zero and non-zero singular values). Two
nodes are mutually rigid when, for every motion of an orthonormal null-space basis, the relative
motion is a rigid-body motion to within ``ctol`` (default 1e-7, in units of the unit-norm null
vectors times lengths of order the cluster size).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .._validate import check_int, check_real, convert_array


def _check_bonds(n, bonds, vectors):
    n = check_int(n, "n", low=1)
    bonds = convert_array(bonds, "bonds", (None, 2), dtype=np.int64)
    vectors = convert_array(vectors, "vectors", (bonds.shape[0], 3))
    if bonds.size and (bonds.min() < 0 or bonds.max() >= n):
        raise ValueError(
            f"bonds: node indices in [{bonds.min()}, {bonds.max()}]; expected 0..{n - 1}")
    if np.any(bonds[:, 0] == bonds[:, 1]):
        raise ValueError("bonds: a bond joins a node to itself; expected i != j")
    lengths = np.linalg.norm(vectors, axis=1)
    if np.any(lengths <= 0):
        raise ValueError("vectors: zero-length bond vector; expected non-zero r_j - r_i")
    return n, bonds, vectors, lengths


def rigidity_matrix(n, bonds, vectors) -> sp.csr_matrix:
    """Sparse central-force rigidity matrix (m, 3n).

    Args:
        n (int): number of nodes.
        bonds: (m, 2) int node pairs (i, j).
        vectors: (m, 3) bond vectors r_j - r_i [length] (minimum image in a periodic box).
    """
    n, bonds, vectors, lengths = _check_bonds(n, bonds, vectors)
    m = bonds.shape[0]
    u = vectors / lengths[:, None]
    rows = np.repeat(np.arange(m), 6)
    cols = np.concatenate([3 * bonds[:, :1] + np.arange(3), 3 * bonds[:, 1:] + np.arange(3)],
                          axis=1).ravel()
    vals = np.concatenate([-u, u], axis=1).ravel()
    return sp.csr_matrix((vals, (rows, cols)), shape=(m, 3 * n))


def frictional_rigidity_matrix(n, bonds, vectors, diameters=None) -> sp.csr_matrix:
    """Sparse frictional (no-slip contact) rigidity matrix (3m, 6n).

    Columns 6i..6i+2 are the velocity of grain i, 6i+3..6i+5 its angular velocity.

    Args:
        n (int): number of grains.
        bonds: (m, 2) int contacts (i, j).
        vectors: (m, 3) centre-to-centre vectors r_j - r_i [length].
        diameters: (n,) grain diameters [length] placing the contact point at r d_i/(d_i+d_j)
            from i (default: all equal, the midpoint).
    """
    n, bonds, vectors, _ = _check_bonds(n, bonds, vectors)
    m = bonds.shape[0]
    if diameters is None:
        frac = np.full(m, 0.5)
    else:
        d = convert_array(diameters, "diameters", (n,))
        frac = d[bonds[:, 0]] / (d[bonds[:, 0]] + d[bonds[:, 1]])
    li = vectors * frac[:, None]          # p - r_i
    lj = li - vectors                      # p - r_j
    rows, cols, vals = [], [], []
    eye = np.eye(3)

    def cross_mat(a):  # [a]_x with [a]_x w = a x w, batched (m, 3, 3)
        z = np.zeros(a.shape[0])
        return np.stack([np.stack([z, -a[:, 2], a[:, 1]], 1),
                         np.stack([a[:, 2], z, -a[:, 0]], 1),
                         np.stack([-a[:, 1], a[:, 0], z], 1)], 1)

    # relative velocity = v_j - [lj]_x w_j - v_i + [li]_x w_i   (w x l = -[l]_x w)
    blocks = [(bonds[:, 1], 0, np.broadcast_to(eye, (m, 3, 3))),
              (bonds[:, 1], 3, -cross_mat(lj)),
              (bonds[:, 0], 0, np.broadcast_to(-eye, (m, 3, 3))),
              (bonds[:, 0], 3, cross_mat(li))]
    r3 = 3 * np.arange(m)[:, None, None] + np.arange(3)[None, :, None]
    for node, off, blk in blocks:
        c3 = 6 * node[:, None, None] + off + np.arange(3)[None, None, :]
        rows.append(np.broadcast_to(r3, (m, 3, 3)).ravel())
        cols.append(np.broadcast_to(c3, (m, 3, 3)).ravel())
        vals.append(np.asarray(blk).ravel())
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(3 * m, 6 * n))


def _svd(matrix, rtol):
    a = matrix.toarray() if sp.issparse(matrix) else np.asarray(matrix, float)
    if a.size == 0:
        return 0, np.zeros(0), np.zeros((a.shape[0], a.shape[0])), np.eye(a.shape[1])
    u, s, vt = np.linalg.svd(a, full_matrices=True)
    rank = int(np.count_nonzero(s > rtol * s[0])) if s.size and s[0] > 0 else 0
    return rank, s, u, vt


def numerical_rank(matrix, rtol: float = 1e-9) -> int:
    """Rank of a (sparse) matrix by dense SVD: singular values > rtol * s_max.

    Args:
        matrix: (m, k) array or scipy sparse matrix.
        rtol (float): relative singular value threshold [dimensionless].
    """
    rtol = check_real(rtol, "rtol", low=0.0, low_open=True)
    return _svd(matrix, rtol)[0]


class NumericalRigidity:
    """Ground-truth rigid-cluster decomposition of a bar-joint framework from its null space.

    Args:
        rtol (float): relative singular-value threshold for the rank [dimensionless].
        ctol (float): tolerance on the non-rigid part of a node's motion (see module docstring).

    After :meth:`compute`: ``rank``, ``num_dof`` (3n - rank, all infinitesimal motions including
    the trivial ones), ``stressed_bonds`` (bonds carrying some self-stress), ``bond_cluster_idx``
    and ``cluster_idx`` (id of the largest rigid cluster containing each bond / node, -1 for
    nodes without bonds), ``cluster_sizes`` (nodes per cluster) and ``singular_values``.
    Clusters are labelled the same way as by the pebble game (scan bonds in order, grow the
    cluster of each unlabelled bond), so the labels can be compared bond by bond.
    """

    def __init__(self, rtol: float = 1e-9, ctol: float = 1e-7):
        self.rtol = check_real(rtol, "rtol", low=0.0, low_open=True)
        self.ctol = check_real(ctol, "ctol", low=0.0, low_open=True)
        self._res = None

    def __repr__(self) -> str:
        return f"NumericalRigidity(rtol={self.rtol!r}, ctol={self.ctol!r})"

    def _get(self, key):
        if self._res is None:
            raise AttributeError(f"{key}: call compute() first")
        return self._res[key]

    def compute(self, n, bonds, vectors) -> NumericalRigidity:
        """Decompose the framework of ``n`` nodes with ``bonds`` (m, 2) and bond ``vectors``
        (m, 3) [length] (r_j - r_i, minimum image)."""
        n, bonds, vectors, _ = _check_bonds(n, bonds, vectors)
        m = bonds.shape[0]
        used = np.unique(bonds)
        remap = -np.ones(n, np.int64)
        remap[used] = np.arange(used.size)
        b = remap[bonds]
        nu = used.size
        rmat = rigidity_matrix(max(nu, 1), b, vectors)
        rank, s, u, vt = _svd(rmat, self.rtol)
        null = vt[rank:].T.reshape(nu, 3, -1)  # (nu, 3, d)
        stress = u[:, rank:]
        stressed = np.linalg.norm(stress, axis=1) > 1e-6 if stress.shape[1] else np.zeros(m, bool)
        adj = [[] for _ in range(nu)]
        for e in range(m):
            adj[b[e, 0]].append((e, b[e, 1], 1.0))
            adj[b[e, 1]].append((e, b[e, 0], -1.0))
        blabel = -np.ones(m, np.int64)
        bsize = np.zeros(m, np.int64)
        nlabel = -np.ones(nu, np.int64)
        nsize = np.zeros(nu, np.int64)
        sizes = []
        tol = self.ctol
        for e in range(m):
            if blabel[e] >= 0:
                continue
            a, c = b[e]
            members = self._grow(a, c, e, adj, vectors, null, tol)
            cid = len(sizes)
            sizes.append(len(members))
            mem = np.zeros(nu, bool)
            mem[list(members)] = True
            inside = mem[b[:, 0]] & mem[b[:, 1]]
            upd = inside & (bsize < len(members))
            blabel[upd] = cid
            bsize[upd] = len(members)
            updn = mem & (nsize < len(members))
            nlabel[updn] = cid
            nsize[updn] = len(members)
        node_label = -np.ones(n, np.int64)
        node_label[used] = nlabel
        self._res = {
            "rank": rank, "num_dof": 3 * n - rank, "singular_values": s,
            "stressed_bonds": stressed, "bond_cluster_idx": blabel, "cluster_idx": node_label,
            "cluster_sizes": np.asarray(sizes, np.int64), "num_bonds": m, "n": n,
        }
        return self

    @staticmethod
    def _rigid_fit(rel, vel):
        """Least-squares rigid motion (t, w) per null vector from positions ``rel`` (k, 3) and
        motions ``vel`` (k, 3, d); returns (centre, t (3, d), w (3, d))."""
        c = rel.mean(axis=0)
        rows = []
        for r in rel - c:
            # v = t + w x r = t - [r]_x w
            rows.append(np.hstack([np.eye(3), -np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]],
                                                         [-r[1], r[0], 0]])]))
        tw, *_ = np.linalg.lstsq(np.vstack(rows), vel.reshape(3 * len(rel), -1), rcond=None)
        return c, tw[:3], tw[3:]

    @staticmethod
    def _residual(r, v, c, t, w):
        """Largest deviation of the motions ``v`` (3, d) of a node at ``r`` from the rigid
        motions (t, w) about the centre ``c``."""
        pred = t + np.cross(w.T, r - c).T
        return float(np.abs(v - pred).max())

    def _grow(self, a, c, e0, adj, vectors, null, tol):
        """Nodes of the rigid cluster of bar (a, c) (bond e0), grown over bonds from a triple.

        Local positions are accumulated along the bonds from a (so the cluster is unwrapped
        consistently unless it wraps the box, in which case its motions are translations).
        """
        if null.shape[2] == 0:
            return {a, c}
        lp = {a: np.zeros(3), c: vectors[e0].copy()}  # bond e0 runs from a to c
        third = None
        cands = [(f, x, sg * vectors[f]) for f, x, sg in adj[a]]
        cands += [(f, x, lp[c] + sg * vectors[f]) for f, x, sg in adj[c]]
        for _, x, rx in cands:
            if x == c or x == a:
                continue
            rel = np.stack([lp[a], lp[c], rx])
            vel = null[[a, c, x]]
            ctr, t, w = self._rigid_fit(rel, vel)
            if max(self._residual(rel[k], vel[k], ctr, t, w) for k in range(3)) < tol:
                third = x
                lp[x] = rx
                break
        if third is None:
            return {a, c}
        idx = [a, c, third]
        ctr, t, w = self._rigid_fit(np.stack([lp[k] for k in idx]), null[idx])
        members = set(idx)
        front = list(idx)
        rejected = set()
        while front:
            nxt = []
            for y in front:
                for f, x, sg in adj[y]:
                    if x in members or x in rejected:
                        continue
                    rx = lp[y] + sg * vectors[f]
                    if self._residual(rx, null[x], ctr, t, w) < tol:
                        members.add(x)
                        lp[x] = rx
                        nxt.append(x)
                    else:
                        rejected.add(x)
            front = nxt
        return members

    rank = property(lambda self: self._get("rank"), doc="Numerical rank of the rigidity matrix.")
    num_dof = property(lambda self: self._get("num_dof"),
                       doc="3n - rank: infinitesimal motions, trivial ones included.")
    singular_values = property(lambda self: self._get("singular_values"))
    stressed_bonds = property(lambda self: self._get("stressed_bonds"),
                              doc="(m,) bool: bonds in the support of the self-stress space.")
    bond_cluster_idx = property(lambda self: self._get("bond_cluster_idx"))
    cluster_idx = property(lambda self: self._get("cluster_idx"))
    cluster_sizes = property(lambda self: self._get("cluster_sizes"))


def compare_labels(a, b) -> float:
    """Fraction of items whose cluster (as a set of items) differs between labelings a and b.

    Items with label -1 in both count as agreeing; each item agrees when the set of items
    sharing its label in ``a`` equals the set sharing its label in ``b``.
    """
    a = np.asarray(a, np.int64)
    b = np.asarray(b, np.int64)
    if a.shape != b.shape:
        raise ValueError(f"labels: shapes {a.shape} and {b.shape}; expected equal shapes")
    if a.size == 0:
        return 0.0
    _, ia = np.unique(a, return_inverse=True)
    _, ib = np.unique(b, return_inverse=True)
    pair = ia.astype(np.int64) * (ib.max() + 1) + ib
    _, ip, cp = np.unique(pair, return_inverse=True, return_counts=True)
    ca = np.bincount(ia)[ia]
    cb = np.bincount(ib)[ib]
    same = (cp[ip] == ca) & (cp[ip] == cb)
    return float(1.0 - same.mean())
