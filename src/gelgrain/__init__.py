"""gelgrain: simulation and analysis of gel-like granular mixtures of coated and uncoated grains.

Reduced units throughout: length = mean grain diameter, repulsive stiffness k = 1 (energy =
k x length^2), drag gamma = 1 (time = gamma / k in overdamped dynamics), mass = 1 in FIRE.
See ``docs/units.md``.
"""

from ._version import __version__
from .box import Box
from .minimize import FireParams, FireState, MinimizeResult, fire
from .neighbors import NeighborList, pairs
from .packing import Packing, from_system
from .potentials import Harmonic

__all__ = [
    "Box",
    "FireParams",
    "FireState",
    "Harmonic",
    "MinimizeResult",
    "NeighborList",
    "Packing",
    "__version__",
    "fire",
    "from_system",
    "pairs",
]

__citation__ = (
    "H. Fujio, H. Yokota, M. Tani, R. Kurita, Gel-like granular materials with high durability "
    "and high deformability (arXiv:2302.09770) -- the model gelgrain implements."
)
