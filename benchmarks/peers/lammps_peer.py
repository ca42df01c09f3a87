"""LAMMPS side of ``bench_fire.py``: FIRE on the benchmark problem, or forces of one configuration.

Run as a script in its own process (``bench_fire.py`` does this) so that ``LD_LIBRARY_PATH`` can
point at the mpich library of the ``lammps[mpi]`` wheel and so that ``mpiexec -n 2`` can launch it.

    python lammps_peer.py CONFIG.npz --style gran --steps 1000 --repeats 3 --json out.json
    mpiexec -n 2 python lammps_peer.py CONFIG.npz --mpi ...
    python lammps_peer.py CONFIG.npz --style lepton --forces out.npz

CONFIG.npz holds ``positions`` (N, 3) in [0, L), ``diameters`` (N,) and ``L`` (cubic box side).
The potential is U = 1/2 (s - r)^2 for r < s = (d_i + d_j)/2 (k = 1):

* ``gran``: ``pair_style gran/hooke 1.0 0 0 0 0 0`` (normal Hooke spring only, per-pair cutoff
  s + skin in the neighbour list; the granular styles tally no energy, so minimise with etol 0);
* ``lepton``: ``pair_style lepton/sphere`` with ``0.5*(radi+radj-r)^2*step(radi+radj-r)`` (exact
  energy; global cutoff max(d)).

FIRE: ``min_style fire`` (FIRE 2.0 code of Guenole 2020) set as close to classic FIRE (Bitzek 2006)
as it goes: dt 0.1, tmax 4 (dt_max 0.4), delaystep 5, dtgrow 1.1, dtshrink 0.5, alpha0 0.1,
alphashrink 0.99, integrator eulerimplicit, halfstepback no, initialdelay no. Masses are 1 (per-atom
density 6 / (pi d^3)). Skin 0.3, list rebuilt when an atom moved more than skin/2.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
import time

import numpy as np

LEPTON_EXPR = "0.5*(radi+radj-r)^2*step(radi+radj-r)"


def write_data(path: str, pos: np.ndarray, d: np.ndarray, L: float) -> None:
    """LAMMPS data file for atom_style sphere (id type diameter density x y z), mass = 1."""
    n = len(d)
    dens = 6.0 / (np.pi * d**3)
    with open(path, "w") as f:
        f.write("gelgrain benchmark configuration\n\n")
        f.write(f"{n} atoms\n1 atom types\n\n")
        f.write(f"0.0 {L!r} xlo xhi\n0.0 {L!r} ylo yhi\n0.0 {L!r} zlo zhi\n\nAtoms # sphere\n\n")
        table = np.column_stack([np.arange(1, n + 1), np.ones(n), d, dens, pos])
        np.savetxt(f, table, fmt=["%d", "%d", "%.17g", "%.17g", "%.17g", "%.17g", "%.17g"])


def setup_commands(data: str, style: str, dmax: float, skin: float) -> list[str]:
    if style == "gran":
        pair = ["pair_style gran/hooke 1.0 0.0 0.0 0.0 0.0 0", "pair_coeff * *"]
    elif style == "lepton":
        pair = [f"pair_style lepton/sphere {dmax!r}", f'pair_coeff * * "{LEPTON_EXPR}"']
    else:
        raise ValueError(f"style: got {style!r}; expected 'gran' or 'lepton'")
    return [
        "units lj", "dimension 3", "boundary p p p", "atom_style sphere",
        "atom_modify map array", f"read_data {data}", "comm_modify vel yes",
        *pair,
        f"neighbor {skin!r} bin", "neigh_modify delay 0 every 1 check yes",
        "timestep 0.1", "min_style fire",
        "min_modify integrator eulerimplicit tmax 4.0 tmin 0.02 delaystep 5 dtgrow 1.1 "
        "dtshrink 0.5 alpha0 0.1 alphashrink 0.99 halfstepback no initialdelay no",
        "thermo_style custom step pe fmax", "thermo_modify norm no", "thermo 1000000",
    ]


def parse_log(path: str) -> dict:
    """Iterations, neighbour-list builds and total half-list neighbours from a LAMMPS log."""
    out = {}
    try:
        text = open(path).read()
    except OSError:
        return out
    for key, pat in (("steps", r"Iterations, force evaluations\s*=\s*(\d+)"),
                     ("rebuilds", r"Neighbor list builds\s*=\s*(\d+)"),
                     ("list_pairs", r"Total # of neighbors\s*=\s*(\d+)")):
        m = re.findall(pat, text)
        if m:
            out[key] = int(m[-1])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config")
    ap.add_argument("--style", choices=["gran", "lepton"], default="gran")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--skin", type=float, default=0.3)
    ap.add_argument("--omp", type=int, default=0, help="OpenMP threads (-sf omp -pk omp N)")
    ap.add_argument("--mpi", action="store_true", help="use mpi4py's COMM_WORLD")
    ap.add_argument("--json", help="write timings here (rank 0)")
    ap.add_argument("--forces", help="write forces and energy of the configuration here (npz)")
    a = ap.parse_args(argv)

    from lammps import lammps

    comm = None
    rank = 0
    if a.mpi:
        from mpi4py import MPI

        comm = MPI.COMM_WORLD
        rank = comm.Get_rank()
    cfg = np.load(a.config)
    pos, d, L = cfg["positions"], cfg["diameters"], float(cfg["L"])
    tmp = tempfile.mkdtemp(prefix="gg_lmp_") if rank == 0 else None
    if comm is not None:
        tmp = comm.bcast(tmp, root=0)
    data = os.path.join(tmp, "conf.data")
    if rank == 0:
        write_data(data, pos, d, L)
    if comm is not None:
        comm.Barrier()
    cmdargs = ["-screen", "none", "-log", "none", "-nocite"]
    if a.omp:
        cmdargs += ["-sf", "omp", "-pk", "omp", str(a.omp)]
    lmp = lammps(cmdargs=cmdargs, comm=comm) if comm is not None else lammps(cmdargs=cmdargs)
    setup = setup_commands(data, a.style, float(d.max()), a.skin)

    if a.forces:
        lmp.commands_list(setup)
        lmp.command("run 0")
        n = lmp.get_natoms()
        nlocal = lmp.extract_global("nlocal")
        f = np.array(lmp.numpy.extract_atom("f")[:nlocal], copy=True)
        ids = np.array(lmp.numpy.extract_atom("id")[:nlocal], copy=True)
        if comm is not None:
            f = np.concatenate(comm.allgather(f))
            ids = np.concatenate(comm.allgather(ids))
        forces = np.zeros((n, 3))
        forces[ids - 1] = f
        pe = float(lmp.get_thermo("pe"))
        if rank == 0:
            np.savez(a.forces, forces=forces, energy=pe)
        lmp.close()
        return 0

    times, info = [], {}
    for rep in range(a.repeats):
        lmp.command("clear")
        log = os.path.join(tmp, f"rep{rep}.log")
        lmp.command(f"log {log}")
        lmp.commands_list(setup)
        if comm is not None:
            comm.Barrier()
        t0 = time.perf_counter()
        lmp.command(f"minimize 0.0 0.0 {a.steps} {100 * a.steps}")
        if comm is not None:
            comm.Barrier()
        times.append(time.perf_counter() - t0)
        lmp.command("log none")
        info = parse_log(log) if rank == 0 else {}
    lmp.close()
    if rank == 0:
        steps = info.get("steps", a.steps)
        builds = info.get("rebuilds")  # LAMMPS counts the builds after the setup one
        res = {"times_s": times, "steps": steps,
               "rebuilds": None if builds is None else builds + 1,
               "list_pairs": info.get("list_pairs"),
               "ms_per_step": 1e3 * float(np.median(times)) / max(steps, 1)}
        text = json.dumps(res)
        if a.json:
            with open(a.json, "w") as fh:
                fh.write(text)
        else:
            print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
