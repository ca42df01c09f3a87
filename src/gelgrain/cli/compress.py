"""``gelgrain compress``: unconfined compression (paper figure 2) per alpha; E, E1, E2, bulging."""

from __future__ import annotations


def add_parser(sub):
    from ._mechanics_options import add_common

    p = sub.add_parser("compress", help="simulated unconfined compression of free-standing samples",
                       description="Compress samples with a horizontal plate at speed v; "
                                   "sigma-epsilon, Young's modulus (the fit `gelgrain labdata` "
                                   "applies to recordings), E1, E2 and bulging.")
    add_common(p, 20000, alphas="0.4,0.5,0.6,0.8,1.0", checkpoint=True)
    p.add_argument("--v", type=float, default=1e-4, help="plate speed [<d>/time] "
                   "(default 1e-4: quasi-static, inertial number below 1e-3)")
    p.add_argument("--age-before-loading", action="store_true",
                   help="with a bond lifetime, let bonds break during the preparation too "
                        "(default: the lifetime acts from the start of the loading)")
    p.add_argument("--max-strain", type=float, default=0.2)
    p.set_defaults(func=run)


CURVES = ("strain", "stress", "plate_force", "floor_force")
BULGE = ("bulge_strain", "bulge")


def run(args) -> int:
    from pathlib import Path

    from .._validate import check_real
    from ..io.tables import write_csv
    from ..mechanics.compress import branch_moduli
    from ..plot import save
    from ..studies.mechanical_tests import tables as mt
    from ..studies.mechanical_tests.figures import compress_figure
    from . import _mechanics_options as mo
    from ._checks import note_replaced_run

    alphas = mo.parse_floats(args.alphas, "--alphas")
    v = check_real(args.v, "--v", low=0.0, low_open=True)
    eps = check_real(args.max_strain, "--max-strain", low=0.0, high=1.0, low_open=True,
                     high_open=True)
    opts, rows, akey = mo.run_tests(args, "compress", "compress",
                                  [{"alpha": a, "v": v, "tau": args.tau} for a in alphas],
                                  max_strain=eps, age_before_loading=args.age_before_loading)
    out = Path(opts["out"])
    note_replaced_run(out, "compress.csv")  # the tests ran: their tables replace the old ones
    curves = mt.expand(rows, akey, CURVES)
    bulges = [{akey: b[akey], "alpha_number": b["alpha_number"], "strain": b["bulge_strain"],
               "bulge": b["bulge"]} for b in mt.expand(rows, akey, BULGE)]
    table = mt.summary(rows, CURVES + BULGE + ("tau",))
    br = branch_moduli([r[akey] for r in table], [r["E"] for r in table], v=v,
                       E_err=[r["E_err"] for r in table])
    hdr = mt.header(opts, v=v, max_strain=eps, age_before_loading=args.age_before_loading,
                    E1=br["E1"], E1_err=br["E1_err"], E2=br["E2"],
                    E2_err=br["E2_err"],
                    E_ranges=f"E1: mean over {akey} in [0.4, 0.5]; E2: over [0.6, 1.0]")
    write_csv(out / "compress.csv", table, header=hdr)
    write_csv(out / "compress_curves.csv", curves, header=hdr)
    write_csv(out / "compress_bulge.csv", bulges, header=hdr)
    save(compress_figure(table, curves, bulges, akey, mt.alpha_label(args.fraction))[0],
         out / "compress.png", dpi=120)
    for r in table:
        print(f"{akey} = {r[akey]:g} (number {r['alpha_number']:.4g}): E = {r['E']:.4g} "
              f"{r['message']}")
    print(f"E1 = {br['E1']:.4g}, E2 = {br['E2']:.4g} ({akey})")
    print(f"wrote {out}/compress.csv, compress_curves.csv, compress_bulge.csv, compress.png, "
          "compress_alpha*.gsd")
    return 0
