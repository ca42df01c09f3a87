"""Benchmark: unconfined compression of a ~2x10^4-grain cylinder to strain 0.15 on the frictional
granular engine (velocity Verlet with rotations, repose-calibrated friction, the coated well).

Target (issue 28): under 5 minutes on the 2-core development machine at a quasi-static speed
(inertial number of the loading I < 1e-3, printed). Prints a Markdown table (setup = bulk
packing + carving; relax + settle; compression), the steps, the time per step and per
grain-step, the fitted modulus, I and the machine load (1-minute load average) before and after,
since the machine is shared.

    .venv/bin/python benchmarks/bench_compress.py [--n 20000] [--v 1e-4] [--alpha 0.8]
        [--dt DT] [--max-strain 0.15] [--gravity 0.05] [--friction 1] [--bulk BULK.gsd]

Time step: by default a fifteenth of the shortest undamped binary contact time of the sample
(``MechanicsParams.dt = None``); the engine refuses more than a tenth (TimeStepError).
"""

from __future__ import annotations

import argparse
import os
import time

from gelgrain.mechanics import MechanicsParams, compress, make_sample


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--v", type=float, default=1e-4)
    ap.add_argument("--alpha", type=float, default=0.8)
    ap.add_argument("--dt", type=float, default=None)
    ap.add_argument("--friction", type=float, default=1.0)
    ap.add_argument("--max-strain", type=float, default=0.15)
    ap.add_argument("--settle-steps", type=int, default=20000)
    ap.add_argument("--gravity", type=float, default=0.05)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--bulk", default=None, help="bulk packing GSD (default: generate)")
    a = ap.parse_args()
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    bulk = None
    if a.bulk:
        from gelgrain.io.gsd import read_packing

        bulk = read_packing(a.bulk)
    s = make_sample(a.n, "cylinder", a.alpha, seed=a.seed, bulk=bulk)
    t1 = time.perf_counter()
    steps_done = []
    prm = MechanicsParams(dt=a.dt, gravity=a.gravity, friction=a.friction)
    r = compress(s, prm, v=a.v, max_strain=a.max_strain,
                 settle_steps=a.settle_steps,
                 progress=lambda k, n: steps_done.append(time.perf_counter()))
    t2 = time.perf_counter()
    load1 = os.getloadavg()[0]
    steps = r.params["steps"]
    # loading time = from the first to the last chunk, scaled by the chunk count
    n_ch = len(steps_done)
    t_load = (steps_done[-1] - steps_done[0]) * n_ch / max(n_ch - 1, 1) if n_ch > 1 else t2 - t1
    t_prep = (t2 - t1) - t_load
    print("| N | v | dt | I | max strain | settle + relax [s] (settled steps) | loading steps | "
          "loading [s] | us/step | ns/grain-step | sample [s] | total [s] | E | creep/v | "
          "load avg before/after |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    print(f"| {s.n} | {a.v:g} | {r.params['dt']:.4g} | {r.inertial_number:.2g} | "
          f"{a.max_strain:g} | {t_prep:.1f} "
          f"({r.params['settled_steps']}) | {steps} | {t_load:.1f} | {1e6 * t_load / steps:.0f} | "
          f"{1e9 * t_load / steps / s.n:.1f} | {t1 - t0:.1f} | {t2 - t0:.1f} | {r.E:.4g} | "
          f"{r.creep_speed / a.v:.3f} | {load0:.2f} / {load1:.2f} |")
    if r.message:
        print(r.message)


if __name__ == "__main__":
    main()
