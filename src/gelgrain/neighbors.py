"""Neighbour lists: cell list + Verlet list with a skin, and pair enumeration for analysis.

A :class:`NeighborList` holds a CSR list (``start``, ``nbr``, ``code``) of all pairs closer than
``factor * (d_i + d_j)/2 + skin`` [length] under the minimum image; ``code`` stores the image of
the neighbour (see :mod:`gelgrain._kernels.cells`). :func:`pairs` gives a flat half list
(i < j) with integer image offsets, the form the cluster and percolation analyses use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._kernels import cells as _kcells
from ._validate import check_real
from .errors import raise_for_status
from .packing import Packing, from_system


@dataclass(frozen=True)
class NeighborList:
    """CSR neighbour list of a packing.

    Attributes:
        start: (N + 1,) int64 offsets into ``nbr``.
        nbr: (M,) int64 neighbour indices.
        code: (M,) int8 image codes (0..26).
        factor (float): cutoff factor on s = (d_i + d_j)/2 [dimensionless].
        skin (float): extra cutoff [length].
        half (bool): only pairs with j > i are stored.
    """

    start: np.ndarray
    nbr: np.ndarray
    code: np.ndarray
    factor: float
    skin: float
    half: bool

    @classmethod
    def build(cls, system, factor: float = 1.0, skin: float = 0.0,
              half: bool = False) -> NeighborList:
        """Build the list for ``system`` (a Packing or anything :func:`from_system` accepts).

        Args:
            factor (float): pairs with r < factor * s + skin are listed, s = (d_i + d_j)/2.
            skin (float): extra distance [length], >= 0.
            half (bool): store each pair once (i < j) instead of twice.
        """
        p = from_system(system)
        factor = check_real(factor, "factor", low=0.0, low_open=True)
        skin = check_real(skin, "skin", low=0.0)
        start, nbr, code, status = _kcells.build_list(
            p.positions, p.diameters, p.box.to_matrix(), factor, skin, bool(half))
        raise_for_status(status, "NeighborList.build")
        return cls(start, nbr, code, factor, skin, bool(half))

    @property
    def num_pairs(self) -> int:
        """Number of stored (directed if full) pairs."""
        return int(self.nbr.shape[0])

    @property
    def counts(self) -> np.ndarray:
        """Neighbours per particle (N,)."""
        return np.diff(self.start)


@dataclass(frozen=True)
class Pairs:
    """A flat list of pairs i < j.

    Attributes:
        i, j: (M,) int64 indices.
        images: (M, 3) int64: the pair vector is ``r_j + h @ images - r_i`` (minimum image).
        vectors: (M, 3) float64 pair vectors r_j - r_i [length].
        distances: (M,) float64 [length].
        contact_distances: (M,) float64 s = (d_i + d_j)/2 [length].
    """

    i: np.ndarray
    j: np.ndarray
    images: np.ndarray
    vectors: np.ndarray
    distances: np.ndarray
    contact_distances: np.ndarray

    def __len__(self) -> int:
        return int(self.i.shape[0])

    def select(self, mask) -> Pairs:
        """The subset of pairs where ``mask`` (M,) is True."""
        m = np.asarray(mask, bool)
        return Pairs(self.i[m], self.j[m], self.images[m], self.vectors[m], self.distances[m],
                     self.contact_distances[m])


def pairs(system, factor: float = 1.0) -> Pairs:
    """All pairs with r < factor * (d_i + d_j)/2 under the minimum image, each once (i < j).

    Args:
        system: a Packing, a gsd frame or ``(box, positions[, diameters])``.
        factor (float): contact criterion as a multiple of s [dimensionless], e.g. r_c = 1.05.
    """
    p: Packing = from_system(system)
    nl = NeighborList.build(p, factor=factor, skin=0.0, half=True)
    i, j, img = _kcells.list_to_pairs(nl.start, nl.nbr, nl.code)
    h = p.box.to_matrix()
    vec = p.positions[j] + img @ h.T - p.positions[i]
    dist = np.sqrt(np.einsum("ij,ij->i", vec, vec))
    s = 0.5 * (p.diameters[i] + p.diameters[j])
    return Pairs(i, j, img, vec, dist, s)
