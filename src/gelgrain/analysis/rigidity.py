"""Rigidity of bond networks by pebble games: rigid clusters beyond Maxwell counting.

:class:`PebbleGame` runs, on the coated bond network of a packing (coated-coated pairs with
r < r_c (d_i + d_j)/2, r_c = 1.05 by default, as in the paper) or on any graph ``(n, bonds)``:

* ``kind="central"``: the 3D central-force (bar-joint) pebble game, 3 pebbles per grain, each
  bond a bar resisting stretching and compression. It counts floppy modes, finds the
  overconstrained (stressed) bonds and decomposes the bonds into rigid clusters. In 3D this game
  enforces Maxwell-Laman counting (b <= 3n' - 6 on every subset of n' >= 3 nodes); it is not an
  exact characterisation of generic 3D rigidity (the double banana is counted rigid although it
  is flexible), but it agrees with the numerical ground truth of
  :mod:`gelgrain.analysis.rigidity_matrix` on packings (see tests/test_rigidity.py).
* ``kind="frictional"``: the (6, 6) body-bar game, 6 pebbles per grain (translations and
  rotations), every contact 3 bars between the two bodies (a no-slip point contact). Exact for
  generic body-bar frameworks (Tay 1984). A contact is 3 bars through one point, which is not
  generic: a grain (or rigid group) held by exactly two contacts to one rigid cluster can spin
  about the axis through the two contact points; the game calls it rigid. Rigid clusters of
  bodies partition the grains.

Counting conventions (both kinds, k = 3 or 6 pebbles per node): ``num_dof = k n - I`` with I the
number of independent bonds (bars) is the number of generic infinitesimal motions including the
trivial ones (the free pebbles left); ``num_floppy_modes = num_dof - 6`` subtracts the 6 rigid
motions of the whole framework (Jacobs & Thorpe's F). In a periodic box rotations are not
motions of a wrapping cluster, so a wrapping cluster can carry up to 3 more independent bonds
than the game allows; the game works on the graph and ignores this (an O(1) effect).

Node labels: in the central-force game a node can belong to several rigid clusters (clusters
share at most two nodes, a hinge); ``cluster_idx`` gives each node, and ``bond_cluster_idx``
each bond, the id of the *largest* cluster (in nodes) containing it. Nodes without bonds get -1.
``beta_r`` = nodes of the largest rigid cluster / number of coated grains (N alpha, the paper's
normalisation; n for a plain graph).

Wrapping of the largest rigid cluster uses the integer image offsets of the bonds
(:func:`gelgrain.neighbors.pairs`) and a BFS on the cluster's bonds
(:func:`gelgrain._kernels.clusters.label_clusters`).
"""

from __future__ import annotations

import numbers
import time

import numpy as np

from .._kernels import clusters as _kcl
from .._kernels import graph as _kgraph
from .._kernels import pebble_bodybar as _kbb
from .._kernels import pebble_central as _kpc
from .._kernels import pebble_search as _kps
from .._validate import check_int, check_real, convert_array
from .._version import __version__
from ..neighbors import pairs
from ..packing import from_system

KINDS = ("central", "frictional")
NETWORKS = ("coated", "all")


def coated_bonds(system, r_c: float = 1.05, network: str = "coated"):
    """The bond network of a packing: pairs with r < r_c (d_i + d_j)/2.

    Args:
        system: a Packing (or anything :func:`gelgrain.packing.from_system` accepts).
        r_c (float): bond criterion as a multiple of the contact distance [dimensionless].
        network (str): ``"coated"`` keeps coated-coated pairs only, ``"all"`` keeps every pair.

    Returns:
        :class:`gelgrain.neighbors.Pairs` of the bonds (i < j, with images and vectors).
    """
    r_c = check_real(r_c, "r_c", low=0.0, low_open=True)
    if network not in NETWORKS:
        raise ValueError(f"network: got {network!r}; expected one of {NETWORKS}")
    p = from_system(system)
    pr = pairs(p, factor=r_c)
    if network == "coated":
        c = p.coated
        pr = pr.select(c[pr.i] & c[pr.j])
    return pr


