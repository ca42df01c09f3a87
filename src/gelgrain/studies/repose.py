"""Angle of repose of uncoated frictional grains: a column collapses into a ridge on a rough floor.

The sample is 2D-like: a thin box, periodic in y (``depth`` diameters) and wide and periodic
in x, with a frictional floor. A column of ``width`` x ``depth`` grains (lightly polydisperse,
on a loose jittered lattice) first settles between two side plates; the plates are then taken
away and the column collapses into a ridge with two flanks. Once the kinetic energy has
decayed, :func:`gelgrain.analysis.heap.fit_ridge` fits the angle to both flanks.

The rough floor is a frictional plane whose sliding friction and rolling resistance
(``FLOOR_MU``, ``FLOOR_MU_ROLL``) exceed the grains': a grain on it neither slides nor rolls
under the loads of the heap's toe, which pins the base the way a glued layer of grains does
(the engine integrates every grain, so a fixed layer would need frozen grains in the
integrator). On a plane without rolling resistance a sphere would roll away for ever and the
heap would spread out.

Units as :mod:`gelgrain.granular` (mean diameter 1, k_n = 1, density 1).
"""

from __future__ import annotations

import math

import numpy as np

from .._version import __version__
from ..analysis.heap import fit_ridge
from ..box import Box
from ..granular import (
    DEFAULT_GAMMA_ROLL,
    DEFAULT_K_ROLL,
    DEFAULT_MU,
    DEFAULT_MU_ROLL,
    FLOOR_MU,
    FLOOR_MU_ROLL,
    GranularState,
    HookeHistory,
    Wall,
    kinetic_energy,
    run,
)

#: the paper's angle of repose of its uncoated sand [degrees]
CALIBRATED_RANGE = (20.0, 25.0)
# DEFAULT_MU, DEFAULT_MU_ROLL (the grains') and FLOOR_MU, FLOOR_MU_ROLL (the rough floor's,
# at least the grains'), defined in gelgrain.granular so that the physics layer uses them too:
# the ridge of uncoated grains stands at 21.21 degrees, std 0.55 over seeds 1-3 (21.25,
# 21.74, 20.65; ``gelgrain repose`` at its defaults), inside CALIBRATED_RANGE. See
# CALIBRATION for what was measured.

CALIBRATION = """Angle of repose [degrees] of the study's ridge at the DEFAULTS (900 grains, a
column 16 x 32 x 4 diameters, k_n = 1, restitution 0.5, k_roll = 2/7, gamma_roll = 0.05, the
floor mu = 1, mu_roll = 0.5), one line per run (seed), each the mean of the two flanks (fit
error 0.4-0.9 degrees). Each point is what ``gelgrain repose --mu M --mu-roll R --seeds 2``
computes (:func:`collapse` at the DEFAULTS, seeds 1 and 2; some points with seed 1 only)::

    mu    mu_roll   seed 1   seed 2
    0.3   0         15.67    15.58
    0.5   0         16.72    17.23
    0.7   0         16.61    16.42
    0.3   0.1       17.78    17.44
    0.5   0.1       19.29
    0.7   0.1       19.11
    0.3   0.2       19.11
    0.5   0.2       20.64    21.38
    0.7   0.2       22.05
    0.5   0.3       21.25    21.74    (seed 3: 20.65)
    0.5   0.4       23.53
    0.5   0.5       24.04

The angle saturates in mu above about 0.3 (mu 0.5 and 0.7 alike) and rises with mu_roll
(without rolling resistance grains roll off the flank: 16-17 degrees); mu = 0.5, mu_roll =
0.3 stands in the paper's 20-25 degrees. At 486 grains (12 x 24 x 4, tests/test_repose.py):
mu = 0.5 with mu_roll 0, 0.2, 0.6: 15.98, 21.23, 23.86; mu_roll = 0.2 with mu 0, 0.1, 0.5:
9.86, 14.98, 21.23 (seed 1); the defaults: 22.32, 21.41 (seeds 1, 2).
"""

#: the study's parameters (CLI defaults)
DEFAULTS = {"width": 16.0, "height": 32.0, "depth": 4.0, "box_x": 140.0, "polydispersity": 0.1,
            "gravity": 2e-3, "restitution": 0.5, "dt": 0.05, "settle_time": 150.0,
            "max_time": 2500.0, "ke_tol": 1e-5, "check_every": 500, "lo": 0.2, "hi": 0.8}


