"""Percolation of coated clusters: exact periodic wrapping, face-to-face spanning, and the
Newman-Ziff sweep over the coated fraction alpha.

* :class:`Percolation` reports, per cluster, whether it percolates. In a periodic box a cluster
  percolates along an axis when it *wraps* (its wrap vectors, tracked exactly by union-find with
  image offsets, have a component along that axis); the rank of the wrap vectors is the
  percolation dimension (1 = wraps along one direction, 3 = a fully 3D network). For a
  non-periodic sample (``periodic=False``) the contacts that cross the box boundary are dropped
  and a cluster percolates along an axis when it touches both opposite faces (a grain touches a
  face when its distance to it is below r_c d_i / 2).
* :class:`NewmanZiff` exploits that alpha only chooses which grains of a fixed packing are
  coated: adding grains in the replacement order of one draw (see
  :func:`gelgrain.mixture.replacement_order`) and merging clusters by union-find gives
  N_c^max, Z, wrapping and the rigid-proxy quantities at every alpha in one O(N + M) pass
  (Newman & Ziff, PRL 85, 4104, 2000; PRE 64, 016706, 2001). For the same order it gives
  exactly the numbers of :class:`~gelgrain.analysis.clusters.Clusters` and
  :class:`~gelgrain.analysis.proxy.RigidClusters` applied to ``coat(packing, alpha,
  order=order)``.
"""

from __future__ import annotations

import numpy as np

from .._kernels import clusters as _kcl
from .._validate import check_int, convert_array
from ..mixture import check_alpha, n_coated, replacement_order
from ..packing import from_system
from .clusters import (
    DEFAULT_RC,
    Clusters,
    CoatedContacts,
    _check_neighbors,
    _node_mask,
    check_rc,
    contact_selection,
)
from .proxy import DEFAULT_THRESHOLD, RigidClusters

KINDS = ("connectivity", "rigid")