def _reduce_two_contact_grains(n, bi, bj):
    """Replace every grain with exactly two frictional contacts (two ball joints at points p1,
    p2) by one bar between its two neighbours (the rigid link p1-p2) plus its spin about the
    p1-p2 axis, which a generic body-bar count misses. Grains are taken in index order, with
    the current contact counts, so in a chain of such grains only every other one is reduced
    (the next one then carries a bar end and a ball joint, which the body-bar count handles).
    The loop runs in :func:`gelgrain._kernels.pebble_bodybar.reduce_two_contact`.

    Known limit: the same spin exists for a rigid *group* of grains held by exactly two
    contacts (a two-edge cut of the contact graph): its 6 bars have rank 5, the generic game
    counts 6 and calls the group rigid with the rest (one bar too many per such group, see
    ``test_two_contact_rigid_group_is_the_known_limit``). Only single grains are reduced.

    Returns (bi', bj', mult', spinners): the kept contacts first (mult 3, in input order), then
    the link bars (mult 1), and the reduced grains.
    """
    bi = np.ascontiguousarray(bi, np.int64)
    bj = np.ascontiguousarray(bj, np.int64)
    start, adj = _kgraph.csr_adjacency(n, bi, bj)
    alive, lk, spin = _kbb.reduce_two_contact(n, bi, bj, start, adj)
    ri = np.concatenate([bi[alive], lk[:, 0]])
    rj = np.concatenate([bj[alive], lk[:, 1]])
    mult = np.concatenate([np.full(int(alive.sum()), 3, np.int64), np.ones(len(lk), np.int64)])
    return ri, rj, mult, spin


