"""Free-standing samples carved from a bulk random close packing.

The experiments' containers (Fujio et al.): a cylinder of diameter 74.0 mm and height 42.0 mm
(aspect ratio D/H = 1.76) or a rectangular block 67.8 x 67.8 x 42.5 mm. Here the size is set by
the number of grains: the dimensions in grain diameters follow from the target count and the
bulk number density, at the experimental aspect ratio.

A bulk periodic packing (default: :func:`gelgrain.protocols.paper_protocol`) is tiled by its
periodic images where the sample is larger than the box (the tiling of a periodic packing is a
valid packing), every grain whose centre lies inside the shape is kept, and the sample is put on
the floor (lowest grain bottom at z = 0) in a large periodic box with room around it (nothing
interacts across the box). Grains are then coated at number fraction alpha
(:func:`gelgrain.mixture.coat`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._kernels.cells import spatial_order
from .._validate import check_int, check_real
from ..box import Box
from ..packing import Packing

__all__ = ["BLOCK_MM", "CYLINDER_ASPECT", "CYLINDER_MM", "SHAPES", "Sample", "carve",
           "central_height", "make_sample", "sample_dimensions"]

CYLINDER_MM = (74.0, 42.0)  # diameter, height
BLOCK_MM = (67.8, 67.8, 42.5)  # x, y, height
CYLINDER_ASPECT = CYLINDER_MM[0] / CYLINDER_MM[1]
SHAPES = ("cylinder", "block")
MIN_GRAINS = 100


@dataclass
class Sample:
    """A free-standing sample on the floor z = 0.

    Attributes:
        packing (Packing): grains in a large periodic box, floor at z = 0.
        shape (str): ``"cylinder"``, ``"block"`` or ``"custom"``.
        height (float): nominal height H0 [length] (top of the highest grain).
        area (float): nominal cross-section A0 [length^2].
        width (tuple): (diameter,) of a cylinder or (Lx, Ly) of a block [length].
        info (dict): how it was made.
    """

    packing: Packing
    shape: str
    height: float
    area: float
    width: tuple
    info: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return self.packing.n


def sample_dimensions(n: int, shape: str = "cylinder", number_density: float = 1.09) -> tuple:
    """Dimensions [length] of a sample of about ``n`` grains at the experiments' aspect ratio.

    Args:
        n (int): target number of grains, >= 100.
        shape (str): ``"cylinder"`` -> (D, H); ``"block"`` -> (Lx, Ly, H).
        number_density (float): grains per unit volume of the bulk packing [1/length^3].
    """
    n = check_int(n, "n", low=MIN_GRAINS)
    _check_shape(shape)
    vol = n / check_real(number_density, "number_density", low=0.0, low_open=True)
    if shape == "cylinder":
        a = CYLINDER_ASPECT
        h = (4.0 * vol / (math.pi * a * a)) ** (1.0 / 3.0)
        return (a * h, h)
    bx, by, bz = BLOCK_MM
    h = (vol * bz * bz / (bx * by)) ** (1.0 / 3.0)
    return (bx / bz * h, by / bz * h, h)


def _check_shape(shape):
    if shape not in SHAPES:
        raise ValueError(f"shape: got {shape!r}; expected one of {SHAPES}")


def carve(bulk: Packing, shape: str, dims: tuple, room: float = 1.5, top_room: float = 1.4,
          margin: float = 4.0) -> Sample:
    """Cut a sample of dimensions ``dims`` out of the periodic ``bulk`` (tiled as needed).

    Args:
        bulk (Packing): periodic bulk packing (orthorhombic box).
        shape (str): ``"cylinder"`` (dims = (D, H)) or ``"block"`` (dims = (Lx, Ly, H)).
        dims (tuple): dimensions for the grain centres [length].
        room (float): lateral box size / sample width [dimensionless], >= 1 (the slump test
            needs room to spread).
        top_room (float): box height above the floor / sample height [dimensionless], >= 1.
        margin (float): extra box length on every side [length].

    Returns:
        Sample (types of ``bulk`` kept; coat it with :func:`gelgrain.mixture.coat`).
    """
    _check_shape(shape)
    room = check_real(room, "room", low=1.0)
    top_room = check_real(top_room, "top_room", low=1.0)
    if not bulk.box.is_orthorhombic:
        raise ValueError("bulk: triclinic box; expected an orthorhombic bulk packing")
    L = np.array([bulk.box.Lx, bulk.box.Ly, bulk.box.Lz])
    if shape == "cylinder":
        D, H = dims
        ext = np.array([D, D, H])
    else:
        lx, ly, H = dims
        ext = np.array([lx, ly, H])
    reps = np.ceil(ext / L).astype(int)
    base = bulk.positions
    tiles = [base + L * np.array([ix, iy, iz]) for ix in range(reps[0])
             for iy in range(reps[1]) for iz in range(reps[2])]
    pos = np.concatenate(tiles) - 0.5 * L * (reps - 1)  # centred on the origin
    ntile = len(tiles)
    diam = np.tile(bulk.diameters, ntile)
    tid = np.tile(bulk.typeid, ntile)
    if shape == "cylinder":
        keep = (pos[:, 0] ** 2 + pos[:, 1] ** 2 < (0.5 * D) ** 2) & (np.abs(pos[:, 2]) < 0.5 * H)
        area = math.pi * 0.25 * D * D
        width = (float(D),)
    else:
        keep = np.all(np.abs(pos) < 0.5 * ext, axis=1)
        area = float(lx * ly)
        width = (float(lx), float(ly))
    pos, diam, tid = pos[keep], diam[keep], tid[keep]
    if pos.shape[0] < MIN_GRAINS:
        raise ValueError(f"dims: {pos.shape[0]} grains inside the {shape}; expected at least "
                         f"{MIN_GRAINS}: use a larger sample")
    pos[:, 2] -= np.min(pos[:, 2] - 0.5 * diam)
    height = float(np.max(pos[:, 2] + 0.5 * diam))
    lat = room * float(max(ext[0], ext[1])) + 2 * margin
    lz = 2.0 * (top_room * height + margin)
    box = Box(lat, lat, lz)
    order = spatial_order(np.ascontiguousarray(pos), box.to_matrix(), 1.5)
    pos, diam, tid = pos[order], diam[order], tid[order]
    md = {"sample": {"shape": shape, "dims": [float(x) for x in dims], "n": int(pos.shape[0]),
                     "tiles": [int(r) for r in reps], "bulk_n": bulk.n,
                     "bulk_protocol": bulk.metadata.get("protocol"),
                     "bulk_seed": bulk.metadata.get("seed")}}
    pk = Packing(box, pos, diam, tid, bulk.types, metadata=md)
    return Sample(pk, shape, height, area, width, info=md["sample"])


def make_sample(n: int = 2000, shape: str = "cylinder", alpha: float = 0.5, *, seed: int = 0,
                mixture_seed=None, bulk: Packing | None = None, room: float = 1.5,
                progress=None) -> Sample:
    """A coated free-standing sample of about ``n`` grains carved from a paper-protocol bulk.

    Args:
        n (int): target number of grains, >= 100.
        shape (str): ``"cylinder"`` or ``"block"``.
        alpha (float): coated number fraction [dimensionless], in [0, 1].
        seed (int): seed of the bulk packing.
        mixture_seed: seed of the replacement draw (default ``seed``).
        bulk (Packing or None): bulk packing to carve from (default: ``paper_protocol`` with
            1.3 n grains; its periodic images tile the region where the sample is wider).
        room (float): lateral box size / sample width (see :func:`carve`).
        progress: passed to ``paper_protocol``.
    """
    from ..mixture import check_alpha, coat

    n = check_int(n, "n", low=MIN_GRAINS)
    _check_shape(shape)
    alpha = check_alpha(alpha)
    if bulk is None:
        from ..protocols import paper_protocol

        bulk = paper_protocol(math.ceil(1.3 * n), seed=seed, progress=progress)
    rho = bulk.n / bulk.box.volume
    dims = sample_dimensions(n, shape, rho)
    s = carve(bulk, shape, dims, room=room)
    s.packing = coat(s.packing, alpha, seed=seed if mixture_seed is None else mixture_seed)
    s.packing.metadata.update({"sample": s.info})
    s.info["alpha"] = alpha
    return s


def central_height(pos, diam, sample: Sample) -> float:
    """Height of the central column of the sample [length] (the 95th percentile of the
    grain tops in the central column; see :mod:`gelgrain.mechanics.slump`)."""
    x, y = pos[:, 0], pos[:, 1]
    if sample.shape == "block":
        lx, ly = sample.width[:2]
        sel = (np.abs(x) < 0.25 * lx) & (np.abs(y) < 0.25 * ly)
    else:
        r0 = 0.5 * sample.width[0]
        sel = x * x + y * y < (0.5 * r0) ** 2
    if np.count_nonzero(sel) < 5:
        sel = np.ones(pos.shape[0], bool)
    return float(np.quantile(pos[sel, 2] + 0.5 * diam[sel], 0.95))