class Percolation:
    """Which clusters percolate, periodic (wrapping) or non-periodic (face-to-face spanning).

    Args:
        rc (float): contact factor r_c [dimensionless], >= 1 (default 1.05).
        kind (str): ``"connectivity"`` (clusters of coated grains) or ``"rigid"`` (clusters of
            rigid grains, see :mod:`gelgrain.analysis.proxy`).
        threshold (int): rigid-grain threshold for ``kind="rigid"`` (default 6).
        periodic (bool): True: wrapping through the periodic boundaries; False: the sample is
            cut at the box faces and a cluster must span face to face.

    Example::

        >>> import numpy as np
        >>> from gelgrain.box import Box
        >>> from gelgrain.packing import Packing
        >>> pos = [[x - 1.5, 0.0, 0.0] for x in range(4)]
        >>> p = Packing(Box(4.0, 10.0, 10.0), pos, np.ones(4), typeid=[1, 1, 1, 1])
        >>> Percolation().compute(p).percolates, Percolation(periodic=False).compute(p).spans
        (True, array([ True, False, False]))
    """

    def __init__(self, rc: float = DEFAULT_RC, kind: str = "connectivity",
                 threshold: int = DEFAULT_THRESHOLD, periodic: bool = True):
        self.rc = check_rc(rc)
        if kind not in KINDS:
            raise ValueError(f"kind: got {kind!r}; expected one of {KINDS}")
        self.kind = kind
        self.threshold = check_int(threshold, "threshold", low=0)
        self.periodic = bool(periodic)

    def compute(self, system, mask=None, neighbors=None) -> Percolation:
        """Find the clusters and whether each percolates.

        Args:
            system: a Packing, a gsd frame or ``(box, positions[, diameters])``.
            mask: (N,) bool coated grains (default ``packing.coated``).
            neighbors (Pairs): precomputed ``pairs(packing, factor >= rc)`` to reuse.
        """
        p = from_system(system)
        pr = _check_neighbors(neighbors, p, self.rc)
        if not self.periodic:
            inside = np.all(pr.images == 0, axis=1)
            pr = pr.select(inside)
        if self.kind == "connectivity":
            cl = Clusters(self.rc).compute(p, mask, pr)
            members = cl.cluster_idx
        else:
            cl = RigidClusters(self.rc, self.threshold).compute(p, mask, pr)
            members = cl.cluster_idx
        self._clusters = cl
        k = cl.num_clusters
        if self.periodic:
            self._per_axis = cl.cluster_wraps.copy()
            self._dim = cl.cluster_dimension.copy()
        else:
            s = p.box.make_fractional(p.positions) + 0.5          # in [0, 1)
            w = p.box.perpendicular_widths
            reach = 0.5 * self.rc * p.diameters
            lo = s * w[None, :] < reach[:, None]
            hi = (1.0 - s) * w[None, :] < reach[:, None]
            sel = members >= 0
            touch_lo = np.zeros((k, 3), bool)
            touch_hi = np.zeros((k, 3), bool)
            for a in range(3):
                touch_lo[:, a] = np.bincount(members[sel], weights=lo[sel, a], minlength=k) > 0
                touch_hi[:, a] = np.bincount(members[sel], weights=hi[sel, a], minlength=k) > 0
            self._per_axis = touch_lo & touch_hi
            self._dim = self._per_axis.sum(axis=1).astype(np.int64)
        return self

    def _need(self, name):
        if not hasattr(self, "_clusters"):
            raise AttributeError(f"Percolation.{name}: call compute() first")

    @property
    def clusters(self):
        """The :class:`Clusters` or :class:`RigidClusters` object used."""
        self._need("clusters")
        return self._clusters

    @property
    def cluster_percolates(self) -> np.ndarray:
        """(K, 3) bool per cluster and axis: wraps (periodic) or spans face to face."""
        self._need("cluster_percolates")
        return self._per_axis

    @property
    def cluster_dimension(self) -> np.ndarray:
        """(K,) int64: rank of the wrap vectors (periodic) or number of spanned axes."""
        self._need("cluster_dimension")
        return self._dim

    @property
    def percolating(self) -> np.ndarray:
        """(K,) bool: the cluster percolates along at least one axis."""
        self._need("percolating")
        return self._dim > 0

    @property
    def percolates(self) -> bool:
        """True if any cluster percolates."""
        self._need("percolates")
        return bool(np.any(self._dim > 0))

    @property
    def dimension(self) -> int:
        """Largest percolation dimension over all clusters (0..3)."""
        self._need("dimension")
        return int(self._dim.max()) if self._dim.size else 0

    @property
    def spans(self) -> np.ndarray:
        """(3,) bool: some cluster percolates along box axis a."""
        self._need("spans")
        return np.any(self._per_axis, axis=0) if self._per_axis.size else np.zeros(3, bool)

    def __repr__(self) -> str:
        return (f"Percolation(rc={self.rc!r}, kind={self.kind!r}, threshold={self.threshold!r}, "
                f"periodic={self.periodic!r})")


def default_alphas() -> np.ndarray:
    """The paper's grid alpha = 0.05, 0.10, ..., 1.00 (20 values)."""
    return np.round(np.arange(1, 21) * 0.05, 10)


