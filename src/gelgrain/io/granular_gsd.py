"""GSD files of a frictional granular state: a configuration viewers read, and a checkpoint a run
continues from bit for bit.

One frame per state. Standard chunks (OVITO, freud, HOOMD): ``configuration/box``,
``configuration/step``, ``particles/position``, ``velocity``, ``diameter``, ``mass``,
``typeid``, ``types``, ``image`` (float32 where the schema says so). Exact float64 copies and
the engine's state go into log chunks ``gelgrain/granular/<name>`` (see
:meth:`gelgrain.granular.GranularState.checkpoint_data`: positions, velocities, angular
velocities, forces, torques, the list with each contact's tangential and rolling history, the
wall history, the bond bits, the step), with their JSON part and the caller's ``metadata``
(parameters, seed) and the gelgrain version in ``gelgrain/granular_json``. For readers, the
touching pairs are also listed by their grains: ``gelgrain/granular/contacts_ij`` (K, 2) (i <
j) and their tangential history ``contacts_shear`` (K, 3), and ``bonds_ij`` (B, 2).

Example::

    write_granular_state("ckpt.gsd", state, metadata={"seed": 1})
    state = read_granular_state("ckpt.gsd")       # run(state, ...) continues bit for bit
"""

from __future__ import annotations

import json
from pathlib import Path

import gsd.hoomd
import numpy as np

from .._version import __version__
from .atomic import atomic_write

_JSON = "gelgrain/granular_json"
_ARR = "gelgrain/granular/"


def _frame(state, metadata):
    from .gsd import _json_default

    plain, arrays = state.checkpoint_data()
    fr = gsd.hoomd.Frame()
    fr.configuration.step = int(state.step)
    fr.configuration.box = np.array(state.box.to_list(), dtype=np.float32)
    fr.configuration.dimensions = 3
    fr.particles.N = state.n
    fr.particles.types = list(state.types)
    fr.particles.typeid = state.typeid.astype(np.uint32)
    fr.particles.position = state.positions.astype(np.float32)
    fr.particles.velocity = state.velocities.astype(np.float32)
    fr.particles.diameter = state.diameters.astype(np.float32)
    fr.particles.mass = state.masses.astype(np.float32)
    fr.particles.image = state.images.astype(np.int32)
    pairs, shear = state.contacts()
    arrays = {**arrays, "contacts_ij": pairs, "contacts_shear": shear,
              "bonds_ij": state.bonds()}
    shapes = {}
    for name, arr in arrays.items():
        arr = np.ascontiguousarray(arr)
        shapes[name] = [list(arr.shape), arr.dtype.str]
        if arr.size:  # GSD holds no empty chunk: its shape is in the JSON part
            fr.log[_ARR + name] = arr if arr.ndim in (1, 2) else arr.reshape(arr.shape[0], -1)
    doc = {"state": plain, "arrays": shapes, "metadata": dict(metadata or {}),
           "gelgrain_version": __version__}
    text = json.dumps(doc, sort_keys=True, default=_json_default).encode()
    fr.log[_JSON] = np.frombuffer(text, dtype=np.uint8).copy()
    return fr


def write_granular_state(path, state, metadata: dict | None = None) -> Path:
    """Write ``state`` (a :class:`gelgrain.granular.GranularState`) as one GSD frame,
    atomically (a temporary file, then a rename); ``metadata``: JSON data recorded with it
    (parameters, seed)."""
    path = Path(path)
    frame = _frame(state, metadata)
    with atomic_write(path) as tmp:
        with gsd.hoomd.open(tmp, mode="w") as f:
            f.append(frame)
    return path


def read_granular_state(path, frame: int = -1, with_metadata: bool = False):
    """The granular state of frame ``frame`` of ``path`` (and its metadata dict when
    ``with_metadata``).

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: not a readable GSD file, the frame is out of range, or it holds no
            granular state.
    """
    from ..granular import GranularState

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"granular state file {str(path)!r} does not exist")
    try:
        with gsd.hoomd.open(path, mode="r") as f:
            n = len(f)
            if not -n <= frame < n:
                raise ValueError(f"frame: got {frame}; {path} has {n} frame(s)")
            fr = f[frame]
    except (RuntimeError, OSError) as exc:
        raise ValueError(f"{path}: not a readable GSD file ({exc})") from exc
    log = fr.log or {}
    if _JSON not in log:
        raise ValueError(f"{path}: frame {frame} holds no granular state ({_JSON} missing); "
                         "expected a file of gelgrain.io.granular_gsd")
    doc = json.loads(bytes(np.asarray(log[_JSON], dtype=np.uint8)).decode())
    arrays = {}
    for name, (shape, dtype) in doc["arrays"].items():
        if _ARR + name in log:
            arrays[name] = np.asarray(log[_ARR + name], dtype=np.dtype(dtype)).reshape(shape)
        else:
            arrays[name] = np.empty(shape, np.dtype(dtype))
    state = GranularState.from_checkpoint_data(doc["state"], arrays)
    return (state, doc["metadata"]) if with_metadata else state


__all__ = ["read_granular_state", "write_granular_state"]
