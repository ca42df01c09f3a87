"""Micro-benchmark of the engine's pieces, and whole FIRE runs against an earlier revision.

Times, on the relaxed benchmark configuration of ``bench_fire.py`` (phi = 0.66, skin 0.3), the
pieces of one FIRE step of the current engine (force kernel over the ghost-row half list; its
general loop, with species table and attractive well, on the same pairs; the inner list's
forces, its filtering, and both in one pass as at FIRE's filtering steps; the two FIRE passes
with the ghost update and fold; a list rebuild: wrap, renumber, build), minimum of
``--repeats`` runs (robust on a busy machine). ``--fire-steps S`` also times whole FIRE runs
(ms per step); with ``--baseline REV`` the same runs of git revision REV (its ``src`` exported to
a temporary folder, run in a subprocess with its own ``benchmarks/micro_engine.py``) are
interleaved with the current ones, each in a fresh process too, so both see the same machine
load and neither inherits another run's thread placement.

Usage::

    NUMBA_NUM_THREADS=2 python benchmarks/micro_engine.py --sizes 4096,32768 --threads 1,2
    python benchmarks/micro_engine.py --sizes 32768 --threads 1 --no-kernels --fire-steps 1000 \
        --baseline e1a1309
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_fire as bf
from gelgrain._config import force_chunks, get_num_threads, num_threads, team_threads, wave_mode
from gelgrain._kernels import cells as kc
from gelgrain._kernels import fire as kfire
from gelgrain._kernels import pair as kp
from gelgrain._kernels.fire import passes as kpass
from gelgrain.minimize import INNER_SKIN

ROOT = Path(__file__).resolve().parents[1]


def baseline_tree(rev: str) -> Path:
    """``src`` and ``benchmarks`` of git revision ``rev`` exported to a temporary folder."""
    import subprocess
    import tarfile
    import tempfile

    d = Path(tempfile.mkdtemp(prefix="gg_base_"))
    tar = subprocess.run(["git", "archive", rev, "src", "benchmarks"], cwd=ROOT, check=True,
                         capture_output=True).stdout
    import io

    with tarfile.open(fileobj=io.BytesIO(tar)) as t:
        t.extractall(d, filter="data")
    return d


def baseline_fire_ms(tree: Path, n: int, threads: int, steps: int, cache: str,
                     extra: tuple[str, ...] = ()) -> float:
    """ms per FIRE step of the revision in ``tree`` (one run, in a subprocess; ``extra``:
    more arguments of its micro_engine.py)."""
    import os
    import re
    import subprocess

    env = {**os.environ, "PYTHONPATH": str(tree / "src")}
    out = subprocess.run([sys.executable, str(tree / "benchmarks" / "micro_engine.py"),
                          "--sizes", str(n), "--threads", str(threads), "--no-kernels",
                          "--fire-steps", str(steps), "--repeats", "1", "--cache", cache,
                          *extra],
                         env=env, check=True, capture_output=True, text=True).stdout
    return float(re.findall(r"([0-9.]+) ms/step", out)[-1])


def run_fire(fm, p, steps, variant=0, inner=INNER_SKIN):
    """(seconds, steps, reason, energy, fmax, rebuilds, filters, status) of one FIRE run with
    kernel ``fm`` (inner-list skin ``inner``)."""
    from gelgrain.minimize import FireParams, FireState

    q = p.copy()
    st = FireState.fresh(q.n)
    kmat, kamat, rcmat = bf.POT.matrices(q.types)
    par = (FireParams() if variant == 0 else FireParams(alpha=0.25, n_min=20)).to_array()
    t0 = time.perf_counter()
    out = fm(q.positions, q.images, q.diameters, q.typeid, kmat, kamat, rcmat, False,
             q.box.to_matrix(), bf.POT.cutoff_factor(q), bf.SKIN, inner, 0.0, -np.inf, steps, par,
             variant, st.velocities, st.scalars, force_chunks(q.n), get_num_threads() == 1,
             team_threads(), wave_mode(q.n))
    return (time.perf_counter() - t0, *out), q


def load(n: int, cache: Path):
    f = cache / f"relaxed_{n}.npz"
    if f.exists():
        z = np.load(f)
        import gelgrain

        return gelgrain.Packing(gelgrain.Box.cube(float(z["L"])), z["pos"], z["d"])
    p = bf.relaxed(n)
    cache.mkdir(parents=True, exist_ok=True)
    np.savez(f, pos=p.positions, d=p.diameters, L=p.box.Lx)
    return p


def tile(p, k: int):
    """The periodic configuration ``p`` repeated k x k x k times (k^3 N grains, same local
    structure and density): a large relaxed start without a long relaxation."""
    import gelgrain

    if k == 1:
        return p
    L = float(p.box.Lx)
    sh = np.array([(a, b, c) for a in range(k) for b in range(k) for c in range(k)], float) * L
    pos = (p.positions[None, :, :] + sh[:, None, :]).reshape(-1, 3) - 0.5 * (k - 1) * L
    d = np.tile(p.diameters, k**3)
    return gelgrain.Packing(gelgrain.Box.cube(k * L), pos, d)


def best(fn, repeats, inner):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        ts.append((time.perf_counter() - t0) / inner)
    return min(ts)


def bench(p, threads, repeats, a_inner=INNER_SKIN):
    """{piece: seconds} of one FIRE step's pieces, and the number of (outer) list pairs;
    ``force_inner`` and ``filter`` are the inner list of skin ``a_inner``."""

    h = p.box.to_matrix()
    n = p.n
    rmax = float(p.diameters.max()) + bf.SKIN
    nc = kc.cell_grid(h, rmax)
    xd = np.column_stack([p.positions, 0.5 * p.diameters])
    img = np.zeros((n, 3), np.int64)
    spec = np.zeros(n, np.int64)
    v = np.zeros((n, 3))
    xd, img, spec, v, perm, start, rows, nbr, gsrc, gshift, st = kfire.resort_and_build(
        xd, n, img, spec, v, np.arange(n), h, nc, 1.0, bf.SKIN, 0)
    assert st == 0
    m = nbr.shape[0]
    ng = gsrc.shape[0]
    nch = force_chunks(n)
    b = kp.chunk_bounds(start, nch)
    heads, hs_o, reach = kp.chunk_layout(start, rows, nbr, b, n, ng)
    f = np.zeros((n + ng, 3))
    fbuf = np.zeros((nch - 1, n + ng, 3))
    ref = xd[:n, :3].copy()
    one = np.ones((1, 1))
    z = np.zeros((1, 1))
    xr = xd[:n].copy()
    cap = int(1.1 * m)
    # the inner list of FIRE's default two-level list (inner skin --inner, or 0.05 if 0)
    inner = a_inner if a_inner > 0 else INNER_SKIN
    rows_i, nbr_i = np.empty_like(rows), np.empty_like(nbr)
    ranges = np.empty((nch, 2), np.int64)
    kc.filter_pairs(xd, start, rows, nbr, 1.0, inner, b, rows_i, nbr_i, ranges)
    hs_i = kp.head_splits(rows_i, ranges, heads)
    ranges_o = kp.pair_ranges(start, b)
    xu, vu, fu, fbu = xd.copy(), v.copy(), f.copy(), fbuf.copy()
    with num_threads(threads):
        fns = {
            # the outer list's pairs, as FIRE runs them (chunk heads found at the build)
            "force": lambda: kp.forces_ranges_acc(xd, spec, one, z, one, False, rows, nbr,
                                                  ranges_o, hs_o, fbuf, f, 1.0),
            # the general loop (species table, attractive well) on the same pairs
            "force_general": lambda: kp.forces_ranges_acc(xd, spec, one, z, one, False, rows,
                                                          nbr, ranges_o, hs_o, fbuf, f, -1.0),
            # the inner list's pairs, and its filtering from the outer list
            "force_inner": lambda: kp.forces_ranges_acc(xd, spec, one, z, one, False, rows_i,
                                                        nbr_i, ranges, hs_i, fbuf, f, 1.0),
            "filter": lambda: kc.filter_pairs(xd, start, rows, nbr, 1.0, inner, b, rows_i,
                                              nbr_i, ranges),
            # FIRE's filtering step: the filtering and the forces in one pass
            "filter_force": lambda: kp.forces_filter_acc(xd, spec, one, z, one, False, rows,
                                                         nbr, ranges_o, hs_o, fbuf, f, 1.0,
                                                         1.0, inner, rows_i, nbr_i, ranges,
                                                         np.empty(0, np.uint8)),
            # on copies: the passes move the particles, which would change the pairs the
            # pieces timed after them see (the filter, the inner-list forces)
            "update": lambda: kpass._update(xu, vu, fu, ref, 0.01, 1.0, 0.9, 0.1, False, 0,
                                            gsrc, gshift),
            "dots": lambda: kpass._half_kick_dots(vu, fu, fbu, 0.01, 1.0, True, gsrc,
                                                  reach),
            "rebuild": lambda: kfire.resort_and_build(xr, n, img, spec, v, perm, h, nc, 1.0,
                                                      bf.SKIN, cap),
        }
        for fn in fns.values():
            fn()
        res = {k: [] for k in fns}
        for _ in range(repeats):
            for k, fn in fns.items():
                res[k].append(best(fn, 1, max(1, (200_000 if k != "rebuild" else 20_000)
                                            // n * 10)))
    return {k: min(v) for k, v in res.items()}, m


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=bf.csv_ints, default=[4096, 32768])
    ap.add_argument("--threads", type=bf.csv_ints, default=[1, 2])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--fire-steps", type=int, default=0,
                    help="also time whole FIRE runs of this many steps")
    ap.add_argument("--tile", type=int, default=1,
                    help="repeat each configuration k x k x k times (e.g. 32768 x 27 = 884736)")
    ap.add_argument("--no-kernels", action="store_true", help="only the FIRE runs")
    ap.add_argument("--baseline", default="",
                    help="git revision whose FIRE runs are timed beside the current ones")
    ap.add_argument("--cache", default="/tmp/gg_h4")
    ap.add_argument("--inner", type=float, default=INNER_SKIN,
                    help=f"inner-list skin of the FIRE runs (default {INNER_SKIN}; 0: one list)")
    a = ap.parse_args(argv)
    tree = baseline_tree(a.baseline) if a.baseline else None
    for n in a.sizes:
        p = tile(load(n, Path(a.cache)), a.tile)
        for th in a.threads:
            m = kc.build_list(p.positions, p.diameters, p.box.to_matrix(), 1.0, bf.SKIN,
                              True)[1].shape[0]
            if a.no_kernels:
                print(f"N={p.n} thr={th} pairs={m}", flush=True)
            else:
                out, m = bench(p, th, a.repeats, a.inner)
                txt = ", ".join(f"{k} {1e3 * v:.4f} ms ({1e9 * v / m:.2f} ns/pair)"
                                for k, v in out.items())
                print(f"N={p.n} thr={th} pairs={m}: {txt}", flush=True)
            if a.fire_steps:
                with num_threads(th):
                    run_fire(kfire.fire_minimize, p, 20, inner=a.inner)
                    ts = []
                    base = []
                    for _ in range(a.repeats):
                        if tree is not None:
                            # both in fresh processes: in a process that ran other parallel
                            # work, 2-thread runs were up to 40% slower (thread placement)
                            # (the same tiled configuration: --tile passed on)
                            tl = ("--tile", str(a.tile))
                            base.append(baseline_fire_ms(tree, n, th, a.fire_steps, a.cache, tl))
                            ts.append(1e-3 * a.fire_steps * baseline_fire_ms(
                                ROOT, n, th, a.fire_steps, a.cache,
                                ("--inner", str(a.inner), *tl)))
                        else:
                            r, _ = run_fire(kfire.fire_minimize, p, a.fire_steps, inner=a.inner)
                            ts.append(r[0])
                    if tree is not None:  # rebuilds and energy of the current code
                        r, _ = run_fire(kfire.fire_minimize, p, a.fire_steps, inner=a.inner)
                ms = 1e3 * min(ts) / a.fire_steps
                if base:
                    print(f"   FIRE {a.baseline}: {a.fire_steps} steps {min(base):.3f} ms/step "
                          f"({1e6 * min(base) / m:.2f} ns/pair)", flush=True)
                print(f"   FIRE new: {a.fire_steps} steps {ms:.3f} ms/step "
                      f"({1e6 * ms / m:.2f} ns/pair), rebuilds {r[5]}, filters {r[6]}, "
                      f"energy {r[3]:.12e}, fmax {r[4]:.6e}", flush=True)


if __name__ == "__main__":
    main()