class NewmanZiff:
    """All alphas at once: Newman-Ziff site addition in the order of one replacement draw.

    Args:
        rc (float): contact factor r_c [dimensionless], >= 1 (default 1.05).
        threshold (int): rigid-grain threshold (default 6).
        alphas: coated number fractions [dimensionless] in [0, 1] at which to report the full
            set of observables (default 0.05..1.00 step 0.05); ``largest_sizes`` covers every
            k = 0..N regardless.

    Example::

        >>> import numpy as np
        >>> from gelgrain.box import Box
        >>> from gelgrain.packing import Packing
        >>> g = np.arange(4.0)
        >>> pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
        >>> p = Packing(Box.cube(4.0), pos, np.ones(64))
        >>> nz = NewmanZiff(alphas=[0.0, 1.0]).compute(p, seed=1)
        >>> nz.beta_c.tolist(), nz.z_cluster.tolist(), nz.dimension_c.tolist()
        ([0.0, 1.0], [0.0, 6.0], [0, 3])
    """

    def __init__(self, rc: float = DEFAULT_RC, threshold: int = DEFAULT_THRESHOLD, alphas=None):
        self.rc = check_rc(rc)
        self.threshold = check_int(threshold, "threshold", low=0)
        a = default_alphas() if alphas is None else np.atleast_1d(
            np.asarray(alphas, dtype=np.float64))
        a = convert_array(a, "alphas", (None,))
        for v in a:
            check_alpha(float(v), "alphas")
        self.alphas = a

    def compute(self, system, order=None, seed=None, neighbors=None) -> NewmanZiff:
        """Run the sweep.

        Args:
            system: a Packing (its own types are ignored: coating follows ``order``).
            order: (N,) int64 replacement order; default ``replacement_order(N, seed)``.
            seed: seed of the replacement draw when ``order`` is None.
            neighbors (Pairs): precomputed ``pairs(packing, factor >= rc)`` to reuse.
        """
        p = from_system(system)
        n = p.n
        if order is None:
            order = replacement_order(n, seed)
        else:
            order = convert_array(order, "order", (n,), dtype=np.int64)
            if n and not np.array_equal(np.sort(order), np.arange(n)):
                raise ValueError("order: expected a permutation of 0..N-1")
        pr = _check_neighbors(neighbors, p, self.rc)
        sel = contact_selection(pr, self.rc)
        start, nbr, nimg = _kcl.pairs_to_csr(n, np.ascontiguousarray(pr.i[sel]),
                                             np.ascontiguousarray(pr.j[sel]),
                                             np.ascontiguousarray(pr.images[sel]))
        ks = np.array([n_coated(n, float(a)) for a in self.alphas], np.int64)
        perm = np.argsort(ks, kind="stable")
        largest, largest_r, snaps, axes = _kcl.newman_ziff(n, start, nbr, nimg, order, ks[perm],
                                                            self.threshold)
        inv = np.empty_like(perm)
        inv[perm] = np.arange(perm.size)
        snaps = snaps[inv]
        axes = axes[inv]
        self._n = n
        self._order = order
        self._k = ks
        self._largest = largest
        self._largest_r = largest_r
        self._snaps = snaps
        self._axes = axes
        return self

    def _need(self, name):
        if not hasattr(self, "_snaps"):
            raise AttributeError(f"NewmanZiff.{name}: call compute() first")

    def _ratio(self, col):
        k = self._k
        return np.where(k > 0, self._snaps[:, col] / np.maximum(k, 1), 0.0)

    @property
    def order(self) -> np.ndarray:
        """(N,) int64 replacement order used."""
        self._need("order")
        return self._order

    @property
    def n_coated(self) -> np.ndarray:
        """(S,) int64 coated grains round(alpha N) at each alpha."""
        self._need("n_coated")
        return self._k

    @property
    def largest_sizes(self) -> np.ndarray:
        """(N + 1,) int64 N_c^max after k = 0..N grains are coated."""
        self._need("largest_sizes")
        return self._largest

    @property
    def largest_rigid_sizes(self) -> np.ndarray:
        """(N + 1,) int64 N_r^max after k = 0..N grains are coated."""
        self._need("largest_rigid_sizes")
        return self._largest_r

    @property
    def beta_c_curve(self) -> tuple[np.ndarray, np.ndarray]:
        """(alpha_k, beta_c) for every k = 1..N: alpha_k = k / N."""
        self._need("beta_c_curve")
        k = np.arange(1, self._n + 1)
        return k / self._n, self._largest[1:] / k

    @property
    def beta_r_curve(self) -> tuple[np.ndarray, np.ndarray]:
        """(alpha_k, beta_r) for every k = 1..N."""
        self._need("beta_r_curve")
        k = np.arange(1, self._n + 1)
        return k / self._n, self._largest_r[1:] / k

    @property
    def beta_c(self) -> np.ndarray:
        """(S,) N_c^max / (N alpha) at each alpha (0 where nothing is coated)."""
        self._need("beta_c")
        return self._ratio(0)

    @property
    def z_cluster(self) -> np.ndarray:
        """(S,) mean coated contact number of the largest cluster at each alpha."""
        self._need("z_cluster")
        s = self._snaps
        return np.where(s[:, 0] > 0, 2.0 * s[:, 1] / np.maximum(s[:, 0], 1), 0.0)

    @property
    def dimension_c(self) -> np.ndarray:
        """(S,) int64 percolation dimension (wrap rank) of the largest cluster."""
        self._need("dimension_c")
        return self._snaps[:, 2].copy()

    @property
    def max_dimension_c(self) -> np.ndarray:
        """(S,) int64 largest wrap rank over all clusters."""
        self._need("max_dimension_c")
        return self._snaps[:, 3].copy()

    @property
    def wrap_c(self) -> np.ndarray:
        """(S,) bool: the largest cluster wraps."""
        self._need("wrap_c")
        return self._snaps[:, 2] > 0

    @property
    def wrap_axes_c(self) -> np.ndarray:
        """(S, 3) bool: axes along which the largest cluster wraps."""
        self._need("wrap_axes_c")
        return self._axes[:, 0, :].copy()

    @property
    def num_clusters(self) -> np.ndarray:
        """(S,) int64 number of connectivity clusters."""
        self._need("num_clusters")
        return self._snaps[:, 4].copy()

    @property
    def beta_r(self) -> np.ndarray:
        """(S,) N_r^max / (N alpha)."""
        self._need("beta_r")
        return self._ratio(5)

    @property
    def dimension_r(self) -> np.ndarray:
        """(S,) int64 wrap rank of the largest rigid cluster."""
        self._need("dimension_r")
        return self._snaps[:, 6].copy()

    @property
    def wrap_r(self) -> np.ndarray:
        """(S,) bool: the largest rigid cluster wraps."""
        self._need("wrap_r")
        return self._snaps[:, 6] > 0

    @property
    def wrap_axes_r(self) -> np.ndarray:
        """(S, 3) bool: axes along which the largest rigid cluster wraps."""
        self._need("wrap_axes_r")
        return self._axes[:, 1, :].copy()

    @property
    def num_rigid_clusters(self) -> np.ndarray:
        """(S,) int64 number of rigid clusters."""
        self._need("num_rigid_clusters")
        return self._snaps[:, 8].copy()

    @property
    def num_rigid(self) -> np.ndarray:
        """(S,) int64 number of rigid grains."""
        self._need("num_rigid")
        return self._snaps[:, 9].copy()

    def __repr__(self) -> str:
        return (f"NewmanZiff(rc={self.rc!r}, threshold={self.threshold!r}, "
                f"alphas={self.alphas.tolist()!r})")


