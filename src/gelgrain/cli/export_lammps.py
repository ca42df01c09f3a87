"""``gelgrain export-lammps PACKING.gsd DIR``: LAMMPS data file + input deck of the exact model.

Runs one system larger than a machine in LAMMPS with MPI domain decomposition::

    gelgrain export-lammps packing.gsd lmp/ --k-att 0.1 --rc 1.05
    cd lmp && LD_LIBRARY_PATH=$VIRTUAL_ENV/lib mpirun -np 8 lmp -in in.minimize.lmp

(see :mod:`gelgrain.io.lammps`). With ``--granular`` it writes the frictional model instead
(``pair gran/hooke/history``, ``gran/hertz/history`` with ``--normal hertz``, or ``pair
granular`` with rolling or twisting resistance; ``fix nve/sphere``, ``fix wall/gran`` floor;
see :mod:`gelgrain.io.lammps_granular`) of a granular state (the GSD of ``gelgrain repose``)
or a packing at rest::

    gelgrain export-lammps heap_mu0.5_roll0_seed1.gsd lmp/ --granular --steps 10000
    cd lmp && LD_LIBRARY_PATH=$VIRTUAL_ENV/lib lmp -in in.granular.lmp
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
    g = p.add_argument_group("frictional model (--granular)")
    g.add_argument("--granular", action="store_true",
                   help="write DIR/grains.data (atom_style sphere, velocities and spins) and "
                        "DIR/in.granular.lmp (gran/hooke/history, nve/sphere, gravity, "
                        "wall/gran floor) instead: the run gelgrain.granular.run makes with "
                        "HookeHistory(kn=--k, kt=2/7 kn, gamma_n, gamma_t=gamma_n/2, mu=--mu, "
                        "floor_tangential='lammps_contact_radius'); with --k-roll, "
                        "--gamma-roll, --k-twist, --gamma-twist or --twisting marshall the "
                        "pair granular deck of HookeHistory(..., tangential='linear_history', "
                        "contact_torque=True) instead")
    g.add_argument("--mu", type=float, default=0.5, help="Coulomb friction (default 0.5)")
    g.add_argument("--normal", choices=("hooke", "hertz"), default="hooke",
                   help="normal contact: hooke (gran/hooke/history) or hertz "
                        "(gran/hertz/history: forces times sqrt(delta R_eff); needs --gamma-n)")
    for name, what, unit in (("roll", "rolling", "energy/length^2, force time/length"),
                             ("twist", "twisting", "energy/rad, energy time")):
        g.add_argument(f"--k-{name}", type=float, default=0.0,
                       help=f"{what} resistance spring (sds; default 0: off)")
        g.add_argument(f"--gamma-{name}", type=float, default=0.0,
                       help=f"{what} resistance dashpot (sds; default 0) [{unit}]")
        g.add_argument(f"--mu-{name}", type=float, default=0.0,
                       help=f"{what} resistance cap over |F_n| (default 0)")
    g.add_argument("--twisting", choices=("sds", "marshall"), default="sds",
                   help="twisting model: sds (--k-twist, --gamma-twist, --mu-twist) or "
                        "marshall (from the tangential law and the contact radius)")
    g.add_argument("--restitution", type=float, default=0.5,
                   help="normal restitution of two grains of the mean size, converted to one "
                        "gamma_n for every pair and the floor (default 0.5)")
    g.add_argument("--gamma-n", type=float, default=None,
                   help="normal damping rate [1/time] instead of --restitution")
    g.add_argument("--density", type=float, default=1.0,
                   help="grain density of a packing input (default 1)")
    g.add_argument("--dt", type=float, default=0.02,
                   help="time step (default 0.02; at most t_c / 10)")
    g.add_argument("--steps", type=int, default=1000, help="steps to run (default 1000)")
    g.add_argument("--gravity", type=float, default=0.0,
                   help="g along -z (default 0; a repose heap's file: its own)")
    g.add_argument("--floor", type=float, default=None,
                   help="z of the frictional floor (default: the file's, from gelgrain "
                        "repose; else none)")
    p.set_defaults(func=run)


def _granular(args) -> int:
    from pathlib import Path

    import numpy as np

    from ..granular import (
        GranularState,
        HookeHistory,
        TimeStepError,
        contact_forces,
        contact_time,
        gamma_from_restitution,
    )
    from ..io.granular_gsd import read_granular_state
    from ..io.gsd import read_packing
    from ..io.lammps_granular import export_granular

    if args.steps < 0:
        raise ValueError(f"--steps: got {args.steps}; expected >= 0")
    path = Path(args.packing)
    meta = {}
    try:
        state, meta = read_granular_state(path, frame=args.frame, with_metadata=True)
    except ValueError as exc:
        if "holds no granular state" not in str(exc):
            raise
        state = GranularState.from_packing(read_packing(path, frame=args.frame),
                                           density=args.density)
    hertz = args.normal == "hertz"
    for name in ("k_roll", "gamma_roll", "mu_roll", "k_twist", "gamma_twist", "mu_twist"):
        if getattr(args, name) < 0:
            raise ValueError(f"--{name.replace('_', '-')}: got {getattr(args, name):g}; "
                             "expected >= 0")
    resist = (args.k_roll > 0 or args.gamma_roll > 0 or args.k_twist > 0
              or args.gamma_twist > 0 or args.twisting == "marshall")
    if hertz and resist:
        raise ValueError("--normal: got hertz with rolling or twisting resistance; the pair "
                         "granular deck they need is written for the Hooke normal only")
    if args.gamma_n is not None:
        gn = args.gamma_n
    elif hertz:
        raise ValueError("--gamma-n: missing with --normal hertz; expected a damping rate (a "
                         "Hertz contact's restitution depends on the impact speed)")
    else:
        m = float(np.mean(state.masses)) if state.n else 1.0
        gn = gamma_from_restitution(args.restitution, args.k, 0.5 * m)
    extra = {}
    if resist:
        extra = dict(tangential="linear_history", contact_torque=True, k_roll=args.k_roll,
                     gamma_roll=args.gamma_roll, mu_roll=args.mu_roll, k_twist=args.k_twist,
                     gamma_twist=args.gamma_twist, mu_twist=args.mu_twist,
                     twisting=args.twisting)
    model = HookeHistory(kn=args.k, gamma_n=gn, mu=args.mu, normal=args.normal,
                         floor_tangential="hooke" if resist else "lammps_contact_radius",
                         **extra)
    floor = args.floor if args.floor is not None else meta.get("floor")
    gravity = args.gravity if args.gravity or "gravity" not in meta else float(meta["gravity"])
    # a gelgrain run's checks, before writing: the grains above the floor, the time step
    # against the shortest contact (two of the lightest grains; Hertz: the run's own check)
    if floor is not None and state.n and state.positions[:, 2].min() < floor:
        raise ValueError(f"--floor: got {floor:g}, above the lowest grain (z = "
                         f"{state.positions[:, 2].min():.4g}); expected the grains above it")
    if hertz:
        if not args.dt > 0:
            raise ValueError(f"--dt: got {args.dt:g}; expected > 0")
        try:
            contact_forces(state, model, dt=args.dt, gravity=(0.0, 0.0, -gravity),
                           floor=floor)
        except TimeStepError as exc:
            raise ValueError(f"--{exc}") from exc  # "dt: got ..." of the run's check
    else:
        m_min = float(state.masses.min()) if state.n else 1.0
        tc = contact_time(args.k, gn, 0.5 * m_min)
        if not 0 < args.dt <= tc / 10:
            raise ValueError(f"--dt: got {args.dt:g}; expected 0 < dt <= t_c / 10 = "
                             f"{tc / 10:.4g}")
    paths = export_granular(state, args.directory, model, dt=args.dt, n_steps=args.steps,
                            gravity=gravity, floor=floor, skin=args.skin)
    print(f"wrote {paths['data']}, {paths['input']}: N = {state.n}, {args.normal}, "
          f"mu = {args.mu:g}, "
          f"gamma_n = {gn:.6g}, g = {gravity:g}, floor = {floor}, {args.steps} steps of "
          f"{args.dt:g}")
    print(f"run: cd {args.directory} && LD_LIBRARY_PATH=$VIRTUAL_ENV/lib lmp -in in.granular.lmp")
    return 0


def run(args) -> int:
    if args.granular:
        return _granular(args)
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
