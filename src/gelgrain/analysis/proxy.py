"""The paper's rigid-grain proxy (Fujio et al., figure 5).

Following Maxwell counting (a grain needs about 2d = 6 constraints in 3D), a coated grain is
*rigid* when it has at least ``threshold`` coated contacts (default 6; the paper writes "over 6",
and ">= 6" is the reading that reproduces its beta_r). Rigid clusters are the connected
components of rigid grains through coated contacts, and

.. math::

    \\beta_r = N_r^{max} / (N \\alpha),

the size of the largest rigid cluster over the number of coated grains. This is a counting
proxy, not a rigidity-percolation (pebble game) analysis. Rigid clusters get the same exact
periodic wrapping analysis as the connectivity clusters (:mod:`gelgrain.analysis.clusters`).
"""

from __future__ import annotations

import numpy as np

from .._validate import check_int
from ..packing import from_system
from .clusters import DEFAULT_RC, CoatedContacts, _Labelled, check_rc

DEFAULT_THRESHOLD = 6


class RigidClusters(_Labelled):
    """Rigid coated grains (>= ``threshold`` coated contacts) and their clusters.

    Args:
        rc (float): contact factor r_c [dimensionless], >= 1 (default 1.05).
        threshold (int): minimum number of coated contacts of a rigid grain (default 6).

    Example::

        >>> import numpy as np
        >>> from gelgrain.box import Box
        >>> from gelgrain.packing import Packing
        >>> g = np.arange(3.0)
        >>> pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
        >>> p = Packing(Box.cube(3.0), pos, np.ones(27), typeid=np.ones(27, int))
        >>> r = RigidClusters().compute(p)   # simple cubic, fully coated: Z = 6 everywhere
        >>> r.beta_r, r.largest_dimension
        (1.0, 3)
    """

    def __init__(self, rc: float = DEFAULT_RC, threshold: int = DEFAULT_THRESHOLD):
        self.rc = check_rc(rc)
        self.threshold = check_int(threshold, "threshold", low=0)

    def compute(self, system, mask=None, neighbors=None) -> RigidClusters:
        """Find the rigid grains and their clusters.

        Args:
            system: a Packing, a gsd frame or ``(box, positions[, diameters])``.
            mask: (N,) bool coated grains (default ``packing.coated``).
            neighbors (Pairs): precomputed ``pairs(packing, factor >= rc)`` to reuse.
        """
        p = from_system(system)
        net = CoatedContacts(self.rc).compute(p, mask, neighbors)
        rigid = net.mask & (net.degrees >= self.threshold)
        self._network = net
        self._rigid = rigid
        self._label(p, rigid, net.i, net.j, net.images, int(net.mask.sum()))
        return self

    @property
    def rigid(self) -> np.ndarray:
        """(N,) bool rigid grains."""
        self._need("rigid")
        return self._rigid

    @property
    def num_rigid(self) -> int:
        """Number of rigid grains."""
        self._need("num_rigid")
        return int(self._rigid.sum())

    @property
    def coated_degrees(self) -> np.ndarray:
        """(N,) int64 coated contact number of every grain."""
        self._need("coated_degrees")
        return self._network.degrees

    @property
    def num_coated(self) -> int:
        """Number of coated grains, N alpha."""
        self._need("num_coated")
        return self._n_ref

    @property
    def beta_r(self) -> float:
        """N_r^max / (N alpha) (0 when nothing is coated)."""
        self._need("beta_r")
        return self.largest_size / self._n_ref if self._n_ref else 0.0

    def plot(self, system, ax=None, **kwargs):
        """3D scatter of the rigid grains coloured by rigid-cluster size."""
        from .. import plot

        return plot.clusters_3d(system, self.cluster_idx, ax=ax, **kwargs)

    def __repr__(self) -> str:
        return f"RigidClusters(rc={self.rc!r}, threshold={self.threshold!r})"


def rigid_clusters(system, rc: float = DEFAULT_RC, threshold: int = DEFAULT_THRESHOLD,
                   mask=None) -> RigidClusters:
    """Shortcut for ``RigidClusters(rc, threshold).compute(system, mask)``."""
    return RigidClusters(rc, threshold).compute(from_system(system), mask)
