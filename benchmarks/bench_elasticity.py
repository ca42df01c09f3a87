"""Elastic moduli of a jammed packing: time of :class:`gelgrain.analysis.elasticity.Elasticity`.

Problem: N grains with diameters d ~ N(1, 0.2) (the paper's distribution), random positions in
a cubic periodic box at packing fraction 0.66 (about 0.01 above jamming for this size
distribution), relaxed with FIRE 2.0 to max |F| < 1e-12 (harmonic repulsion k = 1, no
attraction). The relaxed packing is cached in ``--cache`` (GSD) so that repeated runs time only
the moduli (the preparation is staged, FIRE to ftol 1e-4, 1e-6, ... 1e-12: restarting FIRE
resets its time step and mixing, which converged much faster here than one call). Timed: the
whole ``compute`` (pair list, numba assembly of the sparse Hessian, Xi and the affine term, six
preconditioned CG solves), for the interaction mode (with prestress) and for the contact
network (springs at rest length), and optionally the sparse-LU solver.

Usage::

    python benchmarks/bench_elasticity.py                  # N = 10^4
    python benchmarks/bench_elasticity.py --n 2000 --direct
    python benchmarks/bench_elasticity.py --out bench_elasticity.csv
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import time
from pathlib import Path

import numpy as np

import gelgrain
from gelgrain import Packing
from gelgrain.analysis.elasticity import Elasticity
from gelgrain.io.atomic import atomic_write
from gelgrain.io.gsd import read_packing, write_packing
from gelgrain.minimize import fire
from gelgrain.protocols import diameters, random_packing

POT = gelgrain.Harmonic(k_att=0.0)


def packing(n: int, phi: float, seed: int, cache: Path) -> tuple[Packing, float]:
    """The relaxed packing (from the cache when present) and the seconds spent making it."""
    path = cache / f"jammed_n{n}_phi{phi}_seed{seed}.gsd"
    if path.exists():
        return read_packing(path), 0.0
    t0 = time.perf_counter()
    p = random_packing(diameters(n, "gaussian", 0.2, seed), phi, seed)
    for ftol in (1e-4, 1e-6, 1e-8, 1e-10, 1e-12):
        p, res = fire(p, POT, ftol=ftol, max_steps=2_000_000)
        print(f"  prepare: FIRE to ftol {ftol:g}: {res.steps} steps, E = {res.energy:.6g}, "
              f"{time.perf_counter() - t0:.1f} s", flush=True)
        if not res.converged:
            raise RuntimeError(f"FIRE did not converge: {res}")
    cache.mkdir(parents=True, exist_ok=True)
    write_packing(path, p)
    return p, time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--phi", type=float, default=0.66)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--direct", action="store_true", help="also time the sparse-LU solver")
    ap.add_argument("--cache", type=Path, default=Path(os.environ.get("TMPDIR", "/tmp"))
                    / "gelgrain_bench_elasticity")
    ap.add_argument("--out", type=Path, default=None, help="write the table as CSV")
    args = ap.parse_args(argv)

    p, t_prep = packing(args.n, args.phi, args.seed, args.cache)
    # compile the kernels on a tiny system first so that the timing is the steady state
    small, _ = fire(random_packing(diameters(64, "gaussian", 0.2, 1), 0.7, 1), POT, ftol=1e-10)
    Elasticity(potential=POT).compute(small)
    Elasticity("network", bonds="contacts").compute(small)

    runs = [("interactions", "cg", Elasticity(potential=POT)),
            ("network (contacts)", "cg", Elasticity("network", bonds="contacts"))]
    if args.direct:
        runs.append(("interactions", "direct", Elasticity(potential=POT, solver="direct")))
    rows = []
    for label, solver, el in runs:
        t0 = time.perf_counter()
        el.compute(p)
        dt = time.perf_counter() - t0
        info = el.info
        rows.append({
            "mode": label, "solver": solver, "n": p.n, "n_backbone": info["n_particles"],
            "pairs": info["n_pairs"], "K": el.bulk_modulus, "G": el.shear_modulus,
            "E": el.youngs_modulus, "E_z": el.youngs_modulus_z, "nu": el.poisson_ratio,
            "cg_iterations": sum(info["iterations"]), "max_residual": max(info["residuals"]),
            "assembly_s": info["assembly_s"], "solve_s": info["solve_s"], "total_s": dt,
        })
    pressure = float(-np.trace(runs[0][2].prestress) / 3)
    print(f"gelgrain {gelgrain.__version__} elasticity benchmark on {platform.node()} "
          f"({os.cpu_count()} CPUs): N = {p.n}, phi = {p.phi:.4f}, p = {pressure:.5f}, "
          f"seed {args.seed}; packing prepared in {t_prep:.1f} s (0 = cached)")
    head = ("mode", "solver", "n_backbone", "pairs", "K", "G", "E", "E_z", "nu",
            "cg_iterations", "assembly_s", "solve_s", "total_s")
    print(" | ".join(f"{h:>18}" if h == "mode" else f"{h:>10}" for h in head))
    for r in rows:
        cells = []
        for h in head:
            v = r[h]
            if h == "mode":
                cells.append(f"{v:>18}")
            elif isinstance(v, float):
                cells.append(f"{v:10.4g}")
            else:
                cells.append(f"{v!s:>10}")
        print(" | ".join(cells))
    if args.out is not None:
        with atomic_write(args.out) as tmp, open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=[*rows[0].keys(), "phi", "pressure", "seed",
                                               "gelgrain_version"])
            w.writeheader()
            for r in rows:
                w.writerow({**r, "phi": p.phi, "pressure": pressure, "seed": args.seed,
                            "gelgrain_version": gelgrain.__version__})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
