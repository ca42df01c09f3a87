"""Benchmark: unconfined compression of a ~2x10^4-grain cylinder to strain 0.15.

Target: under 10 minutes on the 2-core development machine. Prints a table (setup = bulk
packing + carving, relax, compression) and the fitted modulus.

    .venv/bin/python benchmarks/bench_compress.py [--n 20000] [--v 1e-4] [--alpha 0.8]
"""

from __future__ import annotations

import argparse
import time

from gelgrain.mechanics import MechanicsParams, compress, make_sample


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--v", type=float, default=1e-4)
    ap.add_argument("--alpha", type=float, default=0.8)
    ap.add_argument("--max-strain", type=float, default=0.15)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    t0 = time.perf_counter()
    s = make_sample(a.n, "cylinder", a.alpha, seed=a.seed)
    t1 = time.perf_counter()
    r = compress(s, MechanicsParams(), v=a.v, max_strain=a.max_strain)
    t2 = time.perf_counter()
    print("| N | v | max strain | steps | sample [s] | compression [s] | E | settle H/H0 |")
    print("|---|---|---|---|---|---|---|---|")
    print(f"| {s.n} | {a.v:g} | {a.max_strain:g} | {r.params['steps']} | {t1 - t0:.1f} | "
          f"{t2 - t1:.1f} | {r.E:.4g} | {r.settle_ratio:.3f} |")


if __name__ == "__main__":
    main()
