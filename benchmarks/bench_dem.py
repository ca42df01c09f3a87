"""Frictional DEM benchmark: gelgrain's granular engine beside LAMMPS gran/hooke/history.

Problem (issue 27): a dense pack of N polydisperse grains (d uniform in [0.9, 1.1], density 1)
under gravity g = 1e-3 on a frictional floor, periodic in x and y, Hooke normal k_n = 1 with
gamma_n = 0.5, Cundall-Strack tangential spring k_t = 2/7 with gamma_t = 0.25 and mu = 0.5,
fix nve/sphere, dt = 0.02, skin 0.3. The pack is built by gelgrain (grains on a lattice of
spacing 1 settled for ``--settle`` steps); both codes then start from that same state (the
LAMMPS deck of :mod:`gelgrain.io.lammps_granular`) and run ``--steps`` steps. Times are wall
clock per step of the timed run (LAMMPS: the ``run`` command after a ``run 0`` setup, in a
fresh process with ``OMP_NUM_THREADS`` threads; gelgrain: ``granular.run`` in a fresh process
after a warm-up run that compiles the kernels). ``ns/contact`` divides by the contacts (pairs
touching plus floor contacts) at the end of gelgrain's run; ``speed-up`` is LAMMPS's time per
step over gelgrain's. gelgrain's pair loop runs in ``_config.force_chunks(N)`` chunks (results
bitwise the same for any thread count); LAMMPS's plain ``gran/hooke/history`` is serial in one
MPI rank, so its rows with ``--threads 2`` run on one thread.

Usage::

    python benchmarks/bench_dem.py                         # N = 32768, 500 steps, 1 thread
    python benchmarks/bench_dem.py --sizes 4096 32768 --steps 200 --threads 1 2
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

DT = 0.02
GRAVITY = 1e-3
SKIN = 0.3


def model():
    from gelgrain.granular import HookeHistory

    return HookeHistory(kn=1.0, gamma_n=0.5, mu=0.5,
                        floor_tangential="lammps_contact_radius")


def pack(n: int, seed: int = 0):
    """N grains on a lattice of spacing 1 over a square base, about as tall as wide."""
    from gelgrain import Box
    from gelgrain.granular import GranularState

    rng = np.random.default_rng(seed)
    side = max(3, round(n ** (1.0 / 3.0)))
    layers = -(-n // (side * side))
    idx = np.arange(n)
    iz, rest = np.divmod(idx, side * side)
    ix, iy = np.divmod(rest, side)
    pos = np.stack([ix + 0.5 - side / 2, iy + 0.5 - side / 2, 0.55 + iz], axis=1).astype(float)
    pos += rng.uniform(-0.02, 0.02, pos.shape)
    d = rng.uniform(0.9, 1.1, n)
    box = Box(float(side), float(side), 2.0 * layers + 12.0)
    return GranularState(box, pos, d, np.zeros(n, np.int64), density=1.0,
                         velocities=rng.normal(0.0, 0.01, (n, 3)))


def gelgrain_child(path: str, steps: int) -> dict:
    import pickle

    from gelgrain.granular import run

    with open(path, "rb") as fh:
        state = pickle.load(fh)
    m = model()
    kw = dict(dt=DT, gravity=(0.0, 0.0, -GRAVITY), floor=0.0, skin=SKIN)
    warm = run(state, m, n_steps=5, **kw)
    t0 = time.perf_counter()
    out = run(warm, m, n_steps=steps, **kw)
    t = time.perf_counter() - t0
    e = out._engine
    contacts = int(np.count_nonzero(e["touch"]) + np.count_nonzero(e["wtouch"]))
    return {"s_per_step": t / steps, "contacts": contacts, "entries": len(e["nbr"]),
            "builds": out.list_builds - warm.list_builds}


def lammps_child(path: str, steps: int) -> dict:
    import ctypes
    import pickle

    from gelgrain.io.lammps_granular import data_file_text, input_commands

    for name in ("libmpi.so.12", "libmpi.so"):
        lib = Path(sys.prefix) / "lib" / name
        if lib.exists():
            ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)
            break
    import lammps

    with open(path, "rb") as fh:
        state = pickle.load(fh)
    data = Path(path).with_suffix(".data")
    data.write_text(data_file_text(state))
    cmds = input_commands(model(), state, data, dt=DT, n_steps=steps, gravity=GRAVITY,
                          floor=0.0, skin=SKIN)
    lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    for c in cmds[:-1]:
        lmp.command(c)
    lmp.command("run 0")
    t0 = time.perf_counter()
    lmp.command(f"run {steps}")
    t = time.perf_counter() - t0
    lmp.close()
    return {"s_per_step": t / steps}


def child(kind: str, path: str, steps: int, threads: int) -> dict:
    lib = f"{Path(sys.prefix) / 'lib'}:{os.environ.get('LD_LIBRARY_PATH', '')}"
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), NUMBA_NUM_THREADS=str(threads),
               LD_LIBRARY_PATH=lib)
    code = (f"import json, sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
            f"import bench_dem; print(json.dumps(bench_dem.{kind}_child({path!r}, {steps})))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=False)
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1] if out.stderr else "failed"}
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[32768])
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--settle", type=int, default=300)
    ap.add_argument("--threads", type=int, nargs="+", default=[1])
    ap.add_argument("--no-lammps", action="store_true")
    args = ap.parse_args(argv)
    import pickle

    import gelgrain
    from gelgrain.granular import run

    print(f"gelgrain {gelgrain.__version__}, dt {DT}, g {GRAVITY}, skin {SKIN}, "
          f"{args.steps} steps")
    print("| N | threads | code | ms/step | ns/contact | speed-up |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            state = run(pack(n), model(), dt=DT, n_steps=args.settle,
                        gravity=(0.0, 0.0, -GRAVITY), floor=0.0, skin=SKIN)
            path = str(Path(tmp) / f"state{n}.pkl")
            with open(path, "wb") as fh:
                pickle.dump(state, fh)
            for threads in args.threads:
                g = child("gelgrain", path, args.steps, threads)
                lmp = ({"error": "skipped"} if args.no_lammps
                       else child("lammps", path, args.steps, threads))
                if "error" in g:
                    print(f"| {n} | {threads} | gelgrain | {g['error']} | | |")
                    continue
                ns = g["s_per_step"] / max(g["contacts"], 1) * 1e9
                sp = (f"{lmp['s_per_step'] / g['s_per_step']:.2f}x" if "s_per_step" in lmp
                      else "")
                print(f"| {n} | {threads} | gelgrain | {g['s_per_step'] * 1e3:.3f} | {ns:.1f} "
                      f"| {sp} |")
                if "s_per_step" in lmp:
                    nsl = lmp["s_per_step"] / max(g["contacts"], 1) * 1e9
                    print(f"| {n} | {threads} | LAMMPS gran/hooke/history | "
                          f"{lmp['s_per_step'] * 1e3:.3f} | {nsl:.1f} | 1.00x |")
                else:
                    print(f"| {n} | {threads} | LAMMPS | {lmp['error']} | | |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
