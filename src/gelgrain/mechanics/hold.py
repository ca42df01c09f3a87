"""What a deformed sample does once the loading stops: the plates are held still and the
grains' creep is measured (the paper's slabs stand for at least an hour after deforming).

:func:`hold` continues a test's :class:`~gelgrain.mechanics.simulation.Simulation` where the
loading ended (velocities, contact and bond histories carried over) with every wall stopped.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .._validate import check_int, check_real
from .simulation import Simulation

__all__ = ["hold"]


def hold(sim: Simulation, duration: float, n_records: int = 10, force=None) -> dict:
    """Stop the walls of ``sim`` and run it for ``duration``, recording how fast the grains
    still move.

    Args:
        sim (Simulation): the test's simulation at the end of its loading (advanced in place).
        duration (float): hold time [time], >= 0 (0: no hold, NaN results).
        n_records (int): records over the hold, >= 2.
        force: optional callable(sim, wall_forces) -> the plate force [force] to record (the
            per-grain wall forces of :meth:`Simulation.run` with ``record=True``).

    Returns:
        dict: ``hold_time`` [time]; ``hold_creep_speed``: the grains' root mean square
        displacement over the second half of the hold, over its duration [length/time] (a
        grain rattling in its cage does not add up); ``hold_creep_speed_first``: the same over
        the first record; ``hold_displacement``: rms displacement over the whole hold
        [length]; ``hold_plate_force``: the plate force at the first and the last record
        [force].
    """
    duration = check_real(duration, "hold_time", low=0.0)
    n_records = check_int(n_records, "n_records", low=2)
    nan = {"hold_time": duration, "hold_creep_speed": math.nan,
           "hold_creep_speed_first": math.nan,
           "hold_displacement": math.nan, "hold_plate_force": [math.nan, math.nan]}
    if duration == 0.0:
        return nan
    sim.walls = tuple(replace(w, velocity=(0.0, 0.0, 0.0), angular_velocity=(0.0, 0.0, 0.0))
                      for w in sim.walls)
    per = max(round(duration / (sim.dt * n_records)), 1)
    x_start = sim.positions()
    x_prev, x_mid = x_start, x_start
    first, forces = math.nan, []
    half = n_records // 2
    for k in range(n_records):
        wf = sim.run(per, record=force is not None)
        x = sim.positions()
        if k == 0:
            first = _rms(x - x_prev) / (per * sim.dt)
        if k == half - 1:
            x_mid = x
        forces.append(float(force(sim, wf)) if force is not None else math.nan)
        x_prev = x
    # the net drift over the second half (a grain rattling in its cage does not count)
    return {"hold_time": per * n_records * sim.dt,
            "hold_creep_speed": _rms(x_prev - x_mid) / ((n_records - half) * per * sim.dt),
            "hold_creep_speed_first": first, "hold_displacement": _rms(x_prev - x_start),
            "hold_plate_force": [forces[0], forces[-1]]}


def _rms(dx) -> float:
    return float(np.sqrt(np.mean(np.sum(dx * dx, axis=1))))
