"""Periodic simulation boxes (HOOMD/GSD/freud convention).

A box has edge lengths ``Lx, Ly, Lz`` [length] and dimensionless tilt factors ``xy, xz, yz``.
Its vectors are the columns of the upper-triangular matrix

    h = [[Lx, xy Ly, xz Lz],
         [0,  Ly,    yz Lz],
         [0,  0,     Lz   ]]

and positions lie in the primary cell, fractional coordinates in [-1/2, 1/2). Unwrapped
positions are ``r + h @ image`` with integer ``image`` per particle. Simple shear is a change of
``xy``; every kernel takes ``h`` so tilted boxes need no special code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._kernels import box as _kbox
from ._kernels.cells import perpendicular_widths
from ._validate import check_real, convert_array


@dataclass(frozen=True)
class Box:
    """A triclinic periodic box.

    Args:
        Lx, Ly, Lz (float): edge lengths [length], > 0.
        xy, xz, yz (float): tilt factors [dimensionless].

    Example::

        >>> box = Box.cube(10.0)
        >>> box.volume
        1000.0
    """

    Lx: float
    Ly: float
    Lz: float
    xy: float = 0.0
    xz: float = 0.0
    yz: float = 0.0

    def __post_init__(self):
        for name in ("Lx", "Ly", "Lz"):
            v = check_real(getattr(self, name), name, low=0.0, low_open=True)
            object.__setattr__(self, name, v)
        for name in ("xy", "xz", "yz"):
            object.__setattr__(self, name, check_real(getattr(self, name), name))

    @classmethod
    def cube(cls, L: float) -> Box:
        """A cubic box of edge ``L`` [length]."""
        return cls(L, L, L)

    @classmethod
    def from_box(cls, box) -> Box:
        """Build a Box from a Box, a 3x3 matrix, ``[Lx, Ly, Lz(, xy, xz, yz)]``, a dict, or any
        object with ``Lx``... attributes (a ``gsd.hoomd`` box array, a freud or HOOMD box)."""
        if isinstance(box, Box):
            return box
        if isinstance(box, dict):
            return cls(**{k: float(v) for k, v in box.items()})
        if hasattr(box, "Lx"):
            return cls(box.Lx, box.Ly, box.Lz, getattr(box, "xy", 0.0), getattr(box, "xz", 0.0),
                       getattr(box, "yz", 0.0))
        arr = np.asarray(box, dtype=np.float64)
        if arr.shape == (3, 3):
            if abs(arr[1, 0]) > 0 or abs(arr[2, 0]) > 0 or abs(arr[2, 1]) > 0:
                raise ValueError(
                    "box: the 3x3 matrix must be upper triangular (columns are a1, a2, a3)")
            Lx, Ly, Lz = arr[0, 0], arr[1, 1], arr[2, 2]
            return cls(Lx, Ly, Lz, arr[0, 1] / Ly, arr[0, 2] / Lz, arr[1, 2] / Lz)
        if arr.shape in ((3,), (6,)):
            return cls(*[float(a) for a in arr])
        raise ValueError(f"box: cannot interpret {box!r} as a box; expected a Box, a 3x3 upper "
                         "triangular matrix, [Lx, Ly, Lz] or [Lx, Ly, Lz, xy, xz, yz]")

    def to_matrix(self) -> np.ndarray:
        """The (3, 3) float64 matrix ``h`` whose columns are the box vectors [length]."""
        return np.array(
            [[self.Lx, self.xy * self.Ly, self.xz * self.Lz],
             [0.0, self.Ly, self.yz * self.Lz],
             [0.0, 0.0, self.Lz]],
            dtype=np.float64,
        )

    def to_list(self) -> list[float]:
        """``[Lx, Ly, Lz, xy, xz, yz]`` as stored in GSD ``configuration/box``."""
        return [self.Lx, self.Ly, self.Lz, self.xy, self.xz, self.yz]

    @property
    def volume(self) -> float:
        """Box volume [length^3]."""
        return self.Lx * self.Ly * self.Lz

    @property
    def is_orthorhombic(self) -> bool:
        """True when all tilt factors are zero."""
        return self.xy == 0.0 and self.xz == 0.0 and self.yz == 0.0

    @property
    def perpendicular_widths(self) -> np.ndarray:
        """Distances between opposite faces (3,) [length]."""
        return perpendicular_widths(self.to_matrix())

    def scaled(self, factor: float) -> Box:
        """The box with all lengths multiplied by ``factor`` (tilts unchanged)."""
        f = check_real(factor, "factor", low=0.0, low_open=True)
        return Box(self.Lx * f, self.Ly * f, self.Lz * f, self.xy, self.xz, self.yz)

    def wrap(self, vectors) -> np.ndarray:
        """Minimum image of ``vectors`` (M, 3) or (3,) [length]."""
        v = np.array(vectors, dtype=np.float64)
        one = v.ndim == 1
        v = convert_array(np.atleast_2d(v), "vectors", (None, 3))
        h = self.to_matrix()
        s = v @ np.linalg.inv(h).T
        s -= np.rint(s)
        out = s @ h.T
        return out[0] if one else out

    def wrap_positions(self, positions, images=None):
        """Positions moved into the primary cell and their updated images.

        Args:
            positions: (N, 3) positions [length].
            images: (N, 3) integer images to update (zeros if None).

        Returns:
            (positions, images) as new arrays.
        """
        pos = convert_array(positions, "positions", (None, 3)).copy()
        img = (np.zeros(pos.shape, np.int64) if images is None
               else convert_array(images, "images", (pos.shape[0], 3), dtype=np.int64).copy())
        _kbox.wrap_positions_serial(pos, img, self.to_matrix())
        return pos, img

    def unwrap(self, positions, images) -> np.ndarray:
        """Unwrapped positions r + h @ image (N, 3) [length]."""
        pos = convert_array(positions, "positions", (None, 3))
        img = convert_array(images, "images", (pos.shape[0], 3), dtype=np.int64)
        return pos + img @ self.to_matrix().T

    def make_fractional(self, positions) -> np.ndarray:
        """Fractional coordinates h^-1 r (N, 3) [dimensionless]."""
        pos = convert_array(positions, "positions", (None, 3))
        return pos @ np.linalg.inv(self.to_matrix()).T

    def __repr__(self) -> str:
        return (f"gelgrain.Box(Lx={self.Lx!r}, Ly={self.Ly!r}, Lz={self.Lz!r}, xy={self.xy!r}, "
                f"xz={self.xz!r}, yz={self.yz!r})")