def model_for(mu: float = DEFAULT_MU, mu_roll: float = DEFAULT_MU_ROLL,
              restitution: float = 0.5, floor_mu: float = FLOOR_MU,
              floor_mu_roll: float = FLOOR_MU_ROLL) -> HookeHistory:
    """The contact model of the study: Hooke k_n = 1, restitution ``restitution``, k_t = 2/7
    k_n, rolling spring k_roll = k_t with dashpot gamma_roll = 0.05 (about a tenth of
    critical for a grain's rolling mode), the floor rougher than the grains."""
    roll = {"k_roll": DEFAULT_K_ROLL, "gamma_roll": DEFAULT_GAMMA_ROLL}
    return HookeHistory(kn=1.0, restitution=restitution, mu=mu, mu_roll=mu_roll, **roll,
                        floor_params={"mu": max(floor_mu, mu), "mu_roll": max(floor_mu_roll,
                                                                               mu_roll)})


def column(width: float, height: float, depth: float, box_x: float, polydispersity: float,
           seed: int):
    """The column's grains on a loose jittered lattice (spacing 1.15 of the largest
    diameter), diameters uniform in 1 +- ``polydispersity``; returns (state, floor, plates)
    with the floor at z = floor and the two side plates at x = -+ width / 2."""
    rng = np.random.default_rng(seed)
    dmax = 1.0 + polydispersity
    a = 1.15 * dmax
    nx = max(1, math.floor(width / a))
    ny = max(1, math.floor(depth / a))
    nz = max(1, math.floor(height / a))
    lz = 1.3 * nz * a + 10.0
    box = Box(box_x, depth, lz)
    floor = -0.5 * lz + 3.0
    gx = (np.arange(nx) - 0.5 * (nx - 1)) * (width / nx)
    gy = -0.5 * depth + (np.arange(ny) + 0.5) * (depth / ny)
    gz = floor + 0.5 * dmax + 0.02 + np.arange(nz) * a
    pos = np.stack(np.meshgrid(gx, gy, gz, indexing="ij"), axis=-1).reshape(-1, 3)
    jit = 0.5 * (min(width / nx, depth / ny, a) - dmax)
    pos = pos + rng.uniform(-jit, jit, pos.shape)
    d = rng.uniform(1.0 - polydispersity, 1.0 + polydispersity, pos.shape[0])
    state = GranularState(box, pos, d, types=("uncoated",))
    plates = (Wall((-0.5 * width, 0.0, 0.0), (1.0, 0.0, 0.0)),
              Wall((0.5 * width, 0.0, 0.0), (-1.0, 0.0, 0.0)))
    return state, floor, plates


def collapse(mu: float = DEFAULT_MU, mu_roll: float = DEFAULT_MU_ROLL, seed: int = 1,
             progress=None, **kw) -> dict:
    """Settle a column between plates, remove them, run until the translational kinetic
    energy per grain is below ``ke_tol`` m g <d> (checked every ``check_every`` steps) or
    ``max_time``, fit the ridge. (Spins are left out: a grain spinning about its contact
    normal meets no resistance, the model having no twisting term, and keeps its spin.)

    ``kw``: the keys of :data:`DEFAULTS`. ``progress(time, max_time, ke)``: called at each
    check. Returns a dict: ``state``, ``floor``, ``fit`` (a RidgeFit), ``time``,
    ``ke_per_grain`` (in m g <d>), ``settled`` (bool) and ``params``."""
    bad = sorted(set(kw) - set(DEFAULTS))
    if bad:
        raise ValueError(f"collapse: unknown parameter(s) {bad}; expected some of "
                         f"{sorted(DEFAULTS)}")
    p = {**DEFAULTS, **kw}
    model = model_for(mu, mu_roll, p["restitution"])
    state, floor, plates = column(p["width"], p["height"], p["depth"], p["box_x"],
                                  p["polydispersity"], seed)
    g = (0.0, 0.0, -p["gravity"])
    dt = p["dt"]
    state = run(state, model, dt=dt, n_steps=round(p["settle_time"] / dt), gravity=g,
                floor=floor, walls=plates)
    unit = float(np.mean(state.masses)) * p["gravity"]  # m g <d>, <d> = 1
    t, ke, settled = 0.0, math.inf, False
    every = int(p["check_every"])
    while t < p["max_time"]:
        state = run(state, model, dt=dt, n_steps=every, gravity=g, floor=floor)
        t += every * dt
        ke = kinetic_energy(state)[0] / state.n / unit
        if progress is not None:
            progress(t, p["max_time"], ke)
        if ke < p["ke_tol"]:
            settled = True
            break
    pos = state.unwrapped_positions()
    if np.ptp(pos[:, 0]) > p["box_x"] - 2.0:
        raise ValueError(f"box_x: the heap spread over {np.ptp(pos[:, 0]):.4g} of the periodic "
                         f"x length {p['box_x']:g} and met itself; expected a larger box_x")
    fit = fit_ridge(pos, state.diameters, floor=floor, lo=p["lo"], hi=p["hi"])
    params = {"mu": float(mu), "mu_roll": float(mu_roll), "seed": int(seed), **p,
              "floor_mu": model.floor_params["mu"], "floor_mu_roll": model.floor_params["mu_roll"],
              "k_roll": model.k_roll, "gamma_roll": model.gamma_roll, "n": state.n,
              "floor": float(floor),
              "gelgrain_version": __version__}
    return {"state": state, "floor": floor, "fit": fit, "time": t, "ke_per_grain": ke,
            "settled": settled, "params": params}


