"""``gelgrain slump``: self-weight test (paper figure 1) per alpha; CSV, PNG and GSD output."""

from __future__ import annotations


def add_parser(sub):
    from ..mechanics.output import add_common

    p = sub.add_parser("slump", help="self-weight (slump) test of free-standing samples",
                       description="Release samples under gravity; height over time, H/H0 and a "
                                   "verdict (keeps shape / partial / collapsed) per alpha.")
    add_common(p, 20000)
    p.add_argument("--alphas", default="0,0.2,0.3,0.4,0.5,0.7,1.0",
                   help="coated number fractions, comma separated")
    p.add_argument("--duration", type=float, default=15.0,
                   help="run length in gravity times gamma <d> / w (default 15)")
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from tqdm.auto import tqdm

    from ..mechanics.output import bulk_from_args, params_from_args, write_csv, write_trajectory
    from ..mechanics.samples import make_sample
    from ..mechanics.slump import slump
    from ..mixture import coat

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    prm = params_from_args(args)
    alphas = [float(a) for a in args.alphas.split(",")]
    base = make_sample(args.n, args.shape, 0.0, seed=args.seed, bulk=bulk_from_args(args),
                       room=3.0)
    rows, curves = [], []
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for a in alphas:
        base.packing = coat(base.packing, a, seed=args.seed)
        bar = tqdm(total=40, desc=f"slump alpha={a:g}", disable=args.quiet)
        r = slump(base, prm, duration=args.duration,
                  progress=lambda k, n, bar=bar: bar.update(1))
        bar.close()
        rows.append({"alpha": a, "n": base.n, "H0": r.H0, "H_final": r.height[-1],
                     "ratio": r.ratio, "com_ratio": r.com_ratio, "verdict": r.verdict,
                     "bonds_initial": int(r.bonds[0]), "bonds_final": int(r.bonds[-1])})
        curves += [{"alpha": a, "time": t, "height": h, "com_height": c}
                   for t, h, c in zip(r.time, r.height, r.com_height, strict=True)]
        write_trajectory(out / f"slump_alpha{a:g}.gsd", r.frames)
        ax[0].plot(r.time, r.height / r.H0, label=f"alpha={a:g}")
        print(f"alpha = {a:g}: H/H0 = {r.ratio:.3f} ({r.verdict})")
    hdr = {"command": "gelgrain slump", "params": prm.as_dict(), "n": args.n,
           "shape": args.shape, "seed": args.seed, "duration_tg": args.duration}
    write_csv(out / "slump.csv", rows, hdr)
    write_csv(out / "slump_heights.csv", curves, hdr)
    ax[0].set_xlabel("time [gamma/k]")
    ax[0].set_ylabel("H / H0")
    ax[0].legend(fontsize=7)
    ax[1].plot([r["alpha"] for r in rows], [r["ratio"] for r in rows], "o-")
    ax[1].axhline(0.9, ls=":", c="g")
    ax[1].axhline(0.5, ls=":", c="r")
    ax[1].set_xlabel("alpha")
    ax[1].set_ylabel("final H / H0")
    fig.tight_layout()
    from ..io.atomic import atomic_write
    with atomic_write(out / "shape_retention.png") as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    print(f"wrote {out}/slump.csv, slump_heights.csv, shape_retention.png, slump_alpha*.gsd")
    return 0
