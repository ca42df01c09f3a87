"""How long a Verlet list would last if its fastest grains were left out of its bound.

Runs classic FIRE from the relaxed benchmark start of ``bench_fire.py`` (phi = 0.66, skin 0.3)
one step per call (state carried over) and prints, for K = 0, 2, 8, 32, 128, 512 grains left out,
the first step at which u_(K+1) + u_(K+2) exceeds the skin (u_k the k-th largest displacement
from the start): the list lifetime that the K fastest grains cost. This is the measurement behind
FIRE's escaped particles (``gelgrain/_kernels/escape.py``).

Usage::

    python benchmarks/displacement_tail.py --n 32768 --steps 1500
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_fire as bf
import micro_engine as me
from gelgrain._config import force_chunks, get_num_threads, team_threads, wave_mode
from gelgrain._kernels import fire as kfire
from gelgrain.minimize import INNER_SKIN, FireParams, FireState

KS = (0, 2, 8, 32, 128, 512)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=32768, help="grains (the relaxed start's size)")
    ap.add_argument("--steps", type=int, default=1500, help="FIRE steps at most")
    ap.add_argument("--cache", default="/tmp/gg_h4", help="folder of the relaxed starts")
    a = ap.parse_args(argv)
    q = me.load(a.n, Path(a.cache)).copy()
    st = FireState.fresh(q.n)
    kmat, kamat, rcmat = bf.POT.matrices(q.types)
    par = FireParams().to_array()
    h = q.box.to_matrix()
    x0 = q.positions + q.images @ h.T
    life = dict.fromkeys(KS)
    for step in range(1, a.steps + 1):
        kfire.fire_minimize(q.positions, q.images, q.diameters, q.typeid, kmat, kamat, rcmat,
                            False, h, 1.0, bf.SKIN, INNER_SKIN, 0.0, -np.inf, 1, par, 0,
                            st.velocities, st.scalars, force_chunks(q.n),
                            get_num_threads() == 1, team_threads(), wave_mode(q.n))
        u = -np.sort(-np.linalg.norm(q.positions + q.images @ h.T - x0, axis=1))
        for k in KS:
            if life[k] is None and u[k] + u[k + 1] > bf.SKIN:
                life[k] = step
        if all(v is not None for v in life.values()):
            break
    print(f"N = {q.n}, skin {bf.SKIN}: first FIRE step with u_(K+1) + u_(K+2) > skin")
    print("| K fastest left out | step |\n|---|---|")
    for k in KS:
        print(f"| {k} | {life[k] if life[k] is not None else f'> {a.steps}'} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
