"""Checkpoints of long single simulations: a Packing plus a state dict in one GSD frame.

A long run (a big packing, a slow mechanical test) saves its configuration and loop state every
``every`` steps; after a crash it restarts from the last checkpoint instead of from zero. The
file is replaced atomically, so it always holds one complete checkpoint.

What goes into the GSD frame: the packing (exact float64 positions, diameters, box, types,
images, metadata; see :mod:`gelgrain.io.gsd`), the step number in ``configuration/step``, the
JSON part of the state in ``gelgrain/checkpoint_json`` and each numpy array of the state
(1-D or 2-D, e.g. FIRE velocities) bit-exact in ``gelgrain/checkpoint/<name>``.

Example::

    ckpt = Checkpoint("run.ckpt.gsd", every=5000)
    start = ckpt.load()
    if start is None:
        packing, state, step = initial_packing, {"dt": 0.1, "v": np.zeros((n, 3))}, 0
    else:
        packing, state, step = start.packing, start.state, start.step
    while step < n_steps:
        packing, state = advance(packing, state)    # one step (or one block of steps)
        step += 1
        ckpt.maybe_save(step, packing, state)
    ckpt.save(step, packing, state)

A ``numpy.random.Generator`` continues exactly when its ``rng.bit_generator.state`` (a JSON
dict) is in the state and is restored with ``rng.bit_generator.state = state["rng"]``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import gsd.hoomd
import numpy as np

from .._validate import check_int
from .._version import __version__
from ..packing import Packing, from_system
from .atomic import atomic_write
from .gsd import frame_to_packing, packing_to_frame

_STATE = "gelgrain/checkpoint_json"
_ARR = "gelgrain/checkpoint/"


@dataclass
class Restart:
    """A loaded checkpoint: the step it was taken at, the packing and the state dict."""

    step: int
    packing: Packing
    state: dict


def _split_state(state: dict) -> tuple[dict, dict]:
    plain, arrays = {}, {}
    for key, value in state.items():
        key = str(key)
        if "/" in key:
            raise ValueError(f"state: key {key!r} contains '/'; expected a plain name")
        if isinstance(value, np.ndarray):
            if value.ndim not in (1, 2):
                raise ValueError(f"state[{key!r}]: array with ndim {value.ndim}; expected 1-D "
                                 "or 2-D (reshape it)")
            arrays[key] = np.ascontiguousarray(value)
        else:
            plain[key] = value
    try:
        json.dumps(plain, allow_nan=True)
    except TypeError as exc:
        raise TypeError(f"state: {exc}; expected JSON data or numpy arrays") from None
    return plain, arrays


class Checkpoint:
    """Atomic GSD checkpoints every ``every`` steps, and restart from the last one.

    Args:
        path: the checkpoint file (``.gsd``).
        every (int): steps between checkpoints, >= 1.
    """

    def __init__(self, path, every: int = 1000):
        self.path = Path(path)
        self.every = check_int(every, "every", low=1)
        self.last_step: int | None = None

    def save(self, step: int, packing, state: dict | None = None) -> Path:
        """Write a checkpoint of ``packing`` and ``state`` at ``step`` (atomic replace)."""
        step = check_int(step, "step", low=0)
        p = from_system(packing)
        plain, arrays = _split_state(dict(state or {}))
        frame = packing_to_frame(p, step=step)
        doc = {"step": step, "state": plain, "arrays": sorted(arrays),
               "gelgrain_version": __version__}
        text = json.dumps(doc, sort_keys=True, allow_nan=True).encode()
        frame.log[_STATE] = np.frombuffer(text, dtype=np.uint8).copy()
        for name, arr in arrays.items():
            frame.log[_ARR + name] = arr
        with atomic_write(self.path) as tmp:
            with gsd.hoomd.open(tmp, mode="w") as f:
                f.append(frame)
        self.last_step = step
        return self.path

    def maybe_save(self, step: int, packing, state: dict | None = None) -> bool:
        """Save when ``step`` is a positive multiple of ``every``; True if it saved."""
        if step > 0 and step % self.every == 0 and step != self.last_step:
            self.save(step, packing, state)
            return True
        return False

    def load(self) -> Restart | None:
        """The last checkpoint, or None when there is none yet.

        Raises:
            ValueError: the file exists but is not a gelgrain checkpoint.
        """
        if not self.path.exists():
            return None
        try:
            with gsd.hoomd.open(self.path, mode="r") as f:
                fr = f[-1]
        except (RuntimeError, OSError, IndexError) as exc:
            raise ValueError(f"{self.path}: not a readable checkpoint ({exc})") from exc
        log = fr.log or {}
        if _STATE not in log:
            raise ValueError(f"{self.path}: GSD file without checkpoint state")
        doc = json.loads(bytes(np.asarray(log[_STATE], dtype=np.uint8)).decode())
        state = dict(doc["state"])
        for name in doc["arrays"]:
            state[name] = np.array(log[_ARR + name])
        self.last_step = int(doc["step"])
        return Restart(int(doc["step"]), frame_to_packing(fr), state)

    def clear(self) -> None:
        """Remove the checkpoint file (e.g. once the run's final result is written)."""
        if self.path.exists():
            self.path.unlink()
        self.last_step = None
