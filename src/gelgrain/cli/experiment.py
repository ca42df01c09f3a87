"""``gelgrain experiment``: the paper's laboratory tests (slump, compression, shear, loading
rate) on its two-sand mixture in mass fraction, with every threshold beside the paper's."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path


def add_parser(sub):
    from ..studies.experiment.config import DEFAULTS

    d = DEFAULTS
    p = sub.add_parser(
        "experiment", help="the paper's laboratory tests on its two-sand mixture, in mass "
                           "fraction, beside the paper's numbers",
        description=(
            "Run slump, compression, shear and the loading-rate test on the experiment mixture "
            "(the paper's two sands, species drawn before packing) at coated mass fractions "
            f"{d['alphas']}, several seeds per point, and the rigidity criteria (connectivity, "
            "the >= 6 proxy, central and frictional pebble games) on the same packings; write "
            "CSV tables, three figures, GSD snapshots and report.md (the paper against "
            "gelgrain, threshold by threshold, the unit map and the quasi-static and "
            "finite-size checks) under --out, with the options in OUT/config.toml. Tasks go "
            "through the resumable store OUT/store/experiment: a re-run skips the finished "
            f"ones. Default size: {d['n']} grains x {len(d['seeds'])} seeds, chosen to finish "
            "within about 15 minutes on 2 cores (numba's first compilation included; "
            "report.md records the task times); --n scales it."))
    p.add_argument("--out", default="experiment", help="output folder (default experiment/)")
    p.add_argument("--config", default=None, metavar="TOML",
                   help="a config.toml (as written by an earlier run) with any of the options; "
                        "the flags below win")
    p.add_argument("--n", type=int, default=None, help=f"grains per sample (default {d['n']})")
    p.add_argument("--seeds", default=None,
                   help=f"seeds, comma separated (default {','.join(map(str, d['seeds']))})")
    p.add_argument("--alphas", default=None, help="coated mass fractions, comma separated "
                   f"(default {','.join(f'{a:g}' for a in d['alphas'])})")
    p.add_argument("--sizes", default=None, help="extra sample sizes of the finite-size line, "
                   "comma separated (default none: each size repeats the slump and "
                   "compression grids)")
    p.add_argument("--no-rigidity", dest="rigidity", action="store_const", const=False,
                   default=None, help="skip the rigidity criteria")
    p.add_argument("--workers", type=int, default=None,
                   help="N: a Dask LocalCluster of N worker processes; 0: the tasks one after "
                        "another in this process (default: one worker per core; the samples "
                        "are small, each task runs on one core). Always through the resumable "
                        "store OUT/store/experiment")
    p.add_argument("--scheduler", default=None,
                   help="run the tasks on this Dask scheduler (tcp://host:8786 or a "
                        "scheduler file), through the same store")
    p.add_argument("--force", action="store_true", help="recompute tasks already in the store")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _ints(text, option):
    from ._mechanics_options import parse_floats

    vals = parse_floats(text, option)
    bad = [v for v in vals if int(v) != v]
    if bad:
        raise ValueError(f"{option}: got {text!r}; expected comma-separated integers")
    return [int(v) for v in vals]


def resolve_args(args) -> dict:
    """The checked configuration: defaults, then ``--config``, then the flags; the errors
    name the option or the config key."""
    import re

    from ..studies.experiment.config import read_config, resolve
    from ._mechanics_options import parse_floats

    given = read_config(args.config) if args.config is not None else {}
    over = {"n": args.n, "rigidity": args.rigidity,
            "seeds": _ints(args.seeds, "--seeds") if args.seeds is not None else None,
            "alphas": parse_floats(args.alphas, "--alphas") if args.alphas is not None
            else None,
            "sizes": _ints(args.sizes, "--sizes") if args.sizes is not None else None}
    try:
        return resolve(given, **over)
    except ValueError as exc:
        where = "--config" if args.config else "option"
        msg = str(exc)
        for flag in ("n", "seeds", "alphas", "sizes"):
            m = re.match(rf"\[experiment\] ({flag}(\[\d+\])?): (.*)", msg, re.S)
            if m and over.get(flag) is not None:
                raise ValueError(f"--{m.group(1)}: {m.group(3)}") from None
        raise ValueError(f"{where}: {msg}") from None


def run(args) -> int:
    import math

    from ..resources import check_memory
    from ..studies.experiment import run_experiment, to_toml
    from . import _checks as ck

    cfg = resolve_args(args)
    ck.workers(args.workers)
    ck.check_output_dir(args.out, "--out")
    e = cfg["experiment"]
    for n in (e["n"], *e["sizes"]):
        # the bulk packing carved from has 1.3 x n grains
        check_memory("mechanics", math.ceil(1.3 * n), f"--n {n} (a bulk of 1.3 x n)")
    out = Path(args.out)
    target = out / "config.toml"
    if args.config is not None and target.exists() and \
            Path(args.config).resolve() == target.resolve() and \
            target.read_text() != to_toml(cfg):
        raise ValueError(f"--config: {args.config} is the config.toml this run writes, and the "
                         "flags change it; copy it elsewhere first (an input is never "
                         "overwritten)")
    ck.note_replaced_run(out, "report.md")
    cmd = "gelgrain " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else None
    res = run_experiment(cfg, out, workers=args.workers, scheduler=args.scheduler,
                         progress=not args.quiet, force=args.force, command=cmd)
    for r in res["threshold_rows"]:
        m, s = r["gelgrain_mean"], r["gelgrain_std"]
        if math.isfinite(s) and abs(s) <= 1e-9 * abs(m):
            s = 0.0  # equal over seeds, up to rounding
        val = "n/a" if not math.isfinite(m) else (f"{m:.3g}" + (f" ± {s:.2g}"
                                                               if math.isfinite(s) else ""))
        print(f"  {r['label']}: {val}" + (f" (paper {r['paper']})" if r["paper"] else ""))
    print(f"wrote {out}/report.md, config.toml, the tables, figure1_slump.png, "
          f"figure2_compression.png, figure3_deformation.png and slump_views.gsd "
          f"({res['n_tasks']} tasks, {res['wall_time_s']:.1f} s)")
    return 0
