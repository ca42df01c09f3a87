"""Overdamped dynamics at T = 0: gamma dx/dt = F(x) + F_ext, explicit Euler.

Reduced units: drag gamma = 1 by default, so time is gamma / k. The steps run in the
minimiser's loop: the same force code, passes and two-level neighbour list
(:func:`gelgrain.minimize.fire`).
"""

from __future__ import annotations

import numpy as np

from ._config import force_chunks, get_num_threads, team_threads, wave_mode
from ._kernels import dynamics as _kdyn
from ._validate import check_int, check_real, convert_array
from .errors import raise_for_status
from .minimize import INNER_SKIN
from .packing import Packing, from_system
from .potentials import Harmonic


def overdamped(system, potential: Harmonic | None = None, *, dt: float = 0.05, n_steps: int = 1000,
               gamma: float = 1.0, external_force=None, skin: float = 0.3,
               inner_skin: float = INNER_SKIN) -> tuple[Packing, float]:
    """Run ``n_steps`` overdamped Euler steps.

    Args:
        system: starting configuration (not modified).
        potential (Harmonic): interaction.
        dt (float): time step [time = gamma/k]; stable for dt < 2 gamma / (z k) roughly.
        n_steps (int): number of steps.
        gamma (float): drag coefficient [force * time / length].
        external_force: (N, 3) or (3,) constant force on every particle [energy/length], e.g.
            gravity.
        skin (float): Verlet skin [length].
        inner_skin (float): skin of the shorter list the force loop runs over [length], as in
            :func:`gelgrain.minimize.fire` (0 or >= ``skin``: one list). Both lists are exact:
            the trajectory does not depend on it beyond rounding.

    Returns:
        (packing, energy): the new packing and its final potential energy [energy].
    """
    p = from_system(system).copy()
    potential = potential or Harmonic()
    dt = check_real(dt, "dt", low=0.0, low_open=True)
    gamma = check_real(gamma, "gamma", low=0.0, low_open=True)
    n_steps = check_int(n_steps, "n_steps", low=0)
    skin = check_real(skin, "skin", low=0.0)
    inner_skin = check_real(inner_skin, "inner_skin", low=0.0)
    if external_force is None:
        ext = np.zeros((p.n, 3))
    else:
        ext = np.asarray(external_force, dtype=np.float64)
        if ext.shape == (3,):
            ext = np.broadcast_to(ext, (p.n, 3))
        ext = convert_array(ext, "external_force", (p.n, 3))
    kmat, kamat, rcmat = potential.matrices(p.types)
    e, _rebuilds, _filters, status, _escaped = _kdyn.overdamped_run(
        p.positions, p.images, p.diameters, p.typeid, kmat, kamat, rcmat, potential.shift_well,
        p.box.to_matrix(), potential.cutoff_factor(p), skin, inner_skin, dt, gamma, n_steps,
        np.ascontiguousarray(ext), force_chunks(p.n), get_num_threads() == 1,
        team_threads(), wave_mode(p.n))
    raise_for_status(status, "overdamped")
    return p, float(e)