def run_grid(mus, mu_rolls, seeds, progress: bool = True, **kw) -> list[dict]:
    """:func:`collapse` for every (mu, mu_roll, seed), mu_roll outermost; a tqdm bar over the
    runs on stderr when ``progress``."""
    from tqdm.auto import tqdm

    points = [(mu, mr, s) for mr in mu_rolls for mu in mus for s in seeds]
    out = []
    with tqdm(total=len(points), desc="repose runs", unit="run", disable=not progress) as bar:
        for mu, mr, s in points:
            bar.set_postfix_str(f"mu={mu:g} mu_roll={mr:g} seed={s}")
            out.append(collapse(mu, mr, seed=s, **kw))
            bar.update()
    return out


def tag(mu: float, mu_roll: float) -> str:
    """A file name part for one setting: mu0.5_roll0.1."""
    return f"mu{mu:g}_roll{mu_roll:g}"


def tables(results: list[dict]) -> tuple[list[dict], list[dict]]:
    """(per run, per setting) rows: each run's angle (the two flanks' mean), its fit error and
    the flanks, with its setting's mean and standard deviation over seeds; per setting the
    mean, the standard deviation over seeds (ddof 1) and the standard error of the mean."""
    groups: dict = {}
    for r in results:
        groups.setdefault((r["params"]["mu"], r["params"]["mu_roll"]), []).append(r)
    runs, summary = [], []
    for (mu, mr), rs in groups.items():
        ang = np.array([r["fit"].angle_deg for r in rs])
        std = float(np.std(ang, ddof=1)) if ang.size > 1 else math.nan
        mean = float(np.mean(ang))
        for r in rs:
            f = r["fit"]
            runs.append({"mu": mu, "mu_roll": mr, "seed": r["params"]["seed"],
                         "angle_deg": f.angle_deg, "fit_err_deg": f.angle_err_deg,
                         "left_deg": f.left.angle_deg, "right_deg": f.right.angle_deg,
                         "crest": f.crest, "n": r["params"]["n"], "time": r["time"],
                         "ke_per_grain": r["ke_per_grain"], "settled": r["settled"],
                         "mean_deg": mean, "std_deg": std})
        summary.append({"mu": mu, "mu_roll": mr, "n_seeds": len(rs), "mean_deg": mean,
                        "std_deg": std, "sem_deg": std / math.sqrt(len(rs)),
                        "all_settled": all(r["settled"] for r in rs)})
    return runs, summary


def side_view(result: dict):
    """A side view (x, z) of the heap, the surface profile and the two fitted flanks; returns
    the matplotlib Axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection

    st, fit, floor = result["state"], result["fit"], result["floor"]
    pos = st.unwrapped_positions()
    fig, ax = plt.subplots(figsize=(9, 3.2))
    ax.add_collection(EllipseCollection(st.diameters, st.diameters, 0.0, units="xy",
                                        offsets=np.c_[pos[:, 0], pos[:, 2] - floor],
                                        offset_transform=ax.transData, facecolors="#d9b77a",
                                        edgecolors="#7a5c2e", linewidths=0.3))
    ax.plot(fit.x_bins, fit.h_bins, ".", color="0.3", ms=3, label="surface h(x)")
    for f, c in ((fit.left, "C0"), (fit.right, "C3")):
        xs = np.array([f.x.min() - 2.0, f.x.max() + 2.0])
        ax.plot(xs, f.intercept + f.slope * xs, "-", color=c, lw=1.5,
                label=f"{f.side}: {f.angle_deg:.1f} +- {f.angle_err_deg:.1f} deg")
    p = result["params"]
    ax.set_title(f"mu = {p['mu']:g}, mu_roll = {p['mu_roll']:g}, seed {p['seed']}, N = "
                 f"{p['n']}: angle {fit.angle_deg:.1f} +- {fit.angle_err_deg:.1f} deg "
                 f"(gelgrain {__version__})", fontsize=9)
    ax.set_xlabel("x [d]")
    ax.set_ylabel("z above floor [d]")
    ax.set_aspect("equal")
    ax.set_xlim(pos[:, 0].min() - 3.0, pos[:, 0].max() + 3.0)
    ax.set_ylim(0.0, fit.crest * 1.4 + 2.0)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return ax


__all__ = ["CALIBRATED_RANGE", "CALIBRATION", "DEFAULTS", "DEFAULT_MU", "DEFAULT_MU_ROLL",
           "FLOOR_MU", "FLOOR_MU_ROLL", "collapse", "column", "model_for", "run_grid",
           "side_view", "tables", "tag"]
