"""Coated contact network and connectivity clusters of coated grains (Fujio et al., figure 4).

Two grains are in contact when ``r_ij < r_c (d_i + d_j)/2`` (default r_c = 1.05, the range of the
paper's attraction); the *coated network* keeps the contacts whose two grains are both coated.
Connectivity clusters are its connected components. With N grains of which N alpha are coated,
the paper's order parameter is

.. math::

    \\beta_c = N_c^{max} / (N \\alpha),

the fraction of coated grains in the largest cluster, and Z is the mean coated contact number of
the largest cluster, 2 E / N_c^{max} with E its number of coated contacts.

Clusters are found by union-find with integer image offsets (:mod:`gelgrain._kernels.clusters`),
so each cluster also gets its exact periodic *wrapping*: the rank of its wrap vectors (0 to 3,
the percolation dimension) and the box axes it wraps along. Clusters are labelled 0, 1, ... by
decreasing size (ties: smallest member index first), so label 0 is the largest cluster.
"""

from __future__ import annotations

import numpy as np

from .._kernels import clusters as _kcl
from .._validate import check_real, convert_array
from ..neighbors import Pairs, pairs
from ..packing import Packing, from_system

DEFAULT_RC = 1.05


def check_rc(rc) -> float:
    """Contact factor r_c [dimensionless]: finite and >= 1 (contacts include all overlaps)."""
    return check_real(rc, "rc", low=1.0)


def _node_mask(p: Packing, mask) -> np.ndarray:
    if mask is None:
        return np.ascontiguousarray(p.coated)
    m = np.asarray(mask)
    if m.dtype != bool:
        raise TypeError(f"mask: dtype {m.dtype}; expected a bool array of shape ({p.n},)")
    return convert_array(m, "mask", (p.n,), dtype=np.bool_)


def _check_neighbors(neighbors, p: Packing, rc: float) -> Pairs:
    if neighbors is None:
        return pairs(p, factor=rc)
    if not isinstance(neighbors, Pairs):
        raise TypeError(f"neighbors: got {type(neighbors).__name__}; expected "
                        "gelgrain.neighbors.Pairs from pairs(packing, factor=rc)")
    if len(neighbors) and (neighbors.i.max() >= p.n or neighbors.j.max() >= p.n):
        raise ValueError(f"neighbors: indices beyond N = {p.n}; built for another packing?")
    return neighbors


def contact_selection(pr: Pairs, rc: float) -> np.ndarray:
    """(M,) bool: the pairs of ``pr`` in contact, r < rc * (d_i + d_j)/2.

    ``pr`` may have been built with a larger factor (e.g. the largest r_c of a sweep).
    """
    return pr.distances < rc * pr.contact_distances


