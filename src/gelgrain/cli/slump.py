"""``gelgrain slump``: self-weight test (paper figure 1) per alpha; CSV, PNG and GSD output."""

from __future__ import annotations


def add_parser(sub):
    from ._mechanics_options import add_common

    p = sub.add_parser("slump", help="simulated self-weight (slump) test of free-standing samples",
                       description="Release samples under gravity; height over time, H/H0 and a "
                                   "verdict (keeps shape / partial / collapsed) per alpha.")
    add_common(p, 20000, alphas="0,0.2,0.3,0.4,0.5,0.7,1.0", checkpoint=True)
    p.add_argument("--duration", type=float, default=15.0,
                   help="run length in free-fall times over one diameter, sqrt(2 <d> / g) "
                        "(default 15)")
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from .._validate import check_real
    from ..io.tables import write_csv
    from ..plot import save
    from ..studies.mechanical_tests import tables as mt
    from ..studies.mechanical_tests.figures import slump_figure
    from . import _mechanics_options as mo
    from ._checks import note_replaced_run

    alphas = mo.parse_floats(args.alphas, "--alphas")
    check_real(args.duration, "--duration", low=0.0, low_open=True)
    # the grain weight is G k_att (r_c - 1) <d> (gravity_time): all three must be positive
    for opt, v, low in (("--gravity", args.gravity, 0.0), ("--k-att", args.k_att, 0.0),
                        ("--rc", args.rc, 1.0)):
        if not v > low:
            raise ValueError(f"{opt}: got {v!r}; expected > {low:g} for a slump test (the grain "
                             "weight is --gravity x --k-att x (--rc - 1) x <d>)")
    opts, rows, akey = mo.run_tests(args, "slump", "slump", [{"alpha": a} for a in alphas],
                                    duration=float(args.duration), records=40)
    out = Path(opts["out"])
    note_replaced_run(out, "slump.csv")  # the tests ran: their tables replace the old ones
    curves = mt.expand(rows, akey, ("time", "height", "com_height"))
    table = mt.summary(rows, ("time", "height", "com_height"))
    hdr = mt.header(opts, duration_tg=args.duration)
    write_csv(out / "slump.csv", table, header=hdr)
    write_csv(out / "slump_heights.csv", curves, header=hdr)
    save(slump_figure(table, curves, akey, mt.alpha_label(args.fraction))[0],
         out / "shape_retention.png", dpi=120)
    for r in table:
        print(f"{akey} = {r[akey]:g} (number {r['alpha_number']:.4g}): H/H0 = {r['ratio']:.3f} "
              f"({r['verdict']})")
    print(f"wrote {out}/slump.csv, slump_heights.csv, shape_retention.png, slump_alpha*.gsd")
    return 0
