"""``gelgrain shear``: a block between two tilting plates (paper figure 3b); does it fail?"""

from __future__ import annotations


def add_parser(sub):
    from ..mechanics.output import add_common

    p = sub.add_parser("shear", help="shear test between two tilting plates",
                       description="Tilt two side plates to a shear strain; report whether the "
                                   "largest coated cluster breaks up and the bonds lost.")
    add_common(p, 20000, shape_default="block")
    p.add_argument("--alphas", default="0.3,0.6,1.0")
    p.add_argument("--max-strain", type=float, default=0.15)
    p.add_argument("--rate", type=float, default=1e-5, help="shear rate [k/gamma]")
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from tqdm.auto import tqdm

    from ..io.atomic import atomic_write
    from ..mechanics.output import bulk_from_args, params_from_args, write_csv, write_trajectory
    from ..mechanics.samples import make_sample
    from ..mechanics.shear import shear
    from ..mixture import coat

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    prm = params_from_args(args)
    alphas = [float(a) for a in args.alphas.split(",")]
    base = make_sample(args.n, args.shape, 0.0, seed=args.seed, bulk=bulk_from_args(args))
    rows, curves = [], []
    fig, ax = plt.subplots(figsize=(5, 4))
    for a in alphas:
        base.packing = coat(base.packing, a, seed=args.seed)
        bar = tqdm(total=15, desc=f"shear alpha={a:g}", disable=args.quiet)
        r = shear(base, prm, max_strain=args.max_strain, rate=args.rate,
                  progress=lambda k, n, bar=bar: bar.update(1))
        bar.close()
        rows.append({"alpha": a, "n": base.n, "failed": r.failed, "bonds_lost": r.bonds_lost,
                     "largest_initial": int(r.largest[0]), "largest_final": int(r.largest[-1])})
        curves += [{"alpha": a, "strain": g, "largest": int(m), "bonds": int(b)}
                   for g, m, b in zip(r.strain, r.largest, r.bonds, strict=True)]
        write_trajectory(out / f"shear_alpha{a:g}.gsd", r.frames)
        ax.plot(r.strain, r.largest / max(r.largest[0], 1), label=f"alpha={a:g}")
        print(f"alpha = {a:g}: failed = {r.failed}, bonds lost = {r.bonds_lost:.3f}")
    hdr = {"command": "gelgrain shear", "params": prm.as_dict(), "n": args.n,
           "shape": args.shape, "seed": args.seed, "rate": args.rate,
           "max_strain": args.max_strain}
    write_csv(out / "shear.csv", rows, hdr)
    write_csv(out / "shear_curves.csv", curves, hdr)
    ax.set_xlabel("shear strain")
    ax.set_ylabel("largest cluster / initial")
    ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_write(out / "shear.png") as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    print(f"wrote {out}/shear.csv, shear_curves.csv, shear.png")
    return 0