class CoatedContacts:
    """The coated contact network: contacts (r < r_c s_ij) between two coated grains.

    Args:
        rc (float): contact factor r_c [dimensionless], >= 1 (default 1.05).

    Example::

        >>> import numpy as np
        >>> from gelgrain.box import Box
        >>> from gelgrain.packing import Packing
        >>> p = Packing(Box.cube(10.0), [[0, 0, 0], [1.02, 0, 0], [3, 0, 0]], np.ones(3),
        ...             typeid=[1, 1, 1])
        >>> CoatedContacts(rc=1.05).compute(p).num_contacts
        1
    """

    def __init__(self, rc: float = DEFAULT_RC):
        self.rc = check_rc(rc)

    def compute(self, system, mask=None, neighbors=None) -> CoatedContacts:
        """Build the network.

        Args:
            system: a Packing, a gsd frame or ``(box, positions[, diameters])``.
            mask: (N,) bool coated grains (default ``packing.coated``).
            neighbors (Pairs): precomputed ``pairs(packing, factor >= rc)`` to reuse.
        """
        p = from_system(system)
        node = _node_mask(p, mask)
        pr = _check_neighbors(neighbors, p, self.rc)
        sel = contact_selection(pr, self.rc) & node[pr.i] & node[pr.j]
        self._n = p.n
        self._mask = node
        self._i = np.ascontiguousarray(pr.i[sel])
        self._j = np.ascontiguousarray(pr.j[sel])
        self._images = np.ascontiguousarray(pr.images[sel])
        self._degrees = (np.bincount(self._i, minlength=p.n)
                         + np.bincount(self._j, minlength=p.n)).astype(np.int64)
        return self

    def _need(self, name):
        if not hasattr(self, "_i"):
            raise AttributeError(f"{type(self).__name__}.{name}: call compute() first")

    @property
    def i(self) -> np.ndarray:
        """(M,) int64 first grain of each coated contact (i < j)."""
        self._need("i")
        return self._i

    @property
    def j(self) -> np.ndarray:
        """(M,) int64 second grain of each coated contact."""
        self._need("j")
        return self._j

    @property
    def images(self) -> np.ndarray:
        """(M, 3) int64: the contact vector is ``r_j + h @ images - r_i``."""
        self._need("images")
        return self._images

    @property
    def degrees(self) -> np.ndarray:
        """(N,) int64 coated contact number of every grain (0 for uncoated grains)."""
        self._need("degrees")
        return self._degrees

    @property
    def mask(self) -> np.ndarray:
        """(N,) bool coated grains."""
        self._need("mask")
        return self._mask

    @property
    def num_contacts(self) -> int:
        """Number of coated contacts."""
        self._need("num_contacts")
        return int(self._i.shape[0])

    def __repr__(self) -> str:
        return f"{type(self).__name__}(rc={self.rc!r})"


class _Labelled:
    """Shared result storage: clusters of the nodes in a mask through a set of edges."""

    def _label(self, p: Packing, node: np.ndarray, i, j, img, n_ref: int):
        root, offsets, size, edges, minidx, rank, basis = _kcl.label_clusters(
            p.n, i, j, img, node)
        roots = np.flatnonzero((root == np.arange(p.n)) & node)
        order = np.lexsort((minidx[roots], -size[roots]))
        roots = roots[order]
        relabel = np.full(p.n, -1, np.int64)
        relabel[roots] = np.arange(roots.size)
        idx = np.full(p.n, -1, np.int64)
        idx[node] = relabel[root[node]]
        self._n = p.n
        self._n_ref = int(n_ref)
        self._cluster_idx = idx
        self._sizes = size[roots].copy()
        self._edges = edges[roots].copy()
        self._rank = rank[roots].copy()
        b = basis[roots]
        self._basis = b
        kk = np.arange(3)[None, :, None] < self._rank[:, None, None]
        self._wraps = np.any((b != 0) & kk, axis=1)
        self._offsets = offsets

    def _need(self, name):
        if not hasattr(self, "_cluster_idx"):
            raise AttributeError(f"{type(self).__name__}.{name}: call compute() first")

    @property
    def cluster_idx(self) -> np.ndarray:
        """(N,) int64 cluster label of each grain (0 = largest), -1 for grains not in the set."""
        self._need("cluster_idx")
        return self._cluster_idx

    @property
    def num_clusters(self) -> int:
        """Number of clusters (isolated grains count as clusters of size 1)."""
        self._need("num_clusters")
        return int(self._sizes.size)

    @property
    def cluster_sizes(self) -> np.ndarray:
        """(K,) int64 number of grains per cluster, in decreasing order."""
        self._need("cluster_sizes")
        return self._sizes

    @property
    def cluster_contacts(self) -> np.ndarray:
        """(K,) int64 number of contacts inside each cluster."""
        self._need("cluster_contacts")
        return self._edges

    @property
    def largest_size(self) -> int:
        """Size of the largest cluster (0 when there is none)."""
        self._need("largest_size")
        return int(self._sizes[0]) if self._sizes.size else 0

    @property
    def z_largest(self) -> float:
        """Mean contact number in the largest cluster, 2 E / N^max [dimensionless] (0 if none)."""
        self._need("z_largest")
        return float(2.0 * self._edges[0] / self._sizes[0]) if self._sizes.size else 0.0

    @property
    def size_distribution(self) -> tuple[np.ndarray, np.ndarray]:
        """(s, n_s): distinct cluster sizes (ascending) and the number of clusters of each."""
        self._need("size_distribution")
        s, c = np.unique(self._sizes, return_counts=True)
        return s.astype(np.int64), c.astype(np.int64)

    @property
    def cluster_dimension(self) -> np.ndarray:
        """(K,) int64 percolation dimension of each cluster: rank of its wrap vectors (0..3)."""
        self._need("cluster_dimension")
        return self._rank

    @property
    def cluster_wraps(self) -> np.ndarray:
        """(K, 3) bool: the cluster wraps along box axis a (a wrap vector has component a)."""
        self._need("cluster_wraps")
        return self._wraps

    @property
    def wrap_vectors(self) -> np.ndarray:
        """(K, 3, 3) int64 basis of each cluster's wrap vectors (rows beyond the rank are 0)."""
        self._need("wrap_vectors")
        return self._basis

    @property
    def largest_dimension(self) -> int:
        """Percolation dimension of the largest cluster (0 if none)."""
        self._need("largest_dimension")
        return int(self._rank[0]) if self._rank.size else 0

    @property
    def largest_wraps(self) -> bool:
        """True if the largest cluster wraps around the periodic box in at least one direction."""
        return self.largest_dimension > 0

    @property
    def image_offsets(self) -> np.ndarray:
        """(N, 3) int64 cell of each grain relative to its cluster's root: ``r + h @ offsets``
        are positions with every cluster unwrapped (a wrapping cluster cannot be unwrapped
        entirely; its offsets follow a spanning tree)."""
        self._need("image_offsets")
        return self._offsets


