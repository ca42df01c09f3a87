"""What a deformed sample does once the loading stops: the plates are held still and the
grains' creep speed is measured.

The tests of :mod:`gelgrain.mechanics` end when the loading does (they have no hold phase), so
the hold continues from the test's last snapshot with the same model
(:class:`gelgrain.mechanics.simulation.Simulation`, plate speed and shear rate 0). A snapshot
holds positions only: exact for the overdamped engine with permanent bonds (its state is the
positions), an approximation for an engine with velocities or contact histories (they restart
at 0), which a hold option of the tests themselves would remove.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["hold"]


def hold(packing, params, *, duration: float, plate_z=None, shear=None, mobile=None,
         n_records: int = 10) -> dict:
    """Hold the plates still for ``duration`` and record how fast the grains still move.

    Args:
        packing (Packing): the sample at the end of the loading.
        params (MechanicsParams): its model.
        duration (float): hold time [time], >= 0 (0: no hold, NaN results).
        plate_z (float or None): height of the held compression plate [length].
        shear (tuple or None): ``(x_left, x_right, strain)`` of the held shear plates.
        mobile ((N,) bool): grains that move by the forces (the gripped ones stay put).
        n_records (int): records over the hold.

    Returns:
        dict: ``hold_time``, ``creep_speed`` (root mean square speed of the mobile grains over
        the second half of the hold [length/time]), ``creep_speed_first`` (over the first
        record), ``hold_displacement`` (rms displacement over the whole hold [length]) and
        ``hold_plate_force`` (the plate force at the start and at the end [force]),
        ``hold_note`` (why there is no hold, when there is none: ``hold_time`` 0, or an
        engine without the driver this needs).
    """
    nan = {"hold_time": float(duration), "creep_speed": math.nan,
           "creep_speed_first": math.nan, "hold_displacement": math.nan,
           "hold_plate_force": [math.nan, math.nan], "hold_note": ""}
    if not duration > 0:
        return {**nan, "hold_note": "no hold (hold_time = 0)"}
    try:
        return _hold(packing, params, duration, plate_z, shear, mobile, n_records)
    except (ImportError, AttributeError, TypeError) as exc:
        # the engine behind the tests offers no driver to continue a run with still plates
        return {**nan, "hold_note": f"no hold: the mechanics engine has no Simulation driver "
                                    f"with still plates ({type(exc).__name__}: {exc})"}


def _hold(packing, params, duration, plate_z, shear, mobile, n_records) -> dict:
    from ...mechanics.simulation import Simulation

    sim = Simulation(packing, params, mobile=mobile)
    dt = sim.params.dt
    steps = max(round(duration / dt), n_records)
    per = max(steps // n_records, 1)
    mob = sim.mobile
    x_start = sim.positions()[mob]
    x_prev = x_start
    speeds, forces = [], []
    kw = {}
    if plate_z is not None:
        kw.update(plate_z=float(plate_z), plate_v=0.0)
    if shear is not None:
        xl, xr, g = shear
        kw["shear"] = (float(xl), float(xr), float(g), 0.0)
    for _ in range(n_records):
        rec = sim.run(per, rec_every=per, **kw)
        x = sim.positions()[mob]
        speeds.append(float(np.sqrt(np.mean(np.sum((x - x_prev) ** 2, axis=1)))) / (per * dt))
        forces.append(float(rec[-1, 2]) if len(rec) else math.nan)
        x_prev = x
    half = speeds[len(speeds) // 2:]
    disp = float(np.sqrt(np.mean(np.sum((x_prev - x_start) ** 2, axis=1))))
    return {"hold_time": per * n_records * dt, "creep_speed": float(np.mean(half)),
            "creep_speed_first": speeds[0], "hold_displacement": disp,
            "hold_plate_force": [forces[0], forces[-1]], "hold_note": ""}
