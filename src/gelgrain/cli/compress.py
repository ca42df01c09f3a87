"""``gelgrain compress``: unconfined compression (paper figure 2) per alpha; E, E1, E2, bulging."""

from __future__ import annotations


def add_parser(sub):
    from ..mechanics.output import add_common

    p = sub.add_parser("compress", help="unconfined compression test of free-standing samples",
                       description="Compress samples with a horizontal plate at speed v; "
                                   "sigma-epsilon, Young's modulus (the lab fitting code), E1, "
                                   "E2 and bulging.")
    add_common(p, 20000)
    p.add_argument("--alphas", default="0.4,0.5,0.6,0.8,1.0")
    p.add_argument("--v", type=float, default=1e-4, help="plate speed [<d> k/gamma] "
                   "(default 1e-4)")
    p.add_argument("--max-strain", type=float, default=0.2)
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from tqdm.auto import tqdm

    from ..io.atomic import atomic_write
    from ..mechanics.compress import branch_moduli, compress
    from ..mechanics.output import bulk_from_args, params_from_args, write_csv, write_trajectory
    from ..mechanics.samples import make_sample
    from ..mixture import coat

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    prm = params_from_args(args)
    alphas = [float(a) for a in args.alphas.split(",")]
    base = make_sample(args.n, args.shape, 0.0, seed=args.seed, bulk=bulk_from_args(args))
    rows, curves, bulges = [], [], []
    fig, ax = plt.subplots(1, 3, figsize=(14, 4))
    for a in alphas:
        base.packing = coat(base.packing, a, seed=args.seed)
        bar = tqdm(total=20, desc=f"compress alpha={a:g}", disable=args.quiet)
        r = compress(base, prm, v=args.v, max_strain=args.max_strain,
                     progress=lambda k, n, bar=bar: bar.update(1))
        bar.close()
        rows.append({"alpha": a, "n": base.n, "E": r.E,
                     "E_err": r.fit.E_err if r.fit else float("nan"),
                     "fit_strain_end": r.fit.strain_end if r.fit else float("nan"),
                     "H0": r.H0, "A0": r.A0, "settle_ratio": r.settle_ratio,
                     "bulge_final": r.bulge[-1], "message": r.message})
        curves += [{"alpha": a, "strain": e, "stress": s, "plate_force": fp, "floor_force": ff}
                   for e, s, fp, ff in zip(r.strain, r.stress, r.plate_force, r.floor_force,
                                           strict=True)]
        bulges += [{"alpha": a, "strain": e, "bulge": b}
                   for e, b in zip(r.bulge_strain, r.bulge, strict=True)]
        write_trajectory(out / f"compress_alpha{a:g}.gsd", r.frames)
        ax[0].plot(r.strain, r.stress, label=f"alpha={a:g}")
        ax[2].plot(r.bulge_strain, r.bulge, label=f"alpha={a:g}")
        print(f"alpha = {a:g}: E = {r.E:.4g} {r.message}")
    br = branch_moduli([r["alpha"] for r in rows], [r["E"] for r in rows], v=args.v,
                       E_err=[r["E_err"] for r in rows])
    hdr = {"command": "gelgrain compress", "params": prm.as_dict(), "n": args.n,
           "shape": args.shape, "seed": args.seed, "v": args.v, "max_strain": args.max_strain,
           "E1": br["E1"], "E1_err": br["E1_err"], "E2": br["E2"], "E2_err": br["E2_err"]}
    write_csv(out / "compress.csv", rows, hdr)
    write_csv(out / "compress_curves.csv", curves, hdr)
    write_csv(out / "compress_bulge.csv", bulges, hdr)
    print(f"E1 = {br['E1']:.4g}, E2 = {br['E2']:.4g}")
    ax[0].set_xlabel("strain")
    ax[0].set_ylabel("stress F/A0 [k/<d>]")
    ax[0].legend(fontsize=7)
    ax[1].errorbar([r["alpha"] for r in rows], [r["E"] for r in rows],
                   [r["E_err"] for r in rows], fmt="o-")
    ax[1].set_xlabel("alpha")
    ax[1].set_ylabel("E [k/<d>]")
    ax[2].set_xlabel("strain")
    ax[2].set_ylabel("R_mid / R_base")
    fig.tight_layout()
    with atomic_write(out / "compress.png") as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    print(f"wrote {out}/compress.csv, compress_curves.csv, compress_bulge.csv, compress.png")
    return 0