class Clusters(_Labelled):
    """Connectivity clusters of coated grains through coated contacts.

    Args:
        rc (float): contact factor r_c [dimensionless], >= 1 (default 1.05).

    Example::

        >>> import numpy as np
        >>> from gelgrain.box import Box
        >>> from gelgrain.packing import Packing
        >>> pos = [[x, 0.0, 0.0] for x in range(4)]          # a chain around a box of length 4
        >>> p = Packing(Box(4.0, 10.0, 10.0), pos, np.ones(4), typeid=[1, 1, 1, 1])
        >>> c = Clusters().compute(p)
        >>> c.num_clusters, c.largest_dimension, c.cluster_wraps[0].tolist()
        (1, 1, [True, False, False])
    """

    def __init__(self, rc: float = DEFAULT_RC):
        self.rc = check_rc(rc)

    def compute(self, system, mask=None, neighbors=None) -> Clusters:
        """Label the clusters.

        Args:
            system: a Packing, a gsd frame or ``(box, positions[, diameters])``.
            mask: (N,) bool coated grains (default ``packing.coated``).
            neighbors (Pairs): precomputed ``pairs(packing, factor >= rc)`` to reuse.
        """
        p = from_system(system)
        net = CoatedContacts(self.rc).compute(p, mask, neighbors)
        self._network = net
        self._label(p, net.mask, net.i, net.j, net.images, int(net.mask.sum()))
        return self

    @property
    def network(self) -> CoatedContacts:
        """The coated contact network used."""
        self._need("network")
        return self._network

    @property
    def num_coated(self) -> int:
        """Number of coated grains, N alpha."""
        self._need("num_coated")
        return self._n_ref

    @property
    def alpha(self) -> float:
        """Coated number fraction [dimensionless]."""
        self._need("alpha")
        return self._n_ref / self._n if self._n else 0.0

    @property
    def beta_c(self) -> float:
        """N_c^max / (N alpha): fraction of coated grains in the largest cluster (0 if none)."""
        self._need("beta_c")
        return self.largest_size / self._n_ref if self._n_ref else 0.0

    def plot(self, system, ax=None, **kwargs):
        """3D scatter of the coated grains coloured by cluster size (see
        :func:`gelgrain.plot.clusters_3d`)."""
        from .. import plot

        return plot.clusters_3d(system, self.cluster_idx, ax=ax, **kwargs)

    def __repr__(self) -> str:
        return f"Clusters(rc={self.rc!r})"
