"""``gelgrain rate``: compression at several speeds with and without a bond lifetime (fig. 2d)."""

from __future__ import annotations


def add_parser(sub):
    from ..mechanics.output import add_common

    p = sub.add_parser("rate", help="loading-rate test: E1, E2 against v, v_t and tau",
                       description="Compress at speeds over decades with and without a bond "
                                   "lifetime; E1, E2 per v, v_t from the lab sigmoid fit, "
                                   "tau = <d>/v_t against the tau put in.")
    add_common(p, 5000)
    p.add_argument("--alphas", default="0.4,0.5,0.6,0.8,1.0")
    p.add_argument("--speeds", default="1e-4,3e-4,1e-3,3e-3,1e-2")
    p.add_argument("--bond-tau", type=float, default=1000.0,
                   help="the finite bond lifetime compared with none (default 1000)")
    p.add_argument("--max-strain", type=float, default=0.1)
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from tqdm.auto import tqdm

    from ..io.atomic import atomic_write
    from ..mechanics.output import bulk_from_args, params_from_args, write_csv
    from ..mechanics.rate import rate_sweep, tau_estimates
    from ..mechanics.samples import make_sample
    from ..mixture import coat

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    prm = params_from_args(args)
    alphas = [float(a) for a in args.alphas.split(",")]
    speeds = [float(v) for v in args.speeds.split(",")]
    base = make_sample(args.n, args.shape, 0.0, seed=args.seed, bulk=bulk_from_args(args))
    samples = {}
    for a in alphas:
        samples[a] = type(base)(coat(base.packing, a, seed=args.seed), base.shape, base.height,
                                base.area, base.width, dict(base.info, alpha=a))
    taus = (None, args.bond_tau)
    bar = tqdm(total=len(taus) * len(speeds) * len(alphas), desc="rate", disable=args.quiet)
    r = rate_sweep(samples, speeds, taus, prm, max_strain=args.max_strain,
                   progress=lambda k, n, lab: bar.update(1))
    bar.close()
    hdr = {"command": "gelgrain rate", "params": prm.as_dict(), "n": args.n,
           "shape": args.shape, "seed": args.seed, "speeds": speeds, "alphas": alphas}
    write_csv(out / "rate.csv", r.rows, hdr)
    brows = []
    fig, ax = plt.subplots(figsize=(5, 4))
    est = tau_estimates(r)
    for lab, br in r.branches.items():
        tr = r.transitions[lab]
        for b in br:
            brows.append({"tau": lab, **b, "v_t": tr.v_t, "tau_est": est[lab][1]})
        for nm, m in (("E1", "o"), ("E2", "s")):
            ax.plot([b["v"] for b in br], [b[nm] for b in br], m + "-", label=f"{nm} tau={lab}")
        print(f"tau = {lab}: v_t = {tr.v_t:.4g} ({tr.message or 'ok' if tr.ok else tr.message})"
              f", tau_est = <d>/v_t = {est[lab][1]:.4g}")
    write_csv(out / "rate_branches.csv", brows, hdr)
    ax.set_xscale("log")
    ax.set_xlabel("v [<d> k / gamma]")
    ax.set_ylabel("E [k/<d>]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_write(out / "rate.png") as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    print(f"wrote {out}/rate.csv, rate_branches.csv, rate.png")
    return 0
