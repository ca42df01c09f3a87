"""``gelgrain rigidity PACKING.gsd``: rigid clusters of one configuration by three criteria.

The paper's proxy (coated grains with >= 6 coated contacts, clustered), the central-force (3,6)
pebble game on the coated bond network, and the frictional body-bar game. Writes a GSD frame
with per-particle cluster ids for OVITO (``log/particles/rigid_proxy_id``,
``rigid_central_id``, ``rigid_frictional_id``; -1 = not in a rigid cluster), the coated bond
network as GSD bonds (``--bonds``) and a JSON summary.
"""

from __future__ import annotations

import json
from pathlib import Path


def add_parser(sub):
    p = sub.add_parser("rigidity", help="rigid clusters of a packing (proxy, pebble games)",
                       description=__doc__.splitlines()[0])
    p.add_argument("packing", help="GSD file (last frame unless --frame)")
    p.add_argument("--frame", type=int, default=-1, help="frame index (default -1, the last)")
    p.add_argument("--rc", type=float, default=1.05,
                   help="bond criterion r < rc (d_i + d_j)/2 (default 1.05)")
    p.add_argument("--threshold", type=int, default=6,
                   help="proxy: coated contacts of a rigid grain (default 6)")
    p.add_argument("--kinds", default="proxy,central,frictional",
                   help="comma-separated subset of proxy,central,frictional")
    p.add_argument("--bonds", choices=["coated", "contacts", "none"], default="coated",
                   help="pairs written as GSD bonds, drawn by OVITO: coated (the coated network "
                        "r < rc (d_i + d_j)/2, default), contacts (every overlapping pair) or "
                        "none")
    p.add_argument("--out", default=None,
                   help="output GSD (default PACKING stem + _rigidity.gsd); a .json beside it")
    p.set_defaults(func=run)


def rigidity_summary(packing, rc=1.05, threshold=6, kinds=("proxy", "central", "frictional")):
    """Run the chosen criteria; returns (summary dict, per-particle id arrays)."""
    from ..analysis.proxy import RigidClusters
    from ..analysis.rigidity import PebbleGame

    out, ids = {}, {}
    n_coated = int(packing.coated.sum())
    for kind in kinds:
        if kind == "proxy":
            rc_ = RigidClusters(rc=rc, threshold=threshold).compute(packing)
            ids["rigid_proxy_id"] = rc_.cluster_idx
            out["proxy"] = {"beta_r": rc_.beta_r, "n_rigid": int(rc_.rigid.sum()),
                            "largest_dimension": rc_.largest_dimension}
        elif kind in ("central", "frictional"):
            g = PebbleGame(kind=kind, r_c=rc).compute(packing)
            idx = g.cluster_idx.copy()
            ids[f"rigid_{kind}_id"] = idx
            out[kind] = {"beta_r": g.beta_r, "largest_cluster_size": g.largest_cluster_size,
                         "num_floppy_modes": g.num_floppy_modes,
                         "wrap_dimension": g.wrap_dimension, "percolates": bool(g.percolates)}
        else:
            raise ValueError(f"--kinds: unknown criterion {kind!r}; expected proxy, central or "
                             "frictional")
    out["n"] = packing.n
    out["n_coated"] = n_coated
    return out, ids


def run(args) -> int:
    from .._version import __version__
    from ..io.atomic import atomic_write
    from ..io.gsd import read_packing, write_packing
    from . import _checks as ck
    from ._checks import check_output_file, note_replaced

    ck.check_input_file(args.packing, "PACKING")
    ck.contact_threshold(args.threshold, "--threshold")
    if not args.rc >= 1:
        raise ValueError(f"--rc: got {args.rc!r}; expected a bond criterion factor >= 1")
    kinds = tuple(k.strip() for k in args.kinds.split(",") if k.strip())
    bad = [k for k in kinds if k not in ("proxy", "central", "frictional")] or (
        [] if kinds else [args.kinds])
    if bad:
        raise ValueError(f"--kinds: got {args.kinds!r}; expected a comma-separated subset of "
                         "proxy,central,frictional")
    out = Path(args.out) if args.out is not None else Path(args.packing).with_name(
        Path(args.packing).stem + "_rigidity.gsd")
    if out.suffix.lower() == ".json":
        raise ValueError(f"--out: got {str(out)!r}; expected a GSD file name (the JSON summary "
                         "is written beside it, with the suffix .json)")
    check_output_file(out, "--out", inputs=[args.packing])
    check_output_file(out.with_suffix(".json"), "--out (its .json summary)",
                      inputs=[args.packing])
    pk = read_packing(args.packing, frame=args.frame)
    if pk.coated.sum() == 0:
        raise ValueError(f"{args.packing}: no coated grains (type 'coated'); coat some first: "
                         f"gelgrain coat {args.packing} --alpha 0.6")
    summary, ids = rigidity_summary(pk, args.rc, args.threshold, kinds)
    note_replaced(out, out.with_suffix(".json"))
    pk.metadata["rigidity"] = {"rc": args.rc, "threshold": args.threshold, "summary": summary}
    bonds = None
    if args.bonds != "none":
        import numpy as np

        from ..analysis.contacts import contact_pairs
        from ..analysis.rigidity import coated_bonds

        pr = coated_bonds(pk, args.rc) if args.bonds == "coated" else contact_pairs(pk)
        bonds = np.column_stack([pr.i, pr.j])
    write_packing(out, pk, extra={"coated": pk.coated, **ids}, bonds=bonds,
                  bond_type=args.bonds)
    summary.update({"packing": str(args.packing), "frame": args.frame, "rc": args.rc,
                    "threshold": args.threshold, "gelgrain_version": __version__})
    with atomic_write(out.with_suffix(".json")) as tmp, open(tmp, "w") as fh:
        json.dump(summary, fh, indent=1)
    for kind in kinds:
        s = summary[kind]
        print(f"{kind:10s} beta_r = {s['beta_r']:.4f}" + (
            f"  floppy modes = {s['num_floppy_modes']}  wrap dim = {s['wrap_dimension']}"
            if kind != "proxy" else f"  rigid grains = {s['n_rigid']}"))
    print(f"wrote {out} and {out.with_suffix('.json')}")
    return 0
