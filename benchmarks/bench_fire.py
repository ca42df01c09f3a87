"""Side-by-side FIRE benchmark: gelgrain against LAMMPS and JAX MD on the same problem.

Problem (as in ``shared/research/PEER_BENCHMARKS.md``): N spheres with diameters d ~ N(1, 0.2)
redrawn outside [0.5, 1.5], a cubic periodic box with packing fraction exactly 0.66, harmonic
repulsion U = 1/2 (s - r)^2 for r < s = (d_i + d_j)/2 (k = 1, no attraction), float64, FIRE with
mass 1, dt 0.1, dt_max 0.4, neighbour skin 0.3. Every code starts from the same "relaxed"
configuration (random positions taken through 5000 gelgrain FIRE steps) and runs 1000 FIRE steps
with the stopping criteria switched off; the time per step is the median of ``--repeats`` runs.

``ns/pair`` divides the step time by the code's own neighbour-list pairs (each pair once) at the
start: gelgrain and LAMMPS gran/hooke list r < s + skin (per-pair cutoff), lepton/sphere and
JAX MD r < max(d) + skin (global cutoff, about 2.2x as many pairs). ``speed-up`` is LAMMPS
gran/hooke on 1 thread over the row's time per step (> 1: faster than LAMMPS).

gelgrain's force loop runs over a second, shorter list by default (``fire(inner_skin=0.05)``:
the pairs of the skin-0.3 list closer than cutoff + 0.05, filtered again from it when the
particles moved that much; 31% fewer pairs here). Its ``ns/pair`` still divides by the skin-0.3
pairs, the same count as LAMMPS's, so it is the time per step in per-pair units; the row
"gelgrain FIRE, one list" (``inner_skin=0``) is the force loop over all of them.

Every code, gelgrain too, runs in subprocesses (``benchmarks/peers/``, a fresh process per
row: timed in one long-lived process, gelgrain's 2-thread rows were up to 40% slower after other
parallel work there), with the environment it needs
(``LD_LIBRARY_PATH=<venv>/lib`` for the mpich library of ``lammps[mpi]``; CPU affinity and XLA
flags for JAX's thread count). A peer that is not installed gets a "not installed" row. Before
timing, every peer's forces (and energy, where it has one) on a small configuration are compared
with gelgrain's; the table footnote gives the largest relative difference.

Usage::

    python benchmarks/bench_fire.py                      # N = 4096, 32768; 1 and 2 threads
    python benchmarks/bench_fire.py --large              # also N = 262144
    python benchmarks/bench_fire.py --sizes 4096 --peers gelgrain,lammps --out results.md

Install the peers with ``pip install -e ".[bench]"`` (lammps[mpi], mpi4py, jax, jax-md).
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import importlib.util
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import gelgrain
from gelgrain import potentials
from gelgrain.io.gsd import read_packing
from gelgrain.minimize import INNER_SKIN, fire
from gelgrain.neighbors import NeighborList

HERE = Path(__file__).resolve().parent
PEERS = HERE / "peers"
PHI = 0.66
SKIN = 0.3
RELAX_STEPS = 5000
POT = gelgrain.Harmonic(k_att=0.0)
PACK_TARGET_S = {10_000: 5.0, 100_000: 60.0}


# ------------------------------------------------------------------------------ the problem
def make_problem(n: int, seed: int = 0) -> gelgrain.Packing:
    """Random positions, d ~ N(1, 0.2) redrawn outside [0.5, 1.5], cube at phi = 0.66 exactly."""
    rng = np.random.default_rng(seed)
    d = rng.normal(1.0, 0.2, n)
    bad = (d < 0.5) | (d > 1.5)
    while bad.any():
        d[bad] = rng.normal(1.0, 0.2, int(bad.sum()))
        bad = (d < 0.5) | (d > 1.5)
    L = (np.pi / 6.0 * np.sum(d**3) / PHI) ** (1.0 / 3.0)
    pos = rng.random((n, 3)) * L
    return gelgrain.Packing(gelgrain.Box.cube(L), pos, d)


def relaxed(n: int, seed: int = 0, steps: int = RELAX_STEPS) -> gelgrain.Packing:
    """The "relaxed" start: the random configuration after ``steps`` classic FIRE steps."""
    p, _ = fire(make_problem(n, seed), POT, ftol=0.0, max_steps=steps, variant="fire", skin=SKIN)
    return p


def save_config(p: gelgrain.Packing, path: Path) -> None:
    """npz for the peers: positions in [0, L), diameters, L."""
    L = float(p.box.Lx)
    x = np.mod(p.positions, L)
    x[x >= L] = 0.0
    np.savez(path, positions=x, diameters=p.diameters, L=L)


def list_pairs(p: gelgrain.Packing) -> tuple[int, int]:
    """(per-pair-cutoff pairs r < s + skin, global-cutoff pairs r < max d + skin), each once."""
    per_pair = NeighborList.build(p, factor=1.0, skin=SKIN, half=True).num_pairs
    from scipy.spatial import cKDTree

    L = float(p.box.Lx)
    x = np.mod(p.positions, L)
    x[x >= L] = 0.0
    tree = cKDTree(x, boxsize=L)
    glob = (int(tree.count_neighbors(tree, float(p.diameters.max()) + SKIN)) - p.n) // 2
    return per_pair, glob


# ------------------------------------------------------------------------------ peers
def venv_env(omp: int = 1) -> dict:
    env = dict(os.environ)
    lib = str(Path(sys.prefix) / "lib")
    env["LD_LIBRARY_PATH"] = lib + (":" + env["LD_LIBRARY_PATH"] if env.get("LD_LIBRARY_PATH")
                                    else "")
    env["OMP_NUM_THREADS"] = str(omp)
    env["PATH"] = str(Path(sys.prefix) / "bin") + os.pathsep + env.get("PATH", "")
    return env


def have(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def mpiexec() -> str | None:
    return shutil.which("mpiexec", path=str(Path(sys.prefix) / "bin")) or shutil.which("mpiexec")


def run_peer(cmd: list[str], env: dict, timeout: float, cpus=None) -> dict:
    """Run a peer script that writes JSON to the path after ``--json``; return it or an error."""
    if "--json" in cmd:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(cmd[cmd.index("--json") + 1])
    pre = None
    if cpus is not None:
        def pre():
            os.sched_setaffinity(0, cpus)
    try:
        r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout,
                           preexec_fn=pre)
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout:.0f} s"}
    if r.returncode != 0:
        lines = (r.stderr or r.stdout).strip().splitlines() or ["?"]
        return {"error": f"failed (rc {r.returncode}): {lines[-1][:120]}"}
    out = cmd[cmd.index("--json") + 1] if "--json" in cmd else None
    if out:
        with open(out) as fh:
            return json.load(fh)
    return {}


def jax_env(threads: int) -> dict:
    env = venv_env(threads)
    env["JAX_PLATFORMS"] = "cpu"
    env["TF_CPP_MIN_LOG_LEVEL"] = "3"
    if threads == 1:
        env["XLA_FLAGS"] = ("--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1 "
                            + env.get("XLA_FLAGS", "")).strip()
    return env


def pin(threads: int):
    """CPU set of ``threads`` CPUs from the ones this process may use (None: leave as is)."""
    cpus = sorted(os.sched_getaffinity(0))
    return None if threads >= len(cpus) else set(cpus[:threads])


# ------------------------------------------------------------------------------ force check
def check_forces(peers: set[str], work: Path, timeout: float) -> list[str]:
    """Largest relative force (and energy) difference of each peer against gelgrain."""
    p, _ = fire(make_problem(1000, seed=7), POT, ftol=0.0, max_steps=100, variant="fire",
                skin=SKIN)
    cfg = work / "forcecheck.npz"
    save_config(p, cfg)
    e_ref, f_ref = potentials.energy_and_forces(p, POT)
    fscale = np.abs(f_ref).max()
    jobs = []
    if "lammps" in peers and have("lammps"):
        for style, name in (("gran", "LAMMPS gran/hooke"), ("lepton", "LAMMPS lepton/sphere")):
            out = work / f"forces_{style}.npz"
            jobs.append((name, [sys.executable, str(PEERS / "lammps_peer.py"), str(cfg),
                                "--style", style, "--forces", str(out)], venv_env(1), out, True))
    if "jaxmd" in peers and have("jax_md"):
        out = work / "forces_jaxmd.npz"
        jobs.append(("JAX MD", [sys.executable, str(PEERS / "jaxmd_peer.py"), str(cfg),
                                "--forces", str(out)], jax_env(2), out, True))
    notes = []
    for name, cmd, env, out, has_e in jobs:
        r = run_peer(cmd, env, timeout)
        if "error" in r or not out.exists():
            notes.append(f"{name}: force check {r.get('error', 'no output')}")
            continue
        got = np.load(out)
        df = float(np.abs(got["forces"] - f_ref).max() / fscale)
        e = float(got["energy"])
        if name.endswith("gran/hooke"):
            etxt = "no energy (granular styles tally none)"
        else:
            etxt = f"energy rel. diff {abs(e - e_ref) / abs(e_ref):.1e}" if has_e else ""
        notes.append(f"{name}: max |dF| / max |F| = {df:.1e}, {etxt}")
    return notes


# ------------------------------------------------------------------------------ timings
def fmt(x, spec=".3g"):
    return "-" if x is None else format(x, spec)


def bench_size(n, args, work, rows, log):
    t0 = time.perf_counter()
    p = relaxed(n, seed=args.seed)
    cfg = work / f"relaxed_{n}.npz"
    save_config(p, cfg)
    pp, gp = list_pairs(p)
    log(f"N = {n}: relaxed start in {time.perf_counter() - t0:.1f} s; list pairs {pp} "
        f"(per-pair cutoff), {gp} (global cutoff)")
    steps, reps, tmo = args.steps, args.repeats, args.timeout
    ncpu = len(os.sched_getaffinity(0))

    def add(code, threads, res, pairs):
        rows.append({"N": n, "code": code, "threads": threads, "pairs": pairs, **res})
        ms = res.get("ms_per_step")
        log(f"  {code:32s} {threads:>6s}  " + (f"{ms:.4g} ms/step" if ms else res.get("error",
                                                                                    "")))

    lmp_base = [sys.executable, str(PEERS / "lammps_peer.py"), str(cfg), "--steps", str(steps),
                "--repeats", str(reps), "--skin", str(SKIN)]
    jax_base = [sys.executable, str(PEERS / "jaxmd_peer.py"), str(cfg), "--steps", str(steps),
                "--repeats", str(reps), "--skin", str(SKIN)]
    for t in args.threads:
        if t > ncpu:
            log(f"  skipping {t} threads: only {ncpu} CPUs available")
            continue
        tt = str(t)
        if "gelgrain" in args.peers:
            for v in args.variants:
                for inner in args.inner:
                    name = "gelgrain FIRE" if v == "fire" else "gelgrain FIRE 2.0"
                    if inner != INNER_SKIN:
                        one = inner <= 0 or inner >= SKIN  # fire() runs one list then
                        name += ", one list" if one else f", inner skin {inner:g}"
                    add(name, tt, run_peer(
                        [sys.executable, str(PEERS / "gelgrain_peer.py"), str(cfg), "--threads",
                         tt, "--variant", v, "--steps", str(steps), "--repeats", str(reps),
                         "--skin", str(SKIN), "--inner", str(inner), "--json",
                         str(work / "r.json")], dict(os.environ), tmo), pp)
        if "lammps" in args.peers:
            if not have("lammps"):
                add("LAMMPS gran/hooke", tt, {"error": "not installed"}, pp)
            elif t == 1:
                if "gran" in args.lammps_runs:
                    add("LAMMPS gran/hooke", "1", run_peer(
                        [*lmp_base, "--style", "gran", "--json", str(work / "r.json")],
                        venv_env(1), tmo), pp)
                if "lepton" in args.lammps_runs:
                    add("LAMMPS lepton/sphere", "1", run_peer(
                        [*lmp_base, "--style", "lepton", "--json", str(work / "r.json")],
                        venv_env(1), tmo), gp)
            else:
                if "omp" in args.lammps_runs:
                    add("LAMMPS gran/hooke", f"omp {t}", run_peer(
                        [*lmp_base, "--style", "gran", "--omp", tt, "--json",
                         str(work / "r.json")], venv_env(t), tmo), pp)
                mpi = mpiexec()
                if "mpi" in args.lammps_runs and mpi and have("mpi4py"):
                    add("LAMMPS gran/hooke", f"mpi {t}", run_peer(
                        [mpi, "-n", tt, *lmp_base, "--style", "gran", "--mpi",
                         "--json", str(work / "r.json")], venv_env(1), tmo), pp)
                elif "mpi" in args.lammps_runs:
                    add("LAMMPS gran/hooke", f"mpi {t}", {"error": "mpiexec/mpi4py missing"}, pp)
        if "jaxmd" in args.peers:
            if not (have("jax") and have("jax_md")):
                add("JAX MD f64", tt, {"error": "not installed"}, gp)
            else:
                add("JAX MD f64", tt, run_peer([*jax_base, "--json", str(work / "r.json")],
                                               jax_env(t), tmo, cpus=pin(t)), gp)


def perf_table(rows) -> str:
    ref = {r["N"]: r["ms_per_step"] for r in rows
           if r["code"] == "LAMMPS gran/hooke" and r["threads"] == "1" and "ms_per_step" in r}
    out = ["| N | code | threads | ms/step | ns/pair | list pairs | rebuilds/1000 steps | "
           "speed-up vs LAMMPS gran/hooke 1 thr |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ms = r.get("ms_per_step")
        if ms is None:
            out.append(f"| {r['N']} | {r['code']} | {r['threads']} | {r.get('error')} | | | | |")
            continue
        ns = 1e6 * ms / r["pairs"] if r.get("pairs") else None
        per = 1000.0 / max(r.get("steps", 1), 1)
        reb = fmt(None if r.get("rebuilds") is None else per * r["rebuilds"], ".0f")
        if r.get("filters"):
            reb += f" (+ {per * r['filters']:.0f} filterings)"
        sp = ref[r["N"]] / ms if r["N"] in ref else None
        out.append(f"| {r['N']} | {r['code']} | {r['threads']} | {ms:.4g} | {fmt(ns, '.3g')} | "
                   f"{r['pairs']} | {reb} | {fmt(sp, '.2f')} |")
    return "\n".join(out)


# ------------------------------------------------------------------------------ protocols
def bench_protocols(args, log) -> list[dict]:
    out = []
    for n in args.protocol_sizes:
        for t in args.threads:
            if t > len(os.sched_getaffinity(0)):
                continue
            with tempfile.TemporaryDirectory(prefix="gg_prot_") as tmp:
                m = run_peer([sys.executable, str(PEERS / "gelgrain_peer.py"), "--protocol",
                              str(n), "--threads", str(t), "--json", f"{tmp}/r.json"],
                             dict(os.environ), args.timeout)  # a fresh process, as FIRE's rows
            row = {"what": f"paper_protocol({n}, seed=1)", "threads": str(t), **m}
            out.append(row)
            dt = m.get("time_s", float("nan"))
            log(f"  paper_protocol N = {n}, {t} thr: {m.get('steps')} steps, {dt:.2f} s "
                + m.get("error", ""))
    if args.pack_sizes:
        with tempfile.TemporaryDirectory(prefix="gg_pack_") as tmp:
            cmd = [sys.executable, "-m", "gelgrain.cli", "pack", "--seed", "1", "--quiet"]
            subprocess.run([*cmd, "--n", "500", "--out", f"{tmp}/w.gsd"], check=True,
                           capture_output=True)  # warm-up: numba's cache is hot afterwards
            for n in args.pack_sizes:
                t0 = time.perf_counter()
                try:
                    r = subprocess.run([*cmd, "--n", str(n), "--out", f"{tmp}/p{n}.gsd"],
                                       capture_output=True, text=True, timeout=args.timeout)
                except subprocess.TimeoutExpired:
                    r = subprocess.CompletedProcess(cmd, -9, "", "timed out")
                dt = time.perf_counter() - t0
                row = {"what": f"`gelgrain pack --n {n}` (whole process)",
                       "threads": str(len(os.sched_getaffinity(0))), "time_s": dt,
                       "target_s": PACK_TARGET_S.get(n)}
                if r.returncode == 0:
                    m = read_packing(f"{tmp}/p{n}.gsd").metadata
                    row.update(steps=m.get("steps"), stages=m.get("stages"), phi=m.get("phi"),
                               energy=m.get("energy"))
                else:
                    last = (r.stderr.strip().splitlines() or [""])[-1][:120]
                    row["error"] = f"failed (rc {r.returncode}) after {dt:.0f} s {last}".strip()
                out.append(row)
                log(f"  gelgrain pack N = {n}: {dt:.2f} s")
    return out


def protocol_table(rows) -> str:
    out = ["| run | threads | FIRE steps | stages | time (s) | target (s) | phi | energy |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            out.append(f"| {r['what']} | {r['threads']} | {r['error']} | | | | | |")
            continue
        out.append(f"| {r['what']} | {r['threads']} | {r.get('steps', '-')} | "
                   f"{r.get('stages', '-')} | {r['time_s']:.2f} | {fmt(r.get('target_s'), 'g')} | "
                   f"{fmt(r.get('phi'), '.5f')} | {fmt(r.get('energy'), '.2e')} |")
    return "\n".join(out)


# ------------------------------------------------------------------------------ main
def machine() -> str:
    cpu = platform.processor() or "?"
    with contextlib.suppress(OSError):
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    return f"{cpu}, {len(os.sched_getaffinity(0))} CPUs usable"


def csv_ints(s: str) -> list[int]:
    return [int(x) for x in s.split(",") if x.strip()]


LAMMPS_RUNS = ("gran", "lepton", "omp", "mpi")


def csv_set(s: str) -> set[str]:
    """``--lammps-runs``: a comma-separated subset of LAMMPS_RUNS."""
    got = {x.strip() for x in s.split(",") if x.strip()}
    if not got <= set(LAMMPS_RUNS):
        raise argparse.ArgumentTypeError(
            f"got {sorted(got - set(LAMMPS_RUNS))}; expected a subset of {list(LAMMPS_RUNS)}")
    return got


def parse(argv=None):
    ap = argparse.ArgumentParser(description="FIRE benchmark: gelgrain vs LAMMPS vs JAX MD.")
    ap.add_argument("--sizes", type=csv_ints, default=None,
                    help="comma-separated N (default 4096,32768; with --large also 262144)")
    ap.add_argument("--threads", type=csv_ints, default=[1, 2], help="thread counts (1,2)")
    ap.add_argument("--peers", default="gelgrain,lammps,jaxmd",
                    help="comma-separated subset of gelgrain,lammps,jaxmd")
    ap.add_argument("--lammps-runs", type=csv_set, default=set(LAMMPS_RUNS),
                    help="LAMMPS runs among gran (gran/hooke, 1 thread), lepton (lepton/sphere, "
                         "1 thread), omp and mpi (gran/hooke on 2+ threads); default all")
    ap.add_argument("--variants", default="fire,fire2",
                    help="gelgrain FIRE variants to time (fire,fire2)")
    ap.add_argument("--inner", default=f"{INNER_SKIN},0",
                    help=f"gelgrain inner-list skins to time (default {INNER_SKIN},0: the "
                         "default two-level list and one list)")
    ap.add_argument("--steps", type=int, default=1000, help="FIRE steps per timed run (1000)")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs, median taken (3)")
    ap.add_argument("--large", action="store_true", help="add N = 262144")
    ap.add_argument("--protocol-sizes", type=csv_ints, default=None,
                    help="N for paper_protocol, each in a fresh process (default: 4096, "
                         "32768 if in --sizes; '' or 0 for none)")
    ap.add_argument("--pack-sizes", type=csv_ints, default=[10_000, 100_000],
                    help="N for the whole `gelgrain pack` process (10000,100000; '' or 0 for "
                         "none)")
    ap.add_argument("--no-force-check", action="store_true")
    ap.add_argument("--seed", type=int, default=0, help="seed of the benchmark configuration")
    ap.add_argument("--timeout", type=float, default=1800.0, help="per peer run [s]")
    ap.add_argument("--out", help="also write the tables (markdown) to this file")
    a = ap.parse_args(argv)
    if a.sizes is None:
        a.sizes = [4096, 32768] + ([262144] if a.large else [])
    elif a.large and 262144 not in a.sizes:
        a.sizes.append(262144)
    if a.protocol_sizes is None:
        a.protocol_sizes = [n for n in a.sizes if n <= 32768]
    # 0 stands for "none" as well as an empty list
    a.protocol_sizes = [n for n in a.protocol_sizes if n != 0]
    a.pack_sizes = [n for n in a.pack_sizes if n != 0]
    for name in ("sizes", "protocol_sizes", "pack_sizes"):
        if any(n < 2 for n in getattr(a, name)):
            ap.error(f"--{name.replace('_', '-')}: {getattr(a, name)}; expected N >= 2 "
                     "(or 0 for none where allowed)")
    a.peers = {x.strip() for x in a.peers.split(",") if x.strip()}
    bad = a.peers - {"gelgrain", "lammps", "jaxmd"}
    if bad:
        ap.error(f"--peers: unknown {sorted(bad)}; expected gelgrain, lammps, jaxmd")
    a.variants = [v.strip() for v in a.variants.split(",") if v.strip()]
    if set(a.variants) - {"fire", "fire2"}:
        ap.error(f"--variants: got {a.variants}; expected fire and/or fire2")
    try:
        a.inner = [float(x) for x in a.inner.split(",") if x.strip()]
    except ValueError:
        ap.error(f"--inner: got {a.inner!r}; expected comma-separated skins (0: one list)")
    if not a.inner or min(a.inner) < 0:
        ap.error(f"--inner: got {a.inner}; expected skins >= 0")
    if a.steps < 1 or a.repeats < 1:
        ap.error("--steps and --repeats must be >= 1")
    return a


def main(argv=None) -> int:
    args = parse(argv)
    t_start = time.perf_counter()
    load0 = os.getloadavg()

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="gg_bench_") as tmp:
        work = Path(tmp)
        notes = [] if args.no_force_check else check_forces(args.peers, work, args.timeout)
        if not args.no_force_check and not notes:
            notes = ["no peer installed to compare with"]
        for note in notes:
            log("force check: " + note)
        for n in args.sizes:
            bench_size(n, args, work, rows, log)
    prot = bench_protocols(args, log) if "gelgrain" in args.peers else []
    load1 = os.getloadavg()

    head = (f"gelgrain {gelgrain.__version__}, Python {platform.python_version()}, "
            f"numpy {np.__version__}; {machine()}; "
            f"{datetime.datetime.now().isoformat(timespec='seconds')}; load average "
            f"{load0[0]:.2f} at start, {load1[0]:.2f} at end; "
            f"{time.perf_counter() - t_start:.0f} s in all")
    text = "\n".join([
        "## FIRE step (relaxed start, phi = 0.66, skin 0.3)", "", head, "",
        perf_table(rows), "",
        f"{args.steps} FIRE steps per run, median of {args.repeats}. Force check on N = 1000 "
        "(against gelgrain.potentials.energy_and_forces):",
        *[f"- {nt}" for nt in notes], "",
        *(["## Packing protocol (paper: phi0 = 0.645, shrink until E < 1e-3)", "",
           protocol_table(prot), ""] if prot else []),
    ])
    print(text)
    if args.out:
        from gelgrain.io.atomic import atomic_write

        with atomic_write(args.out) as tmp:
            Path(tmp).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
