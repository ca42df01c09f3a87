"""``gelgrain repose``: angle of repose of uncoated frictional grains (a column collapses into a
ridge on a rough floor); CSV, PNG side views and GSD heaps."""

from __future__ import annotations


def add_parser(sub):
    from ..studies import repose as rp

    d = rp.DEFAULTS
    p = sub.add_parser(
        "repose", help="angle of repose of uncoated frictional grains",
        description="A column of uncoated frictional grains settles between two plates in a "
                    "thin box periodic in y, the plates are removed and it collapses into a "
                    "ridge on a rough floor; once the kinetic energy has decayed the angle is "
                    "fitted to both flanks of the surface profile h(x) (a linear fit between "
                    "--lo and --hi of the crest height). Writes OUT/repose.csv (angle per run "
                    "with the setting's mean and std over seeds), OUT/repose_summary.csv, "
                    "OUT/side_view_<setting>.png (the first seed's heap and fits) and "
                    "OUT/heap_<setting>_seed<S>.gsd (the final state, a restartable "
                    "checkpoint). A comma list for --mu or --mu-roll runs the grid.")
    p.add_argument("--mu", default=f"{rp.DEFAULT_MU:g}",
                   help=f"grain-grain sliding friction, comma list (default {rp.DEFAULT_MU:g})")
    p.add_argument("--mu-roll", default=f"{rp.DEFAULT_MU_ROLL:g}",
                   help="grain-grain rolling resistance (LAMMPS rolling sds mu_roll), comma "
                        f"list (default {rp.DEFAULT_MU_ROLL:g})")
    p.add_argument("--seed", type=int, default=1, help="first seed (default 1)")
    p.add_argument("--seeds", type=int, default=3,
                   help="seeds per setting: --seed, --seed + 1, ... (default 3)")
    p.add_argument("--width", type=float, default=d["width"],
                   help=f"column width in x [d] (default {d['width']:g})")
    p.add_argument("--height", type=float, default=d["height"],
                   help=f"column height [d] (default {d['height']:g})")
    p.add_argument("--depth", type=float, default=d["depth"],
                   help=f"periodic depth of the box in y [d] (default {d['depth']:g})")
    p.add_argument("--box-x", type=float, default=d["box_x"],
                   help=f"periodic length of the box in x [d] (default {d['box_x']:g}); the "
                        "heap must not reach across it")
    p.add_argument("--polydispersity", type=float, default=d["polydispersity"],
                   help="diameters uniform in 1 +- this (default "
                        f"{d['polydispersity']:g})")
    p.add_argument("--gravity", type=float, default=d["gravity"],
                   help=f"g [k d / m] (default {d['gravity']:g})")
    p.add_argument("--restitution", type=float, default=d["restitution"],
                   help=f"normal restitution (default {d['restitution']:g})")
    p.add_argument("--dt", type=float, default=d["dt"],
                   help=f"time step (default {d['dt']:g}; at most t_c / 10)")
    p.add_argument("--max-time", type=float, default=d["max_time"],
                   help=f"longest collapse run (default {d['max_time']:g})")
    p.add_argument("--ke-tol", type=float, default=d["ke_tol"],
                   help="stop when the translational kinetic energy per grain is below this "
                        f"times m g <d> (default {d['ke_tol']:g})")
    p.add_argument("--lo", type=float, default=d["lo"],
                   help=f"lower end of the fitted band, fraction of the crest (default "
                        f"{d['lo']:g})")
    p.add_argument("--hi", type=float, default=d["hi"],
                   help=f"upper end of the fitted band (default {d['hi']:g})")
    p.add_argument("--out", default=".", help="output folder (default .)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _check(args):
    from ._mechanics_options import parse_floats

    mus = parse_floats(args.mu, "--mu")
    rolls = parse_floats(args.mu_roll, "--mu-roll")
    for name, vals in (("--mu", mus), ("--mu-roll", rolls)):
        if min(vals) < 0:
            raise ValueError(f"{name}: got {min(vals):g}; expected values >= 0")
    if args.seeds < 1:
        raise ValueError(f"--seeds: got {args.seeds}; expected at least 1")
    if args.seed < 0:
        raise ValueError(f"--seed: got {args.seed}; expected >= 0")
    for name in ("width", "height", "depth", "box_x", "gravity", "dt", "max_time", "ke_tol"):
        if not getattr(args, name) > 0:
            raise ValueError(f"--{name.replace('_', '-')}: got {getattr(args, name)}; "
                             "expected > 0")
    if not 0 <= args.polydispersity < 0.5:
        raise ValueError(f"--polydispersity: got {args.polydispersity}; expected 0 <= p < 0.5")
    if not 0 < args.restitution <= 1:
        raise ValueError(f"--restitution: got {args.restitution}; expected 0 < e <= 1")
    if not 0 <= args.lo < args.hi <= 1:
        raise ValueError(f"--lo, --hi: got {args.lo}, {args.hi}; expected 0 <= lo < hi <= 1")
    if args.box_x < 3 * args.width:
        raise ValueError(f"--box-x: got {args.box_x:g}; expected at least 3 --width "
                         f"({3 * args.width:g}): the heap spreads to several column widths")
    return mus, rolls


def run(args) -> int:
    from pathlib import Path

    from ..io.granular_gsd import write_granular_state
    from ..io.tables import write_csv
    from ..plot import save
    from ..studies import repose as rp

    mus, rolls = _check(args)
    seeds = list(range(args.seed, args.seed + args.seeds))
    kw = {k: getattr(args, k) for k in rp.DEFAULTS if hasattr(args, k)}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = rp.run_grid(mus, rolls, seeds, progress=not args.quiet, **kw)
    runs, summary = rp.tables(results)
    hdr = {"command": "repose", "parameters": {**rp.DEFAULTS, **kw}, "seeds": seeds,
           "mu": mus, "mu_roll": rolls, "model": {k: v for k, v in results[0]["params"].items()
                                                   if k not in ("mu", "mu_roll", "seed")}}
    write_csv(out / "repose.csv", runs, header=hdr)
    write_csv(out / "repose_summary.csv", summary, header=hdr)
    for r in results:
        p = r["params"]
        write_granular_state(out / f"heap_{rp.tag(p['mu'], p['mu_roll'])}_seed{p['seed']}.gsd",
                             r["state"], metadata={"command": "repose", **p})
        if p["seed"] == seeds[0]:
            save(rp.side_view(r), out / f"side_view_{rp.tag(p['mu'], p['mu_roll'])}.png",
                 dpi=130)
    for s in summary:
        note = "" if s["all_settled"] else " (not all settled by --max-time)"
        print(f"mu = {s['mu']:g}, mu_roll = {s['mu_roll']:g}: angle {s['mean_deg']:.2f} deg, "
              f"std {s['std_deg']:.2f} over {s['n_seeds']} seeds{note}")
    print(f"wrote {out}/repose.csv, repose_summary.csv, side_view_*.png, heap_*.gsd")
    return 0
