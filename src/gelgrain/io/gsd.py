"""GSD (HOOMD schema) input and output of :class:`~gelgrain.packing.Packing`.

Standard chunks (read by OVITO, freud, HOOMD): ``configuration/box``, ``particles/position``
(float32), ``particles/diameter``, ``particles/typeid``, ``particles/types``,
``particles/image``, ``configuration/step`` (the packing's ``metadata["step"]``, so a
trajectory's frames show their time step). The exact float64 state goes into the per-particle
log chunks ``log/particles/gelgrain_position`` and ``gelgrain_diameter`` (OVITO shows them as
particle properties; as global ``log/gelgrain/*`` chunks, the names older files use, it made
each an attribute tuple of 3N numbers) so that a round trip is bit-exact, and the
metadata dict is stored as JSON text in the string chunk ``log/gelgrain/metadata`` (gsd >= 3.4
string chunks, the type HOOMD-blue writes its string quantities with, so viewers show text, not
byte codes; files with the older uint8 ``gelgrain/metadata_json`` are still read). Extra
per-particle arrays (cluster ids, flags) go to ``log/particles/<name>``, which OVITO shows as
particle properties. Bonds (the coated network, contacts) go to the standard ``bonds/`` chunks,
which OVITO and HOOMD draw and use as topology.
"""

from __future__ import annotations

import json
from pathlib import Path

import gsd
import gsd.hoomd
import numpy as np

from ..box import Box
from ..packing import Packing
from .atomic import atomic_write


def packing_to_frame(packing: Packing, step: int | None = None, extra: dict | None = None,
                     bonds=None, bond_type: str = "bond") -> gsd.hoomd.Frame:
    """Build a ``gsd.hoomd.Frame`` from a packing.

    Args:
        packing (Packing): the configuration.
        step (int): the frame's step number (default: ``packing.metadata["step"]``, else 0).
        extra (dict): per-particle arrays (N,) or (N, k) written to ``log/particles/<name>``.
        bonds: (M, 2) particle index pairs written as GSD bonds (``bonds/N``, ``bonds/group``,
            ``bonds/types``, ``bonds/typeid``), or None.
        bond_type (str): the name of the bonds' one type.
    """
    if step is None:
        step = packing.metadata.get("step", 0)
    fr = gsd.hoomd.Frame()
    fr.configuration.step = int(step)
    fr.configuration.box = np.array(packing.box.to_list(), dtype=np.float32)
    fr.configuration.dimensions = 3
    fr.particles.N = packing.n
    fr.particles.types = list(packing.types)
    fr.particles.typeid = packing.typeid.astype(np.uint32)
    fr.particles.position = packing.positions.astype(np.float32)
    fr.particles.diameter = packing.diameters.astype(np.float32)
    fr.particles.image = packing.images.astype(np.int32)
    fr.log["particles/gelgrain_position"] = np.ascontiguousarray(packing.positions,
                                                                 dtype=np.float64)
    fr.log["particles/gelgrain_diameter"] = np.ascontiguousarray(packing.diameters,
                                                                 dtype=np.float64)
    fr.log["gelgrain/box"] = np.array(packing.box.to_list(), dtype=np.float64)
    fr.log["gelgrain/metadata"] = json.dumps(packing.metadata, sort_keys=True,
                                             default=_json_default)
    if bonds is not None:
        b = np.asarray(bonds)
        if b.size == 0:
            b = b.reshape(0, 2)
        if b.ndim != 2 or b.shape[1] != 2:
            raise ValueError(f"bonds: shape {b.shape}; expected (M, 2) particle index pairs")
        if b.size and (b.min() < 0 or b.max() >= packing.n):
            raise ValueError(f"bonds: indices in [{b.min()}, {b.max()}]; expected [0, "
                             f"{packing.n - 1}]")
        fr.bonds.N = len(b)
        fr.bonds.types = [str(bond_type)]
        fr.bonds.typeid = np.zeros(len(b), np.uint32)
        fr.bonds.group = b.astype(np.uint32)
    for name, arr in (extra or {}).items():
        a = np.ascontiguousarray(arr)
        if a.shape[0] != packing.n:
            raise ValueError(f"extra[{name!r}]: length {a.shape[0]}; expected N = {packing.n}")
        if a.dtype == bool:
            a = a.astype(np.uint8)
        fr.log[f"particles/{name}"] = a
    return fr


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"metadata value {o!r} of type {type(o).__name__} is not JSON-serialisable")


