"""``gelgrain coat PACKING.gsd --alpha A``: coat a fraction of a packing's grains (GSD output).

Exactly round(alpha N) grains, drawn with ``--seed``, get the type ``coated`` and the others
``uncoated``; positions and diameters are unchanged (the paper replaces grains in a fixed
packing, :func:`gelgrain.mixture.coat`). The output is what ``gelgrain rigidity`` and
``elasticity --mode network`` analyse.
"""

from __future__ import annotations

from pathlib import Path


def add_parser(sub):
    p = sub.add_parser("coat", help="coat a fraction of a packing's grains (GSD output)",
                       description=__doc__.splitlines()[0])
    p.add_argument("packing", help="GSD file (last frame unless --frame)")
    p.add_argument("--alpha", type=float, required=True,
                   help="coated number fraction in [0, 1]")
    p.add_argument("--seed", type=int, default=1, help="seed of the draw (default 1)")
    p.add_argument("--frame", type=int, default=-1, help="frame index (default -1, the last)")
    p.add_argument("--out", default=None,
                   help="output GSD (default PACKING stem + _alpha<A>.gsd)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..io.gsd import read_packing, write_packing
    from ..mixture import coat
    from . import _checks as ck

    ck.check_input_file(args.packing, "PACKING")
    if not 0.0 <= args.alpha <= 1.0:
        raise ValueError(f"--alpha: got {args.alpha!r}; expected a coated number fraction in "
                         "[0, 1]")
    ck.nonnegative_int(args.seed, "--seed")
    src = Path(args.packing)
    out = Path(args.out) if args.out is not None else src.with_name(
        f"{src.stem}_alpha{args.alpha:g}.gsd")
    ck.check_output_file(out, "--out", inputs=[src])
    pk = coat(read_packing(src, frame=args.frame), args.alpha, seed=args.seed)
    pk.metadata["coated_from"] = {"packing": str(src), "frame": args.frame}
    ck.note_replaced(out)
    write_packing(out, pk)
    print(f"wrote {out}: {int(pk.coated.sum())} of {pk.n} grains coated (alpha = "
          f"{args.alpha:g}, seed {args.seed})")
    return 0
