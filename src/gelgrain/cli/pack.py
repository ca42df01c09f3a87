"""``gelgrain pack``: build a random close packing and write it as GSD."""

from __future__ import annotations

import json
import time


def add_parser(sub):
    p = sub.add_parser("pack", help="generate a random close packing (GSD output)",
                       description="Generate a polydisperse soft-sphere random close packing.")
    p.add_argument("--n", type=int, default=10000, help="number of grains (default 10000)")
    p.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    p.add_argument("--out", default="packing.gsd", help="output GSD file (default packing.gsd)")
    p.add_argument("--distribution", choices=["gaussian", "mono", "bidisperse"], default="gaussian")
    p.add_argument("--polydispersity", type=float, default=0.2,
                   help="std/mean of the Gaussian diameters (default 0.2)")
    p.add_argument("--protocol", choices=["paper", "bisection"], default="paper")
    p.add_argument("--phi0", type=float, default=0.645,
                   help="initial packing fraction of the paper protocol (default 0.645)")
    p.add_argument("--energy-tol", type=float, default=1e-3,
                   help="paper protocol: target total energy (default 1e-3)")
    p.add_argument("--variant", choices=["fire", "fire2"], default="fire",
                   help="FIRE variant: fire (Bitzek 2006, default) or fire2 (Guenole 2020)")
    p.add_argument("--checkpoint", default=None, metavar="GSD",
                   help="paper protocol: checkpoint file; rerunning the same command after a "
                        "crash resumes from it (removed at the end)")
    p.add_argument("--checkpoint-every", type=int, default=5000,
                   help="FIRE steps between checkpoints (default 5000)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..io.gsd import write_packing
    from ..protocols import bisection_protocol, paper_protocol
    from ..resources import check_memory
    from . import _checks as ck
    from ._checks import check_output_file, note_replaced

    ck.nonnegative_int(args.seed, "--seed")
    ck.positive_int(args.checkpoint_every, "--checkpoint-every")
    ck.positive(args.energy_tol, "--energy-tol", "an energy > 0")
    if not 0 < args.phi0 < 1:
        raise ValueError(f"--phi0: got {args.phi0!r}; expected a packing fraction in (0, 1)")
    if not 0 <= args.polydispersity < 1:
        raise ValueError(f"--polydispersity: got {args.polydispersity!r}; expected a ratio "
                         "std/mean in [0, 1)")
    check_output_file(args.out, "--out")
    check_memory("pack", args.n)
    if args.checkpoint is not None:
        check_output_file(args.checkpoint, "--checkpoint", inputs=[args.out])
    t0 = time.perf_counter()
    progress = None
    if not args.quiet:
        def progress(stage, phi, e):
            print(f"  stage {stage:3d}  phi = {phi:.5f}  E = {e:.3e}", flush=True)
    if args.protocol == "paper":
        pk = paper_protocol(args.n, distribution=args.distribution,
                            polydispersity=args.polydispersity, phi0=args.phi0,
                            energy_tol=args.energy_tol, seed=args.seed, variant=args.variant,
                            progress=progress, checkpoint=args.checkpoint,
                            checkpoint_every=args.checkpoint_every if args.checkpoint else None)
    else:
        pk = bisection_protocol(args.n, distribution=args.distribution,
                                polydispersity=args.polydispersity, seed=args.seed,
                                variant=args.variant, progress=progress)
    pk.metadata["command"] = "gelgrain pack"
    pk.metadata["total_time_s"] = time.perf_counter() - t0
    note_replaced(args.out)
    write_packing(args.out, pk)
    m = pk.metadata
    summary = {k: m[k] for k in ("phi", "energy", "pressure", "z_mean", "z_backbone",
                                 "rattler_fraction", "steps", "wall_time_s") if k in m}
    print(f"wrote {args.out}: N = {pk.n}, phi = {m['phi']:.5f}, E = {m['energy']:.3e}, "
          f"Z = {m['z_mean']:.3f} (backbone {m['z_backbone']:.3f}), time = "
          f"{m['total_time_s']:.2f} s")
    if not args.quiet:
        print(json.dumps(summary, indent=None))
    return 0