def write_packing(path, packing: Packing, mode: str = "w", extra: dict | None = None,
                  bonds=None, bond_type: str = "bond") -> None:
    """Write ``packing`` as one GSD frame.

    Args:
        path: output file.
        packing (Packing): configuration.
        mode (str): ``"w"`` writes a new file atomically (temporary file then rename);
            ``"a"`` appends a frame to an existing trajectory (a missing file is written as
            with ``"w"``).
        extra (dict): per-particle arrays for ``log/particles/<name>``.
        bonds: (M, 2) index pairs for the GSD ``bonds/`` chunks (see :func:`packing_to_frame`).
        bond_type (str): their type name.
    """
    frame = packing_to_frame(packing, extra=extra, bonds=bonds, bond_type=bond_type)
    if mode == "a" and not Path(path).exists():
        mode = "w"  # through the atomic writer: the file gets the umask's mode
    if mode == "w":
        with atomic_write(path) as tmp:
            with gsd.hoomd.open(tmp, mode="w") as f:
                f.append(frame)
    elif mode == "a":
        with gsd.hoomd.open(path, mode="a") as f:
            f.append(frame)
    else:
        raise ValueError(f"mode: got {mode!r}; expected 'w' or 'a'")


def frame_to_packing(frame) -> Packing:
    """Convert a ``gsd.hoomd.Frame`` to a packing, using exact float64 chunks when present."""
    log = getattr(frame, "log", {}) or {}
    exact = "particles/gelgrain_" if "particles/gelgrain_position" in log else "gelgrain/"
    if exact + "position" in log:  # (gelgrain/...: files written before)
        pos = np.asarray(log[exact + "position"], dtype=np.float64).reshape(-1, 3)
        diam = np.asarray(log[exact + "diameter"], dtype=np.float64)
        box = Box(*np.asarray(log["gelgrain/box"], dtype=np.float64).tolist())
    else:
        pos = np.asarray(frame.particles.position, dtype=np.float64)
        d = frame.particles.diameter
        diam = np.ones(len(pos)) if d is None else np.asarray(d, dtype=np.float64)
        box = Box(*np.asarray(frame.configuration.box, dtype=np.float64).tolist())
    meta = {}
    if "gelgrain/metadata" in log:
        text = log["gelgrain/metadata"]
        text = text if isinstance(text, str) else str(np.asarray(text).ravel()[0])
        meta = json.loads(text)
    elif "gelgrain/metadata_json" in log:  # files written before string chunks
        meta = json.loads(bytes(np.asarray(log["gelgrain/metadata_json"], dtype=np.uint8)).decode())
    types = tuple(frame.particles.types) if frame.particles.types else ("A",)
    typeid = frame.particles.typeid
    typeid = np.zeros(len(pos), np.int64) if typeid is None else np.asarray(typeid, np.int64)
    img = frame.particles.image
    img = None if img is None else np.asarray(img, np.int64)
    return Packing(box, pos, diam, typeid, types, img, meta)


def read_packing(path, frame: int = -1) -> Packing:
    """Read one frame of a GSD file as a :class:`Packing`.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: the file is not a readable GSD file, or ``frame`` is out of range.
    """
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"packing file {str(path)!r} is a folder; expected a GSD file")
    if not path.is_file():
        raise FileNotFoundError(f"packing file {str(path)!r} does not exist")
    try:
        with gsd.hoomd.open(path, mode="r") as f:
            n = len(f)
            if n == 0:
                raise ValueError(f"{path}: GSD file has no frames")
            if not -n <= frame < n:
                raise ValueError(f"frame: got {frame}; {path} has {n} frame(s)")
            fr = f[frame]
    except (RuntimeError, OSError) as exc:
        raise ValueError(f"{path}: not a readable GSD file ({exc})") from exc
    box = np.asarray(fr.configuration.box, dtype=np.float64)
    if fr.configuration.dimensions == 2 or box[2] == 0:
        raise ValueError(f"{path}: 2D boxes are not supported (configuration/dimensions = "
                         f"{fr.configuration.dimensions}, Lz = {box[2]:g}); expected a 3D "
                         "periodic box")
    try:
        return frame_to_packing(fr)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: frame {frame} is not a valid packing ({exc})") from exc


def write_trajectory(path, frames) -> Path:
    """All ``frames`` (Packings) into one GSD file, written to a temporary name then renamed."""
    path = Path(path)
    with atomic_write(path) as tmp:
        write_packing(tmp, frames[0], mode="w")
        for f in frames[1:]:
            write_packing(tmp, f, mode="a")
    return path
