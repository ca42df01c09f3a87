"""``gelgrain elasticity``: elastic tensor and moduli of one packing (JSON output)."""

from __future__ import annotations

import json


def add_parser(sub):
    p = sub.add_parser("elasticity", help="elastic moduli of a packing (affine - non-affine)",
                       description="Elastic tensor (Voigt 6x6), K, G, E, E_z and Poisson ratio of "
                                   "a packing from its Hessian. The packing should be relaxed "
                                   "(max |F| small) under the same interaction.")
    p.add_argument("packing", help="GSD file (last frame is used unless --frame)")
    p.add_argument("--frame", type=int, default=-1, help="frame index (default -1, the last)")
    p.add_argument("--mode", choices=["interactions", "network"], default="interactions")
    p.add_argument("--bonds", choices=["coated", "contacts", "interacting"], default="coated",
                   help="network mode: which pairs are springs (default coated)")
    p.add_argument("--stiffness", type=float, default=1.0,
                   help="network mode: spring constant [energy/length^2] (default 1)")
    p.add_argument("--k-att", type=float, default=0.1, help="well stiffness (default 0.1)")
    p.add_argument("--rc", type=float, default=1.05, help="well range r_c (default 1.05)")
    p.add_argument("--solver", choices=["cg", "direct"], default="cg")
    p.add_argument("--out", default=None, help="write the result as JSON to this file")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..analysis.elasticity import Elasticity
    from ..io.atomic import atomic_write
    from ..io.gsd import read_packing
    from ..potentials import Harmonic

    pk = read_packing(args.packing, frame=args.frame)
    pot = Harmonic(k_att=args.k_att, rc=args.rc)
    el = Elasticity(args.mode, pot, bonds=args.bonds, stiffness=args.stiffness,
                    solver=args.solver).compute(pk)
    out = el.as_dict()
    out.update({"packing": str(args.packing), "frame": args.frame, "n": pk.n, "phi": pk.phi,
                "k_att": args.k_att, "rc": args.rc, "info": el.info})
    print(f"{args.packing}: N = {pk.n}, phi = {pk.phi:.5f}, mode = {args.mode}: "
          f"K = {el.bulk_modulus:.5g}, G = {el.shear_modulus:.5g}, E = {el.youngs_modulus:.5g}, "
          f"E_z = {el.youngs_modulus_z:.5g}, nu = {el.poisson_ratio:.4f} "
          f"({el.info['total_s']:.2f} s)")
    if args.out:
        with atomic_write(args.out) as tmp, open(tmp, "w") as fh:
            json.dump(out, fh, indent=1)
        print(f"wrote {args.out}")
    return 0
