"""gelgrain side of ``bench_fire.py``: FIRE on the benchmark problem, in its own process.

Each (N, threads, variant) runs in a fresh process, as the peers do: timed in the process that
ran everything else, the 2-thread runs on the 2-core test VM were up to 40% slower after other
parallel work in the same process, at times (the OpenMP threads' placement), which a single run
does not see.

    python gelgrain_peer.py CONFIG.npz --threads 2 --variant fire --steps 1000 --repeats 3 \
        --json out.json
    python gelgrain_peer.py --protocol 32768 --threads 2 --json out.json   # paper_protocol(N)

CONFIG.npz holds ``positions`` (N, 3) in [0, L), ``diameters`` (N,) and ``L`` (cubic box side),
as for the other peers; the potential is ``bench_fire.POT`` (harmonic repulsion, k = 1).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import bench_fire as bf
from gelgrain import Box, Packing, fire
from gelgrain._config import num_threads
from gelgrain.minimize import INNER_SKIN


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", help="configuration (not with --protocol)")
    ap.add_argument("--protocol", type=int, default=0,
                    help="time gelgrain.protocols.paper_protocol(N, seed=1) instead")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--variant", choices=["fire", "fire2"], default="fire")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--skin", type=float, default=0.3)
    ap.add_argument("--inner", type=float, default=INNER_SKIN,
                    help=f"inner-list skin (default {INNER_SKIN}; 0: one list)")
    ap.add_argument("--json", help="write timings here")
    a = ap.parse_args(argv)
    if a.protocol:
        out = time_protocol(a.protocol, a.threads)
    else:
        out = time_fire(a)
    text = json.dumps(out)
    if a.json:
        with open(a.json, "w") as fh:
            fh.write(text)
    print(text)
    return 0


def time_protocol(n: int, threads: int) -> dict:
    """Seconds, FIRE steps, stages, phi and energy of paper_protocol(n, seed=1)."""
    from gelgrain.protocols import paper_protocol

    with num_threads(threads):
        paper_protocol(200, seed=1)  # numba cache load
        t0 = time.perf_counter()
        m = paper_protocol(n, seed=1).metadata
        dt = time.perf_counter() - t0
    return {"time_s": dt, "steps": m.get("steps"), "stages": m.get("stages"),
            "phi": m.get("phi"), "energy": m.get("energy")}


def time_fire(a) -> dict:
    """Timings of ``a.repeats`` FIRE runs of ``a.steps`` steps on the configuration."""
    z = np.load(a.config)
    p = Packing(Box.cube(float(z["L"])), z["positions"], z["diameters"])
    with num_threads(a.threads):
        kw = {"variant": a.variant, "skin": a.skin, "inner_skin": a.inner}
        fire(p, bf.POT, ftol=0.0, max_steps=20, **kw)  # cache load
        times = []
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            _, res = fire(p, bf.POT, ftol=0.0, max_steps=a.steps, **kw)
            times.append(time.perf_counter() - t0)
    return {"times_s": times, "steps": res.steps, "rebuilds": res.rebuilds,
            "filters": res.filters,
            "ms_per_step": 1e3 * float(np.median(times)) / max(res.steps, 1)}


if __name__ == "__main__":
    sys.exit(main())
