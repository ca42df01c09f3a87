"""Overdamped dynamics benchmark: time per Euler step of ``gelgrain.dynamics.overdamped``.

Problem: the relaxed configuration of ``bench_fire.py`` (N spheres, d ~ N(1, 0.2), phi = 0.66,
harmonic repulsion, skin 0.3), driven by a Kolmogorov body force F_x = F0 sin(2 pi z / L_z)
(F0 = 0.02 k d, every grain; the packing shears in layers, so the lists keep being rebuilt and
filtered), dt = 0.05 gamma / k. ``ns/pair`` divides the step time by the skin-0.3 list pairs
at the start, as ``bench_fire.py`` does. Rows: the default two-level list (``inner_skin =
0.05``) and one list (``inner_skin = 0``); with ``--baseline REV`` also git revision REV (its
``src`` exported to a temporary folder), interleaved with the current code run by run. Every
run is a fresh process (thread placement, see ``bench_fire.py``); the table gives the minimum
of ``--repeats`` runs.

Usage::

    python benchmarks/bench_dynamics.py --sizes 4096,32768 --threads 1,2
    python benchmarks/bench_dynamics.py --sizes 32768 --threads 1 --baseline bc26a1c
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
DT = 0.05
F0 = 0.02


def one(n: int, threads: int, steps: int, inner: float, cache: str) -> dict:
    """One timed run in this process (the child of :func:`main`)."""
    import numba

    import gelgrain
    from gelgrain.dynamics import overdamped

    numba.set_num_threads(threads)
    # made by the parent (micro_engine.load); read here without the current benchmarks'
    # imports, which an earlier revision's package may lack
    z = np.load(Path(cache) / f"relaxed_{n}.npz")
    p = gelgrain.Packing(gelgrain.Box.cube(float(z["L"])), z["pos"], z["d"])
    lz = float(p.box.to_matrix()[2, 2])
    ext = np.zeros((p.n, 3))
    ext[:, 0] = F0 * np.sin(2 * np.pi * p.positions[:, 2] / lz)
    kw = {} if inner < 0 else {"inner_skin": inner}
    overdamped(p, dt=DT, n_steps=20, external_force=ext, **kw)  # compile, warm up
    t0 = time.perf_counter()
    _, e = overdamped(p, dt=DT, n_steps=steps, external_force=ext, **kw)
    t = time.perf_counter() - t0
    from gelgrain._kernels import cells as kc

    m = kc.build_list(p.positions, p.diameters, p.box.to_matrix(), 1.0, 0.3, True)[1].shape[0]
    return {"ms": 1e3 * t / steps, "pairs": int(m), "energy": float(e),
            "version": gelgrain.__version__}


def child(tree: Path, n, threads, steps, inner, cache) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree / "src"),
           "NUMBA_NUM_THREADS": str(max(2, threads))}
    out = subprocess.run([sys.executable, str(HERE / "bench_dynamics.py"), "--one",
                          f"{n},{threads},{steps},{inner}", "--cache", cache],
                         env=env, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None) -> int:
    sys.path.insert(0, str(HERE))
    import bench_fire as bf

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=bf.csv_ints, default=[4096, 32768])
    ap.add_argument("--threads", type=bf.csv_ints, default=[1, 2])
    ap.add_argument("--steps", type=int, default=1000, help="Euler steps per timed run")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--baseline", default="", help="git revision timed beside the current code")
    ap.add_argument("--cache", default="/tmp/gg_h4",
                    help="folder of the relaxed configurations (made when missing)")
    ap.add_argument("--one", default="", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one:
        n, th, steps, inner = a.one.split(",")
        print(json.dumps(one(int(n), int(th), int(steps), float(inner), a.cache)))
        return 0
    import gelgrain
    import micro_engine as me

    codes = [("gelgrain overdamped", ROOT, 0.05), ("gelgrain overdamped, one list", ROOT, 0.0)]
    if a.baseline:
        codes.append((f"revision {a.baseline}", me.baseline_tree(a.baseline), -1.0))
    print(f"gelgrain {gelgrain.__version__}; {bf.machine()}; dt = {DT}, F0 = {F0}, "
          f"{a.steps} steps, min of {a.repeats} fresh processes\n")
    print("| N | code | threads | ms/step | ns/pair | energy at the end |")
    print("|---|---|---|---|---|---|")
    for n in a.sizes:
        me.load(n, Path(a.cache))  # the relaxed start, made once
        for th in a.threads:
            best: dict[str, dict] = {}
            for _ in range(a.repeats):
                for name, tree, inner in codes:
                    r = child(tree, n, th, a.steps, inner, a.cache)
                    if name not in best or r["ms"] < best[name]["ms"]:
                        best[name] = r
            for name, _, _ in codes:
                r = best[name]
                print(f"| {n} | {name} | {th} | {r['ms']:.4g} | "
                      f"{1e6 * r['ms'] / r['pairs']:.3g} | {r['energy']:.10e} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
