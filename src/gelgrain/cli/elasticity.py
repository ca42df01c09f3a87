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


def _finite_or_null(obj):
    """NaN and infinities as JSON null (strict JSON has no NaN)."""
    import math

    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite_or_null(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite_or_null(v) for v in obj]
    return obj


def _not_converged(el) -> list[str]:
    """Voigt strains whose CG residual stayed far above the tolerance."""
    from ..analysis.elasticity import VOIGT

    res = el.info.get("residuals", [])
    return [f"{VOIGT[s]} (residual {r:.1e})" for s, r in enumerate(res) if r > 1e3 * el.tol]


def _compute(Elasticity, pk, pot, args):
    """The elastic tensor; CG that does not converge is reported in one line and solved again
    with the direct solver; a result that is still not finite is an error."""
    import math
    import sys
    import warnings

    def solve(solver):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # judged below, in one line
            return Elasticity(args.mode, pot, bonds=args.bonds, stiffness=args.stiffness,
                              solver=solver).compute(pk)

    el = solve(args.solver)
    bad = _not_converged(el) if args.solver == "cg" else []
    if bad:
        print(f"elasticity: CG did not converge for strain(s) {', '.join(bad)}; solving again "
              "with --solver direct", file=sys.stderr)
        el = solve("direct")
    moduli = {"K": el.bulk_modulus, "G": el.shear_modulus}
    nonfinite = [k for k, v in moduli.items() if not math.isfinite(v)]
    if nonfinite:
        raise ValueError(f"{args.packing}: no valid elastic moduli ({', '.join(nonfinite)} not "
                         f"finite: {moduli}); check --mode, --bonds, --rc and that the packing "
                         "is relaxed")
    if not math.isfinite(el.poisson_ratio):
        print(f"elasticity: Poisson's ratio undefined (K = {el.bulk_modulus:.3g}, G = "
              f"{el.shear_modulus:.3g}: nothing rigid to strain); written as null",
              file=sys.stderr)
    return el, bad


def run(args) -> int:
    from ..analysis.elasticity import Elasticity
    from ..io.atomic import atomic_write
    from ..io.gsd import read_packing
    from ..potentials import Harmonic
    from . import _checks as ck
    from ._checks import check_output_file, note_replaced

    ck.check_input_file(args.packing, "PACKING")
    ck.positive(args.stiffness, "--stiffness", "a spring constant > 0")
    if not args.k_att >= 0:
        raise ValueError(f"--k-att: got {args.k_att!r}; expected a well stiffness >= 0")
    if not args.rc >= 1:
        raise ValueError(f"--rc: got {args.rc!r}; expected a well range >= 1")
    if args.out is not None:
        check_output_file(args.out, "--out", inputs=[args.packing])
    pk = read_packing(args.packing, frame=args.frame)
    pot = Harmonic(k_att=args.k_att, rc=args.rc)
    el, cg_failed = _compute(Elasticity, pk, pot, args)
    out = el.as_dict()
    if cg_failed:
        out["cg_not_converged"] = cg_failed  # the result is the direct solver's
    out.update({"packing": str(args.packing), "frame": args.frame, "n": pk.n, "phi": pk.phi,
                "k_att": args.k_att, "rc": args.rc, "info": el.info})
    print(f"{args.packing}: N = {pk.n}, phi = {pk.phi:.5f}, mode = {args.mode}: "
          f"K = {el.bulk_modulus:.5g}, G = {el.shear_modulus:.5g}, E = {el.youngs_modulus:.5g}, "
          f"E_z = {el.youngs_modulus_z:.5g}, nu = {el.poisson_ratio:.4f} "
          f"({el.info['total_s']:.2f} s)")
    if args.out is not None:
        note_replaced(args.out)
        with atomic_write(args.out) as tmp, open(tmp, "w") as fh:
            json.dump(_finite_or_null(out), fh, indent=1)
        print(f"wrote {args.out}")
    return 0
