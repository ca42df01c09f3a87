"""Self-weight (slump) test, the paper's figure 1: release a sample under gravity, watch it.

Height measures (the sample stands on z = 0):

* ``height`` (the one the verdict uses): the 95th percentile of the grain tops z_i + d_i/2 among
  the grains in the central column (distance from the axis below half the initial radius, or
  below a quarter of the initial widths for a block), i.e. the height of the sample's middle that
  a photograph shows; loose grains rolling off the edges do not change it;
* ``com_height``: twice the mean grain height (the height of a uniform slab with the same centre
  of mass).

The sample is relaxed with attraction on and no gravity (with the preparation drag), then
released: gravity on, the bond lifetime on from then, the contacts' damping (and the drag
``params.gamma``, 0 by default) alone dissipating.

Verdict from the final ratio H/H0: ``"keeps shape"`` (>= ``keep``, default 0.9), ``"partial"``
(above ``collapse``) or ``"collapsed"``. Frictional grains do not spread flat: an uncoated
sample collapses into a heap at its angle of repose, so by default ``collapse`` is
:func:`heap_ratio`, the height ratio the sample has as a cone of its own volume with flanks at
``REPOSE_ANGLE`` (25 degrees, the top of the paper's 20-25 degrees for its uncoated sand): a
sample no taller than that heap has collapsed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._validate import check_int, check_real
from .samples import MIN_GRAINS, Sample, central_height
from .simulation import (
    MechanicsParams,
    Simulation,
    frames_from_state,
    frames_to_state,
    gravity_acceleration,
    open_checkpoint,
)

__all__ = ["REPOSE_ANGLE", "SlumpResult", "central_height", "foot_radius", "gravity_time",
           "heap_ratio", "slump", "verdict"]

#: angle of repose [degrees] of the collapse level (the paper's 20-25 for its uncoated sand)
REPOSE_ANGLE = 25.0


def verdict(ratio: float, keep: float = 0.9, collapse: float = 0.5) -> str:
    """``"keeps shape"``, ``"partial"`` or ``"collapsed"`` for a height ratio H/H0."""
    if ratio >= keep:
        return "keeps shape"
    return "partial" if ratio > collapse else "collapsed"


def heap_ratio(sample: Sample, angle_deg: float = REPOSE_ANGLE) -> float:
    """Height over H0 of a cone of the sample's volume (A0 H0) whose flanks stand at
    ``angle_deg``: (3 A0 tan^2(theta) / (pi H0^2))^(1/3), at most 1 (a sample already flatter
    than its heap) [dimensionless]."""
    angle_deg = check_real(angle_deg, "repose_angle", low=0.0, high=90.0, low_open=True,
                           high_open=True)
    t = math.tan(math.radians(angle_deg))
    return min(1.0, (3.0 * sample.area * t * t / (math.pi * sample.height ** 2)) ** (1 / 3))


def gravity_time(params: MechanicsParams, mean_mass: float = math.pi / 6.0) -> float:
    """Time for a grain to fall one diameter from rest, sqrt(2 <d> / g) [time] (g of a grain
    of mass ``mean_mass``: the sample's mean; default a grain of diameter 1 and density 1)."""
    g = gravity_acceleration(params.gravity, params.k_att, params.rc, mean_mass)
    if g <= 0:
        raise ValueError(f"gravity: G = {params.gravity}; expected G > 0 for a slump test")
    return math.sqrt(2.0 / g)


@dataclass
class SlumpResult:
    """Result of :func:`slump`.

    Attributes:
        time ((T,) float): times [time] of the records (0 = release).
        height, com_height ((T,) float): central and centre-of-mass heights [length].
        H0 (float): central height at release [length].
        ratio (float): final height / H0 [dimensionless].
        verdict (str): keeps shape / partial / collapsed.
        collapse_level (float): the ratio at or below which the sample collapsed.
        bonds ((T,) int): active coated bonds.
        frames (list of Packing): snapshots (release first, final last).
        params (dict): the parameters (``dt``, ``t_gravity``, the unit of time).
        spread ((T,) float): outer radius of the grains in the lowest diameter (the foot of
            the sample or heap) [length].
    """

    time: np.ndarray
    height: np.ndarray
    com_height: np.ndarray
    H0: float
    ratio: float
    verdict: str
    bonds: np.ndarray
    frames: list = field(default_factory=list)
    params: dict = field(default_factory=dict)
    spread: np.ndarray = field(default_factory=lambda: np.zeros(0))
    collapse_level: float = 0.5

    @property
    def com_ratio(self) -> float:
        return float(self.com_height[-1] / self.com_height[0])


def slump(sample: Sample, params: MechanicsParams | None = None, *, duration: float = 15.0,
          n_records: int = 40, n_frames: int = 10, relax_steps: int = 5000,
          relax_ftol: float = 1e-5, keep: float = 0.9, collapse: float | None = None,
          progress=None, checkpoint=None, checkpoint_every: int = 10000) -> SlumpResult:
    """Relax a sample with attraction on (no gravity), then release it under gravity.

    Args:
        sample (Sample): the free-standing sample (>= 100 grains).
        params (MechanicsParams): model; ``gravity`` must be > 0. A bond lifetime
            ``params.tau`` acts from the release (the relaxation keeps bonds permanent).
        duration (float): length of the run in free-fall times over one diameter
            (:func:`gravity_time`) [dimensionless], > 0.
        n_records (int): height records.
        n_frames (int): snapshots kept in ``frames``.
        relax_steps (int): most relaxation steps before the release (with the drag
            ``params.relax_drag``).
        relax_ftol (float): relaxation stops when max |F| < relax_ftol [force].
        keep, collapse (float): verdict thresholds on H/H0 (collapse None:
            :func:`heap_ratio` of the sample at ``REPOSE_ANGLE``).
        progress: optional callable(done_records, n_records).
        checkpoint: path of a GSD checkpoint (:class:`gelgrain.io.checkpoint.Checkpoint`),
            saved at the first record after every ``checkpoint_every`` steps; an existing one
            is resumed (bit-identical result) and the file is removed at the end.
        checkpoint_every (int): steps between checkpoints, >= 1.

    Returns:
        SlumpResult
    """
    params = params or MechanicsParams()
    if sample.n < MIN_GRAINS:
        raise ValueError(f"sample: {sample.n} grains; expected at least {MIN_GRAINS}")
    duration = check_real(duration, "duration", low=0.0, low_open=True)
    collapse = heap_ratio(sample) if collapse is None else check_real(collapse, "collapse",
                                                                      low=0.0)
    keep = check_real(keep, "keep", low=0.0)
    n_records = check_int(n_records, "n_records", low=1)
    n_frames = check_int(n_frames, "n_frames", low=1)
    g = params.gravity
    tau = params.tau
    sim = Simulation(sample.packing, MechanicsParams(**{**params.__dict__, "gravity": 0.0,
                                                        "tau": None}))
    t_g = gravity_time(params, sim.mean_mass)
    n_total = max(round(duration * t_g / sim.dt), n_records)
    per = max(n_total // n_records, 1)
    frame_every = max(n_records // n_frames, 1)
    ckpt, restart = open_checkpoint(checkpoint, checkpoint_every, "slump")

    def measure():
        x = sim.positions()
        return central_height(x, sim.diam, sample), 2.0 * float(np.mean(x[:, 2])), \
            sim.num_bonds(), foot_radius(x, sim.diam)

    if restart is None:
        sim.relax(relax_ftol, relax_steps)
        sim.set_gravity(g)
        if tau is not None:  # prepared with permanent bonds; the lifetime acts from release
            sim.start_bond_lifetime(tau)
        t, hc, hm, nb, sp = [0.0], [], [], [], []
        a, b, c, e = measure()
        hc.append(a), hm.append(b), nb.append(c), sp.append(e)
        frames = [sim.packing(test="slump", time=0.0)]
        k0 = 0
    else:
        st = restart.state
        sim.restore_exact(st)
        t, hc, hm, sp = (list(map(float, st[key])) for key in ("t", "hc", "hm", "sp"))
        nb = [int(x) for x in st["nb"]]
        frames = frames_from_state(sim, st, test="slump", key="time")
        k0 = int(st["record"])
    last_save = sim.step

    def save(k):
        st = sim.exact_state()
        st.update({"test": "slump", "record": k, "t": np.asarray(t), "hc": np.asarray(hc),
                   "hm": np.asarray(hm), "nb": np.asarray(nb, np.int64),
                   "sp": np.asarray(sp)})
        st.update(frames_to_state(frames, key="time"))
        ckpt.save(sim.step, sim.packing(test="slump", checkpoint=True), st)

    for k in range(k0, n_records):
        sim.run(per)
        t.append((k + 1) * per * sim.dt)
        a, b, c, e = measure()
        hc.append(a), hm.append(b), nb.append(c), sp.append(e)
        if (k + 1) % frame_every == 0 or k == n_records - 1:
            frames.append(sim.packing(test="slump", time=t[-1]))
        if ckpt is not None and k < n_records - 1 and sim.step - last_save >= ckpt.every:
            save(k + 1)
            last_save = sim.step
        if progress is not None:
            progress(k + 1, n_records)
    if ckpt is not None:
        ckpt.clear()
    hc = np.asarray(hc)
    ratio = float(hc[-1] / hc[0])
    info = {"params": params.as_dict(), "duration_tg": duration, "t_gravity": t_g,
            "dt": sim.dt, "t_contact": sim.t_contact, "g": sim.g, "steps": per * n_records,
            "relax_ftol": relax_ftol, "relax_steps": relax_steps, "n": sample.n,
            "keep": keep, "collapse": collapse,
            "sample": sample.info}
    return SlumpResult(time=np.asarray(t), height=hc, com_height=np.asarray(hm), H0=float(hc[0]),
                       ratio=ratio, verdict=verdict(ratio, keep, collapse),
                       collapse_level=collapse,
                       bonds=np.asarray(nb), frames=frames, params=info,
                       spread=np.asarray(sp))


def foot_radius(pos, diam) -> float:
    """Outer radius [length] of the grains whose bottom lies within one diameter of the floor
    (sqrt(2 <r^2>) about their centre, a uniform disc's radius)."""
    sel = pos[:, 2] - 0.5 * diam < float(np.max(diam))
    if np.count_nonzero(sel) < 5:
        return math.nan
    x = pos[sel, 0] - pos[sel, 0].mean()
    y = pos[sel, 1] - pos[sel, 1].mean()
    return float(np.sqrt(2.0 * np.mean(x * x + y * y)))
