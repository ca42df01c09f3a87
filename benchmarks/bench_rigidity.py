"""Benchmark: pebble games on the coated bond network (r_c = 1.05) of paper-protocol packings.

Usage::

    python benchmarks/bench_rigidity.py [--n 10000 100000] [--alpha 0.5 0.8] [--tile]
        [--gsd PACKING.gsd ...]

Packings come from ``gelgrain.protocols.paper_protocol(n, seed=1)`` (the packing of ``gelgrain
pack --n N --seed 1``) and are cached as GSD files under /tmp
(``/tmp/gelgrain_bench_rigidity_<n>.gsd``); ``--gsd`` uses given packings instead (e.g. one
built once with ``gelgrain pack --n 100000 --seed 1 --out /tmp/p1e5.gsd``, ~40 s). With
``--tile`` a missing packing of n grains is built by replicating the cached 10^4-grain packing
periodically (a jammed packing of a larger period; faster than running the protocol at 10^5).
A fraction alpha of the grains is coated at random (typeid = index of "coated"). Prints one
row per (n, alpha, kind) with the wall time of ``PebbleGame.compute`` (bond network, game and
cluster decomposition; numba compilation excluded by a warm-up call), then a table of
seconds: rows N, columns (kind, alpha).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from gelgrain import __version__
from gelgrain.analysis.rigidity import PebbleGame
from gelgrain.box import Box
from gelgrain.io.gsd import read_packing, write_packing
from gelgrain.packing import Packing
from gelgrain.protocols import paper_protocol


def cached_packing(n: int, tile: bool) -> Packing:
    path = Path(f"/tmp/gelgrain_bench_rigidity_{n}.gsd")
    if path.exists():
        return read_packing(path)
    if tile and n > 10000:
        base = cached_packing(10000, tile=False)
        k = int(np.ceil(n / base.n))
        reps = {2: (2, 1, 1), 4: (2, 2, 1), 8: (2, 2, 2), 10: (10, 1, 1), 12: (3, 2, 2)}
        rx, ry, rz = reps.get(k, (k, 1, 1))
        L = np.array([base.box.Lx, base.box.Ly, base.box.Lz])
        pos0 = base.positions + L / 2
        shifts = np.stack(np.meshgrid(np.arange(rx), np.arange(ry), np.arange(rz),
                                      indexing="ij"), -1).reshape(-1, 3) * L
        pos = (pos0[None] + shifts[:, None]).reshape(-1, 3)
        box = Box(L[0] * rx, L[1] * ry, L[2] * rz)
        p = Packing(box, pos - np.array([box.Lx, box.Ly, box.Lz]) / 2,
                    np.tile(base.diameters, len(shifts)),
                    metadata={"protocol": "tiled paper", "tiles": [rx, ry, rz]})
    else:
        p = paper_protocol(n, seed=1)
    write_packing(path, p)
    return p


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[10000, 100000])
    ap.add_argument("--alpha", type=float, nargs="+", default=[0.5, 0.8])
    ap.add_argument("--kinds", nargs="+", default=["central", "frictional"])
    ap.add_argument("--tile", action="store_true", help="tile the 10^4 packing for n > 10^4")
    ap.add_argument("--gsd", nargs="+", default=None, help="packings to use instead of --n")
    args = ap.parse_args(argv)
    PebbleGame().compute((4, [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]))  # compile
    PebbleGame("frictional").compute((2, [(0, 1)]))
    print(f"# gelgrain {__version__}, bench_rigidity, r_c = 1.05, coated network")
    print(f"{'N':>8} {'alpha':>5} {'kind':>10} {'bonds':>8} {'floppy':>8} {'beta_r':>7} "
          f"{'wrap':>4} {'time_s':>8}")
    packs = [read_packing(f) for f in args.gsd] if args.gsd else \
        [cached_packing(n, args.tile) for n in args.n]
    table = {}
    for p in packs:
        rng = np.random.default_rng(0)
        for alpha in args.alpha:
            coated = rng.random(p.n) < alpha
            q = p.replace(typeid=np.where(coated, p.type_index("coated"), 0).astype(np.int64))
            for kind in args.kinds:
                t0 = time.perf_counter()
                g = PebbleGame(kind).compute(q)
                dt = time.perf_counter() - t0
                table[(p.n, kind, alpha)] = dt
                print(f"{p.n:>8} {alpha:>5.2f} {kind:>10} {len(g.bonds):>8} "
                      f"{g.num_floppy_modes:>8} {g.beta_r:>7.4f} {g.wrap_dimension:>4} "
                      f"{dt:>8.2f}", flush=True)
    cols = [(k, a) for k in args.kinds for a in args.alpha]
    print("\n# seconds per PebbleGame.compute")
    print(f"{'N':>8} " + " ".join(f"{k[:4]} a={a:<4}" for k, a in cols))
    for p in packs:
        print(f"{p.n:>8} " + " ".join(f"{table[(p.n, k, a)]:>11.2f}" for k, a in cols))


if __name__ == "__main__":
    main()
