"""Contacts of a packing: coordination, rattlers and the mechanical backbone."""

from __future__ import annotations

import numpy as np

from .._kernels.graph import strip_low_degree
from .._validate import check_int, check_real
from ..neighbors import pairs
from ..packing import from_system


def contact_pairs(system, tol: float = 0.0):
    """Pairs in contact, r < (1 + tol) (d_i + d_j)/2 (``tol = 0``: overlapping pairs).

    Args:
        tol (float): relative gap tolerance [dimensionless], >= 0.
    """
    tol = check_real(tol, "tol", low=0.0)
    pr = pairs(system, factor=1.0 + tol)
    return pr


def rattler_mask(system, zmin: int = 4, tol: float = 0.0) -> np.ndarray:
    """(N,) bool mask of rattlers: grains left with fewer than ``zmin`` contacts after removing,
    iteratively, every grain with fewer than ``zmin`` contacts (zmin = d + 1 = 4 in 3D)."""
    p = from_system(system)
    zmin = check_int(zmin, "zmin", low=1)
    pr = contact_pairs(p, tol)
    alive = strip_low_degree(p.n, pr.i, pr.j, zmin)
    return ~alive


def backbone(system, zmin: int = 4, tol: float = 0.0) -> dict:
    """Mean contact number of all grains and of the backbone (rattlers removed).

    Returns:
        dict with ``z_all`` (2 N_c / N), ``z_backbone`` (2 N_c,bb / N_bb), ``n_backbone``,
        ``rattler_fraction`` and ``n_contacts``.
    """
    p = from_system(system)
    pr = contact_pairs(p, tol)
    alive = strip_low_degree(p.n, pr.i, pr.j, int(zmin))
    keep = alive[pr.i] & alive[pr.j]
    nbb = int(alive.sum())
    return {
        "z_all": 2.0 * len(pr) / p.n,
        "z_backbone": 2.0 * int(keep.sum()) / nbb if nbb else 0.0,
        "n_backbone": nbb,
        "rattler_fraction": 1.0 - nbb / p.n,
        "n_contacts": len(pr),
    }
