"""``gelgrain export-lammps PACKING.gsd DIR``: LAMMPS data file + input deck of the exact model.

Runs one system larger than a machine in LAMMPS with MPI domain decomposition::

    gelgrain export-lammps packing.gsd lmp/ --k-att 0.1 --rc 1.05
    cd lmp && LD_LIBRARY_PATH=$VIRTUAL_ENV/lib mpirun -np 8 lmp -in in.minimize.lmp

(see :mod:`gelgrain.io.lammps`).
"""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser(
        "export-lammps", help="write a LAMMPS data file and input deck (exact model)",
        description="Write DIR/packing.data (atom_style sphere), DIR/model.lmp (pair_style "
                    "lepton/sphere: harmonic repulsion + coated-coated well) and "
                    "DIR/in.minimize.lmp (min_style fire). Run: cd DIR && "
                    "LD_LIBRARY_PATH=$VIRTUAL_ENV/lib mpirun -np 8 lmp -in in.minimize.lmp")
    p.add_argument("packing", help="input GSD file")
    p.add_argument("directory", help="output directory (created if missing)")
    p.add_argument("--frame", type=int, default=-1, help="GSD frame to export (default last)")
    p.add_argument("--k", type=float, default=1.0, help="repulsive stiffness (default 1)")
    p.add_argument("--k-att", type=float, default=0.1,
                   help="coated-coated well stiffness (default 0.1)")
    p.add_argument("--rc", type=float, default=1.05,
                   help="well range as a multiple of (d_i + d_j)/2 (default 1.05)")
    p.add_argument("--shift-well", action="store_true",
                   help="subtract the well energy at r_c (continuous energy, same forces)")
    p.add_argument("--ftol", type=float, default=1e-10,
                   help="FIRE stop: max |F_i| < ftol (default 1e-10)")
    p.add_argument("--maxiter", type=int, default=1_000_000,
                   help="most FIRE iterations (default 1000000)")
    p.add_argument("--skin", type=float, default=0.3, help="neighbour skin (default 0.3)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..io.gsd import read_packing
    from ..io.lammps import export_lammps
    from ..potentials import Harmonic
    from . import _checks as ck
    from ._checks import check_output_dir, note_replaced_run

    ck.model_values(args)
    ck.positive_int(args.maxiter, "--maxiter")
    check_output_dir(args.directory, "DIRECTORY", inputs=[args.packing])
    note_replaced_run(args.directory, "packing.data")
    pk = read_packing(args.packing, frame=args.frame)
    pot = Harmonic(k=args.k, k_att=args.k_att, rc=args.rc, shift_well=args.shift_well)
    paths = export_lammps(pk, args.directory, pot, ftol=args.ftol, maxiter=args.maxiter,
                          skin=args.skin)
    n_coated = int(pk.coated.sum())
    print(f"wrote {', '.join(str(v) for v in paths.values())}: N = {pk.n} "
          f"({n_coated} coated), types {', '.join(f'{i + 1}={t}' for i, t in enumerate(pk.types))}")
    print(f"run: cd {args.directory} && LD_LIBRARY_PATH=$VIRTUAL_ENV/lib mpirun -np 8 "
          "lmp -in in.minimize.lmp")
    return 0