def direct(system, alphas, order, rc: float = DEFAULT_RC, threshold: int = DEFAULT_THRESHOLD,
           neighbors=None) -> dict:
    """The same observables as :class:`NewmanZiff`, computed alpha by alpha (reference method).

    Returns:
        dict of (S,) arrays: beta_c, z_cluster, dimension_c, beta_r, dimension_r, num_rigid.
    """
    p = from_system(system)
    rc = check_rc(rc)
    pr = _check_neighbors(neighbors, p, rc)
    out = {k: [] for k in ("beta_c", "z_cluster", "dimension_c", "beta_r", "dimension_r",
                           "num_rigid")}
    from ..mixture import coated_mask

    for a in np.atleast_1d(alphas):
        m = _node_mask(p, coated_mask(p.n, float(a), order=order))
        c = Clusters(rc).compute(p, m, pr)
        r = RigidClusters(rc, threshold).compute(p, m, pr)
        out["beta_c"].append(c.beta_c)
        out["z_cluster"].append(c.z_largest)
        out["dimension_c"].append(c.largest_dimension)
        out["beta_r"].append(r.beta_r)
        out["dimension_r"].append(r.largest_dimension)
        out["num_rigid"].append(r.num_rigid)
    return {k: np.asarray(v) for k, v in out.items()}


__all__ = ["CoatedContacts", "NewmanZiff", "Percolation", "default_alphas", "direct"]
