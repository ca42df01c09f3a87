"""JAX MD side of ``bench_fire.py``: FIRE on the benchmark problem, or forces of one configuration.

Run as a script in its own process (``bench_fire.py`` does this, with the thread count fixed by
CPU affinity and ``XLA_FLAGS`` before jax is imported):

    python jaxmd_peer.py CONFIG.npz --steps 1000 --repeats 3 --json out.json
    python jaxmd_peer.py CONFIG.npz --forces out.npz

CONFIG.npz holds ``positions`` (N, 3) in [0, L), ``diameters`` (N,) and ``L`` (cubic box side).
float64 (``jax_enable_x64``). The pair energy is written out, U = 1/2 (s - r)^2 for r < s, with
s the arithmetic mean of the per-particle diameters (``smap.pair_neighbor_list``'s default
combinator), on an ``OrderedSparse`` neighbour list (each pair once) with global cutoff max(d)
and ``dr_threshold`` = skin = 0.3 (rebuilt when an atom moved more than skin/2).
FIRE: ``minimize.fire_descent`` with the Bitzek 2006 parameters (dt 0.1, dt_max 0.4, n_min 5,
f_inc 1.1, f_dec 0.5, alpha 0.1, f_alpha 0.99), mass 1, all steps inside one jitted
``lax.fori_loop``; the list is updated every step (a cheap displacement check unless it must be
rebuilt). jax-md quirks: its FIRE dt is stored in float16-cast form (0.0999756) and |F| carries a
+1e-6 inside the square root, so its trajectory differs slightly from the other codes'.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def build(pos, d, L, skin):
    import jax.numpy as jnp
    from jax_md import partition, smap, space

    displacement, shift = space.periodic(L)
    metric = space.metric(displacement)

    def harmonic(r, sigma):
        return jnp.where(r < sigma, 0.5 * (sigma - r) ** 2, 0.0)

    energy_fn = smap.pair_neighbor_list(harmonic, metric, sigma=jnp.asarray(d))
    neighbor_fn = partition.neighbor_list(
        displacement, L, r_cutoff=float(d.max()), dr_threshold=skin,
        format=partition.OrderedSparse, capacity_multiplier=1.25)
    nbrs = neighbor_fn.allocate(jnp.asarray(pos))
    return energy_fn, shift, neighbor_fn, nbrs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--skin", type=float, default=0.3)
    ap.add_argument("--json", help="write timings here")
    ap.add_argument("--forces", help="write forces and energy of the configuration here (npz)")
    a = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    from jax_md import minimize, quantity

    cfg = np.load(a.config)
    pos, d, L = cfg["positions"], cfg["diameters"], float(cfg["L"])
    energy_fn, shift, neighbor_fn, nbrs = build(pos, d, L, a.skin)
    R0 = jnp.asarray(pos)

    if a.forces:
        f = quantity.force(energy_fn)(R0, neighbor=nbrs)
        e = energy_fn(R0, neighbor=nbrs)
        np.savez(a.forces, forces=np.asarray(f), energy=float(e))
        return 0

    init_fn, apply_fn = minimize.fire_descent(
        energy_fn, shift, dt_start=0.1, dt_max=0.4, n_min=5, f_inc=1.1, f_dec=0.5,
        alpha_start=0.1, f_alpha=0.99)

    @jax.jit
    def run(state, nbrs, n):
        def body(_, carry):
            state, nbrs, rebuilds = carry
            state = apply_fn(state, neighbor=nbrs)
            new = nbrs.update(state.position)
            moved = jnp.any(new.reference_position != nbrs.reference_position)
            return state, new, rebuilds + moved.astype(jnp.int32)
        return jax.lax.fori_loop(0, n, body, (state, nbrs, jnp.int32(0)))

    def once(nbrs, n):
        state = init_fn(R0, neighbor=nbrs)
        jax.block_until_ready(state)
        t0 = time.perf_counter()
        out = run(state, nbrs, n)
        jax.block_until_ready(out)
        return time.perf_counter() - t0, out

    once(nbrs, 10)  # compile (the step count is a traced argument: one compilation)
    times, rebuilds = [], 0
    for _ in range(a.repeats):
        for _attempt in range(5):
            dt, (_state, last, nreb) = once(nbrs, a.steps)
            if not bool(last.did_buffer_overflow):
                break
            nbrs = neighbor_fn.allocate(R0, extra_capacity=int(0.5 * nbrs.idx.shape[1]))
            once(nbrs, 10)  # new capacity: new compilation
        else:
            raise RuntimeError("jax-md neighbour list kept overflowing")
        times.append(dt)
        rebuilds = int(nreb)
    pairs = int(jnp.sum(nbrs.idx[0] < len(d)))
    res = {"times_s": times, "steps": a.steps, "rebuilds": rebuilds + 1, "list_pairs": pairs,
           "capacity": int(nbrs.idx.shape[1]),
           "ms_per_step": 1e3 * float(np.median(times)) / max(a.steps, 1)}
    text = json.dumps(res)
    if a.json:
        with open(a.json, "w") as fh:
            fh.write(text)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
