"""The configuration object that flows through gelgrain: :class:`Packing`.

A packing holds positions [length], diameters [length], a periodic :class:`~gelgrain.box.Box`,
per-particle type ids with type names (``"uncoated"``, ``"coated"`` by default), integer images
for unwrapping, and a metadata dict (protocol, parameters, seed, gelgrain version, phi, energy,
pressure...). :mod:`gelgrain.io.gsd` writes and reads it as GSD.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from ._validate import convert_array
from ._version import __version__
from .box import Box

DEFAULT_TYPES = ("uncoated", "coated")


@dataclass
class Packing:
    """Positions, sizes and types of N spheres in a periodic box.

    Args:
        box (Box): the periodic box (anything :meth:`Box.from_box` accepts).
        positions: (N, 3) float64 positions [length]; wrapped into the box on construction.
        diameters: (N,) float64 diameters [length], > 0.
        typeid: (N,) int64 index into ``types`` (default all 0, uncoated).
        types (tuple[str, ...]): type names (default ``("uncoated", "coated")``).
        images: (N, 3) int64 periodic images (default zeros).
        metadata (dict): free-form, JSON-serialisable information; ``gelgrain_version`` is added.

    Example::

        >>> import numpy as np
        >>> p = Packing(Box.cube(3.0), np.zeros((1, 3)), np.ones(1))
        >>> p.n
        1
    """

    box: Box
    positions: np.ndarray
    diameters: np.ndarray
    typeid: np.ndarray | None = None
    types: tuple = DEFAULT_TYPES
    images: np.ndarray | None = None
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        self.box = Box.from_box(self.box)
        pos = convert_array(self.positions, "positions", (None, 3))
        n = pos.shape[0]
        self.diameters = convert_array(self.diameters, "diameters", (n,))
        if n and np.any(self.diameters <= 0):
            raise ValueError(
                f"diameters: {int(np.count_nonzero(self.diameters <= 0))} value(s) <= 0; "
                "expected positive diameters"
            )
        self.types = tuple(str(t) for t in self.types)
        if len(self.types) == 0:
            raise ValueError("types: empty; expected at least one type name")
        if self.typeid is None:
            self.typeid = np.zeros(n, np.int64)
        else:
            self.typeid = convert_array(self.typeid, "typeid", (n,), dtype=np.int64)
            if n and (self.typeid.min() < 0 or self.typeid.max() >= len(self.types)):
                raise ValueError(
                    f"typeid: values in [{self.typeid.min()}, {self.typeid.max()}]; expected "
                    f"indices into types (0..{len(self.types) - 1})"
                )
        img = None if self.images is None else convert_array(
            self.images, "images", (n, 3), dtype=np.int64)
        self.positions, self.images = self.box.wrap_positions(pos, img)
        self.metadata = dict(self.metadata)
        self.metadata.setdefault("gelgrain_version", __version__)

    # ----------------------------------------------------------------- basic properties
    @property
    def n(self) -> int:
        """Number of particles."""
        return int(self.positions.shape[0])

    @property
    def phi(self) -> float:
        """Packing fraction: total sphere volume over box volume [dimensionless]."""
        return float(np.pi / 6.0 * np.sum(self.diameters**3) / self.box.volume)

    def type_index(self, name: str) -> int:
        """Index of type ``name`` in :attr:`types`."""
        try:
            return self.types.index(name)
        except ValueError:
            raise ValueError(f"type {name!r} not in types {self.types}") from None

    @property
    def coated(self) -> np.ndarray:
        """(N,) bool mask of coated grains (type ``"coated"``; all False if no such type)."""
        if "coated" not in self.types:
            return np.zeros(self.n, bool)
        return self.typeid == self.types.index("coated")

    @property
    def unwrapped_positions(self) -> np.ndarray:
        """Positions plus box images (N, 3) [length]."""
        return self.box.unwrap(self.positions, self.images)

    # ------------------------------------------------------------------ copies
    def copy(self) -> Packing:
        """A deep copy."""
        return Packing(self.box, self.positions.copy(), self.diameters.copy(), self.typeid.copy(),
                       self.types, self.images.copy(), copy.deepcopy(self.metadata))

    def replace(self, **changes) -> Packing:
        """A copy with some fields replaced (arrays are copied)."""
        kw = {
            "box": self.box, "positions": self.positions.copy(), "diameters": self.diameters.copy(),
            "typeid": self.typeid.copy(), "types": self.types, "images": self.images.copy(),
            "metadata": copy.deepcopy(self.metadata),
        }
        kw.update(changes)
        return Packing(**kw)

    def __repr__(self) -> str:
        return (f"Packing(n={self.n}, box={self.box!r}, phi={self.phi:.6f}, types={self.types}, "
                f"protocol={self.metadata.get('protocol')!r})")


def from_system(system) -> Packing:
    """Turn a ``system`` into a :class:`Packing`.

    Accepts a Packing or a tuple ``(box, positions[, diameters])`` (diameters default to 1).
    Files and ``gsd.hoomd.Frame`` objects are read by :mod:`gelgrain.io.gsd`
    (``read_packing``, ``frame_to_packing``), which builds on this module.
    """
    if isinstance(system, Packing):
        return system
    if isinstance(system, tuple):
        if len(system) == 2:
            box, pos = system
            pos = np.asarray(pos, dtype=np.float64)
            return Packing(box, pos, np.ones(len(pos)))
        if len(system) == 3:
            return Packing(*system)
    if hasattr(system, "particles") and hasattr(system, "configuration"):
        raise TypeError("system: got a gsd.hoomd.Frame; convert it with "
                        "gelgrain.io.gsd.frame_to_packing")
    raise TypeError(
        f"system: got {type(system).__name__}; expected a Packing or a tuple "
        "(box, positions[, diameters])"
    )