class PebbleGame:
    """Pebble-game rigidity analysis (freud-style compute object).

    Args:
        kind (str): ``"central"`` (3D bar-joint game) or ``"frictional"`` (body-bar game,
            3 bars per contact).
        r_c (float): bond criterion r < r_c (d_i + d_j)/2 for packings [dimensionless].
        network (str): ``"coated"`` (coated-coated bonds, default) or ``"all"`` (every pair).

    Example::

        >>> g = PebbleGame("central").compute((4, [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]))
        >>> g.num_floppy_modes, g.largest_cluster_size
        (0, 4)
    """

    def __init__(self, kind: str = "central", r_c: float = 1.05, network: str = "coated"):
        if kind not in KINDS:
            raise ValueError(f"kind: got {kind!r}; expected one of {KINDS}")
        if network not in NETWORKS:
            raise ValueError(f"network: got {network!r}; expected one of {NETWORKS}")
        self.kind = kind
        self.r_c = check_real(r_c, "r_c", low=0.0, low_open=True)
        self.network = network
        self._r = None

    def __repr__(self) -> str:
        return f"PebbleGame(kind={self.kind!r}, r_c={self.r_c!r}, network={self.network!r})"

    # ------------------------------------------------------------------ compute
    def compute(self, system) -> PebbleGame:
        """Play the game on a packing (its bond network) or on a graph ``(n, bonds)``.

        Args:
            system: a Packing / gsd frame / ``(box, positions[, diameters])``, or a tuple
                ``(n, bonds)`` with n (int) nodes and bonds (m, 2) int node pairs.
        """
        t0 = time.perf_counter()
        images = None
        if (isinstance(system, tuple) and len(system) == 2
                and isinstance(system[0], numbers.Integral)):
            n = check_int(system[0], "n", low=1)
            bonds = convert_array(system[1], "bonds", (None, 2), dtype=np.int64) \
                if len(system[1]) else np.zeros((0, 2), np.int64)
            if bonds.size and (bonds.min() < 0 or bonds.max() >= n):
                raise ValueError(f"bonds: node indices in [{bonds.min()}, {bonds.max()}]; "
                                 f"expected 0..{n - 1}")
            if np.any(bonds[:, 0] == bonds[:, 1]):
                raise ValueError("bonds: a bond joins a node to itself; expected i != j")
            norm = n
            bi = np.ascontiguousarray(bonds[:, 0])
            bj = np.ascontiguousarray(bonds[:, 1])
        else:
            p = from_system(system)
            n = p.n
            pr = coated_bonds(p, self.r_c, self.network)
            bi, bj, images = pr.i, pr.j, pr.images
            norm = int(p.coated.sum()) if self.network == "coated" else n
        start, adj = _kgraph.csr_adjacency(n, bi, bj)
        m = bi.shape[0]
        if self.kind == "central":
            indep, stressed, peb = _kpc.central_play(n, bi, bj, start, adj)
            peb = _kps.reorient(n, bi, bj, start, adj, indep.astype(np.int64), 3)
            blabel, nlabel, csize, cbonds = _kpc.central_clusters(n, bi, bj, start, adj, indep,
                                                                  peb)
            nind = int(indep.sum())
            k = 3
            n_red = m - nind
        else:
            ri, rj, mult, spinners = _reduce_two_contact_grains(n, bi, bj)
            rstart, radj = _kgraph.csr_adjacency(n, ri, rj)
            nbar, peb = _kbb.bodybar_play(n, ri, rj, mult)
            nlabel, csize = _kbb.bodybar_clusters(n, ri, rj, rstart, radj, peb)
            deg = np.diff(start)
            nlabel = np.where(deg > 0, nlabel, -1)
            same = nlabel[bi] == nlabel[bj]
            blabel = np.where(same, nlabel[bi], -1)
            cbonds = np.bincount(blabel[same], minlength=csize.size) if m else np.zeros_like(csize)
            # a grain with two ball joints passes 5 of its 6 bars (the 6th is its spin)
            nind = int(nbar.sum()) + 5 * int(spinners.size)
            k = 6
            n_red = 3 * m - nind
            indep = np.zeros(m, bool)
            keep = ~np.isin(bi, spinners) & ~np.isin(bj, spinners)
            indep[keep] = nbar[: int(keep.sum())] == 3
            stressed = self._bodybar_stressed(n, bi, bj, np.where(indep, 3, 0), nlabel)
        # largest cluster (nodes with bonds only)
        if csize.size and m:
            valid = np.zeros(csize.size, bool)
            valid[np.unique(nlabel[nlabel >= 0])] = True
            sizes_valid = np.where(valid, csize, 0)
            big = int(np.argmax(sizes_valid))
            big_size = int(sizes_valid[big])
        else:
            big, big_size = -1, 0
        if big >= 0 and images is not None and m:
            mask = (blabel == big) if self.kind == "central" else \
                ((nlabel[bi] == big) & (nlabel[bj] == big))
            # wrapping of the largest cluster's bond subgraph: the image-tracking union-find of
            # the percolation analysis (rank of the wrap vectors = percolation dimension)
            if np.any(mask):
                root, _, _, _, _, rank, basis = _kcl.label_clusters(
                    n, bi[mask], bj[mask], np.ascontiguousarray(images[mask]), np.ones(n, bool))
                r0 = root[bi[mask][0]]
                wrap_dim = int(rank[r0])
                wraps = np.any(basis[r0, :wrap_dim] != 0, axis=0)
            else:  # the largest cluster holds no bond (a single grain)
                wraps, wrap_dim = np.zeros(3, bool), 0
        else:
            wraps, wrap_dim = np.zeros(3, bool), 0
        self._r = {
            "n": n, "bonds": np.stack([bi, bj], axis=1), "images": images,
            "independent": indep, "stressed": stressed, "num_independent": nind,
            "num_redundant": int(n_red), "num_dof": int(k * n - nind),
            "bond_cluster_idx": blabel, "cluster_idx": nlabel, "cluster_sizes": csize,
            "cluster_num_bonds": cbonds, "largest": big, "largest_size": big_size,
            "norm": norm, "wraps": wraps, "wrap_dim": wrap_dim,
            "wall_time": time.perf_counter() - t0,
        }
        return self

    @staticmethod
    def _bodybar_stressed(n, bi, bj, nbar, nlabel):
        """Contacts of the frictional network inside rigid clusters that carry redundant bars:
        a rigid body cluster with more bars than 6 (n_c - 1) is overconstrained as a whole."""
        m = bi.shape[0]
        if m == 0:
            return np.zeros(0, bool)
        inside = nlabel[bi] == nlabel[bj]
        lab = np.where(inside, nlabel[bi], 0)
        nc = int(nlabel.max()) + 1 if nlabel.size else 0
        bars = np.bincount(lab[inside], minlength=nc) * 3
        indep = np.bincount(lab[inside], weights=nbar[inside], minlength=nc)
        over = bars > indep
        return inside & over[lab]

    # ------------------------------------------------------------------ results
    def _get(self, key):
        if self._r is None:
            raise AttributeError(f"PebbleGame.{key}: call compute() first")
        return self._r[key]

    @property
    def bonds(self) -> np.ndarray:
        """(m, 2) int64 bonds the game was played on."""
        return self._get("bonds")

    @property
    def independent(self) -> np.ndarray:
        """(m,) bool: bond independent (central; frictional: all 3 bars independent)."""
        return self._get("independent")

    @property
    def num_independent(self) -> int:
        """Independent bonds (central) or bars (frictional)."""
        return self._get("num_independent")

    @property
    def num_redundant(self) -> int:
        """Redundant bonds (central) or bars (frictional)."""
        return self._get("num_redundant")

    @property
    def num_dof(self) -> int:
        """k n - independent: generic infinitesimal motions, the trivial ones included."""
        return self._get("num_dof")

    @property
    def num_floppy_modes(self) -> int:
        """num_dof - 6: floppy modes beyond the 6 rigid motions of the whole framework."""
        return self._get("num_dof") - 6

    @property
    def stressed_bonds(self) -> np.ndarray:
        """(m,) bool: bonds in overconstrained (self-stressed) regions."""
        return self._get("stressed")

    @property
    def bond_cluster_idx(self) -> np.ndarray:
        """(m,) int64: rigid cluster of each bond (largest containing it; frictional: -1 for a
        contact between two different clusters)."""
        return self._get("bond_cluster_idx")

    @property
    def cluster_idx(self) -> np.ndarray:
        """(n,) int64: rigid cluster of each node (largest containing it), -1 without bonds."""
        return self._get("cluster_idx")

    @property
    def cluster_sizes(self) -> np.ndarray:
        """(C,) int64: nodes in each rigid cluster."""
        return self._get("cluster_sizes")

    @property
    def cluster_num_bonds(self) -> np.ndarray:
        """(C,) int64: bonds with both ends in each rigid cluster."""
        return self._get("cluster_num_bonds")

    @property
    def largest_cluster(self) -> int:
        """Id of the largest rigid cluster (-1 when there are no bonds)."""
        return self._get("largest")

    @property
    def largest_cluster_size(self) -> int:
        """Nodes in the largest rigid cluster."""
        return self._get("largest_size")

    @property
    def beta_r(self) -> float:
        """Largest rigid cluster / number of coated grains (N alpha) [dimensionless]."""
        norm = self._get("norm")
        return self._get("largest_size") / norm if norm else 0.0

    @property
    def wraps(self) -> np.ndarray:
        """(3,) bool: the largest rigid cluster has a cycle wrapping the box along each box
        vector (all False for a plain graph)."""
        return self._get("wraps")

    @property
    def wrap_dimension(self) -> int:
        """Rank (0-3) of the lattice of wrapping cycles of the largest rigid cluster."""
        return self._get("wrap_dim")

    @property
    def percolates(self) -> bool:
        """True when the largest rigid cluster wraps the box in at least one direction."""
        return bool(self._get("wrap_dim") > 0)

    def summary(self) -> dict:
        """Scalar results with the parameters and gelgrain version (a CSV row)."""
        return {
            "kind": self.kind, "r_c": self.r_c, "network": self.network, "n": self._get("n"),
            "num_bonds": int(self._get("bonds").shape[0]),
            "num_independent": self.num_independent, "num_redundant": self.num_redundant,
            "num_floppy_modes": self.num_floppy_modes,
            "num_stressed": int(np.count_nonzero(self.stressed_bonds)),
            "num_clusters": int(self.cluster_sizes.size),
            "largest_cluster_size": self.largest_cluster_size, "beta_r": self.beta_r,
            "percolates": self.percolates, "wrap_dimension": self.wrap_dimension,
            "wall_time": self._get("wall_time"), "gelgrain_version": __version__,
        }
