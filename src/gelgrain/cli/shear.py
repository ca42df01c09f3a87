"""``gelgrain shear``: a block between two tilting plates (paper figure 3b); does it fail?"""

from __future__ import annotations


def add_parser(sub):
    from ._mechanics_options import add_common

    p = sub.add_parser("shear", help="simulated shear test between two tilting plates",
                       description="Tilt two side plates to a shear strain; report whether the "
                                   "largest coated cluster breaks up and the bonds lost.")
    add_common(p, 20000, shape_default="block", alphas="0.3,0.6,1.0")
    p.add_argument("--max-strain", type=float, default=0.15)
    p.add_argument("--rate", type=float, default=1e-5, help="shear rate [1/time] (default "
                   "1e-5)")
    p.set_defaults(func=run)


CURVES = ("strain", "largest", "bonds")


def run(args) -> int:
    from pathlib import Path

    from .._validate import check_real
    from ..io.tables import write_csv
    from ..plot import save
    from ..studies.mechanical_tests import tables as mt
    from ..studies.mechanical_tests.figures import shear_figure
    from . import _mechanics_options as mo
    from ._checks import note_replaced_run

    alphas = mo.parse_floats(args.alphas, "--alphas")
    eps = check_real(args.max_strain, "--max-strain", low=0.0, high=1.0, low_open=True,
                     high_open=True)
    rate = check_real(args.rate, "--rate", low=0.0, low_open=True)
    opts, rows, akey = mo.run_tests(args, "shear", "shear", [{"alpha": a} for a in alphas],
                                  max_strain=eps, rate=rate)
    out = Path(opts["out"])
    note_replaced_run(out, "shear.csv")  # the tests ran: their tables replace the old ones
    curves = mt.expand(rows, akey, CURVES)
    table = mt.summary(rows, CURVES)
    hdr = mt.header(opts, rate=rate, max_strain=eps,
                    failed="largest coated cluster below 0.5 of its initial size; beta = "
                           "largest cluster / coated grains")
    write_csv(out / "shear.csv", table, header=hdr)
    write_csv(out / "shear_curves.csv", curves, header=hdr)
    save(shear_figure(curves, akey), out / "shear.png", dpi=120)
    for r in table:
        print(f"{akey} = {r[akey]:g} (number {r['alpha_number']:.4g}): failed = {r['failed']}, "
              f"beta {r['beta_initial']:.3f} -> {r['beta_final']:.3f}, bonds lost = "
              f"{r['bonds_lost']:.3f}")
    print(f"wrote {out}/shear.csv, shear_curves.csv, shear.png, shear_alpha*.gsd")
    return 0
