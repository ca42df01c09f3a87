"""``gelgrain reproduce``: the paper's percolation study (figures 4 and 5) in one command."""

from __future__ import annotations

import shlex
import sys
import tomllib
from pathlib import Path

DEFAULTS = {"n": 10000, "configs": 3, "replacements": 5, "alphas": "0.05:1.0:0.05",
            "rc": [1.05, 1.02, 1.10], "threshold": 6, "seed": 1, "out": "results",
            "mixture": "equal", "fraction": "number", "placement": "auto", "pebble": None,
            "rigidity": True, "rigidity_draws": 1, "rigidity_alphas": None,
            "rigidity_configs": 1, "rigidity_max_steps": 10000}
#: rigidity alphas used when neither --alphas nor --rigidity-alphas is given (every other alpha
#: of the default grid: the relaxations near the threshold dominate the run time)
DEFAULT_RIGIDITY_ALPHAS = "0.1:1.0:0.1"


def parse_alphas(text, option: str = "--alphas") -> list[float]:
    """``"start:stop:step"`` (stop included) or a comma-separated list, or a list of numbers."""
    want = "start:stop:step, e.g. 0.05:1.0:0.05, or a list 0.2,0.3"
    try:
        if isinstance(text, (list, tuple)):
            return [float(v) for v in text]
        text = str(text).strip()
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError
            a, b, s = (float(x) for x in parts)
        else:
            return [float(x) for x in text.split(",") if x.strip()]
    except (TypeError, ValueError):
        raise ValueError(f"{option}: got {text!r}; expected {want}") from None
    if s <= 0 or b < a:
        raise ValueError(f"{option}: got {text!r}; expected step > 0 and stop >= start")
    m = round((b - a) / s)
    vals = [a + k * s for k in range(m + 1) if a + k * s <= b + 1e-9]
    return [round(v, 10) for v in vals]


def add_parser(sub):
    p = sub.add_parser(
        "reproduce", help="reproduce the paper's percolation figures 4 and 5",
        description=(
            "Build packings with the paper's protocol, replace grains by coated ones at each "
            "alpha, and measure connectivity clusters (beta_c, Z), the rigid proxy (>= 6 coated "
            "contacts; beta_r) and exact periodic wrapping, by one Newman-Ziff pass per "
            "replacement draw. Writes percolation.csv, beta_c.png, beta_r.png, 3D cluster views, "
            "GSD snapshots and report.md under --out, and the rigidity study (rigidity.csv, "
            "rigidity.png: the proxy against the central-force and frictional pebble games, "
            "and the shear and Young's moduli of the coated spring network and of the packing "
            "relaxed with the attraction on) on a subset of the samples (see --rigidity-*; "
            "--no-rigidity skips it). Default N = 10000 grains: large enough "
            "for clear curves (finite-size width of the transition ~N^(-1/(3 nu)) ~ 0.03 in "
            "alpha) while the percolation study takes about 10 s on 2 cores once numba's "
            "cache is warm (the first run adds 1-2 minutes of compilation); the default "
            "rigidity study (1 packing x 1 draw x 10 alphas) adds 10-60 s per alpha, most of it "
            "FIRE relaxing the packing with attraction near the threshold (--no-rigidity skips "
            "it). Packings are cached under OUT/packings and reused on the next run with the "
            "same parameters."),
    )
    p.add_argument("--config", help="TOML file with any of the options below (keys n, configs, "
                   "replacements, alphas, rc, threshold, seed, out); command-line flags win")
    p.add_argument("--n", type=int, help=f"grains per packing (default {DEFAULTS['n']})")
    p.add_argument("--configs", type=int, help="number of packings (default 3)")
    p.add_argument("--replacements", type=int, help="replacement draws per packing (default 5)")
    p.add_argument("--alphas", help="coated number fractions, start:stop:step or a list "
                   "(default 0.05:1.0:0.05)")
    p.add_argument("--rc", type=float, nargs="+", help="contact factor(s) r_c; several values "
                   "make a sensitivity sweep, the first is the primary one "
                   "(default 1.05 1.02 1.10)")
    p.add_argument("--threshold", type=int, help="coated contacts of a rigid grain (default 6)")
    p.add_argument("--seed", type=int, help="root random seed (default 1)")
    p.add_argument("--out", help="output directory (default results/)")
    p.add_argument("--mixture", help="equal (the paper's simulation: one Gaussian, CV 0.2, "
                   "equal densities; default), experiment (the paper's two sands: Tohoku "
                   "Silica Sand No. 5 and Kinetic Sand, each its own sizes and density; species "
                   "drawn before packing) or a TOML file defining [uncoated] and [coated] "
                   "(name, density, sizes)")
    p.add_argument("--fraction", choices=("number", "volume", "mass"),
                   help="basis of --alphas and of every table and figure (default number); "
                   "outside the default study percolation.csv gains a 'fraction' column and "
                   "the realised number/volume/mass fractions")
    p.add_argument("--placement", choices=("auto", "replace", "draw"),
                   help="replace grains after packing (equal sizes only) or draw species "
                   "before packing (default auto: replace for equal sizes)")
    p.add_argument("--pebble", nargs="+", choices=("none", "central", "frictional"),
                   help="pebble games on the coated network of every sample (default: none "
                   "for --mixture equal, central and frictional otherwise)")
    p.add_argument("--no-rigidity", dest="rigidity", action="store_const", const=False,
                   default=None, help="skip the rigidity study (rigidity.csv, rigidity.png)")
    p.add_argument("--rigidity-draws", type=int, help="replacement draws per packing in the "
                   "rigidity study (default 1): proxy, central and frictional pebble games, "
                   "moduli of the coated spring network and of the packing relaxed with the "
                   "attraction on")
    p.add_argument("--rigidity-configs", type=int, help="packings in the rigidity study, the "
                   "first ones (default 1: the relaxations with attraction near the threshold "
                   "take tens of seconds each at N = 10^4)")
    p.add_argument("--rigidity-max-steps", type=int, help="FIRE step cap of the relaxation "
                   "with attraction (default 10000; near the threshold at N = 10^4 FIRE needs "
                   "1-3 x 10^4 steps to max |F| < 1e-6, and the cap bounds the run time; "
                   "rigidity.csv reports the converged fraction)")
    p.add_argument("--rigidity-alphas", help="alphas of the rigidity study, a subset of "
                   f"--alphas (default {DEFAULT_RIGIDITY_ALPHAS} with the default --alphas, "
                   "else all of --alphas)")
    p.add_argument("--packings", nargs="+", metavar="GSD",
                   help="analyse these GSD packings instead of generating --configs packings")
    p.add_argument("--scheduler", default=None,
                   help="run the configurations as tasks on this Dask scheduler "
                        "(tcp://host:8786 or a scheduler file), through the resumable store "
                        "OUT/store")
    p.add_argument("--workers", type=int, default=None,
                   help="run the configurations on a local Dask cluster of this many worker "
                        "processes (0: serially, still through the resumable store OUT/store)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


def resolve(args) -> dict:
    """Options from built-in defaults, then the TOML file, then explicit flags."""
    opts = dict(DEFAULTS)
    if args.config:
        path = Path(args.config)
        try:
            with open(path, "rb") as fh:
                cfg = tomllib.load(fh)
        except FileNotFoundError:
            raise FileNotFoundError(f"--config: {str(path)!r} does not exist") from None
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"--config: {path} is not valid TOML ({exc})") from exc
        cfg = cfg.get("reproduce", cfg)
        bad = set(cfg) - set(DEFAULTS)
        if bad:
            raise ValueError(f"--config: unknown key(s) {sorted(bad)}; expected "
                             f"{sorted(DEFAULTS)}")
        opts.update(cfg)
    for key in DEFAULTS:
        v = getattr(args, key, None)
        if v is not None:
            opts[key] = v
    rc = opts["rc"]
    opts["rc"] = [float(rc)] if isinstance(rc, (int, float)) else [float(v) for v in rc]
    if opts["rigidity_alphas"] is None and opts["alphas"] == DEFAULTS["alphas"]:
        opts["rigidity_alphas"] = DEFAULT_RIGIDITY_ALPHAS
    opts["alphas"] = parse_alphas(opts["alphas"])
    if opts["rigidity_alphas"] is not None:
        opts["rigidity_alphas"] = parse_alphas(opts["rigidity_alphas"], "--rigidity-alphas")
    check_options(opts, args)
    return opts


def check_options(opts: dict, args) -> None:
    """Refuse values that mean nothing, naming the option, before anything is written."""
    from . import _checks as ck

    a = opts["alphas"]
    if len(set(a)) < 2:
        raise ValueError(f"--alphas: got {len(set(a))} distinct value(s) {a}; a threshold "
                         "crossing needs at least 2 coated fractions")
    bad = [v for v in a if not 0.0 <= v <= 1.0]
    if bad:
        raise ValueError(f"--alphas: got {bad}; expected coated fractions in [0, 1]")
    ck.contact_threshold(opts["threshold"], "--threshold")
    ck.mixture(opts["mixture"])
    ra = opts["rigidity_alphas"]
    if ra is not None:
        bad = [v for v in ra if not any(abs(v - x) < 1e-9 for x in a)]
        if bad or not ra:
            raise ValueError(f"--rigidity-alphas: got {bad or ra}; expected a non-empty "
                             f"subset of --alphas {a}")
    ck.nonnegative_int(opts["seed"], "--seed")
    ck.positive_int(opts["configs"], "--configs")
    ck.positive_int(opts["replacements"], "--replacements")
    ck.nonnegative_int(opts["rigidity_max_steps"], "--rigidity-max-steps")
    ck.positive_int(opts["rigidity_draws"], "--rigidity-draws")
    if opts["rigidity_draws"] > opts["replacements"]:
        raise ValueError(f"--rigidity-draws: got {opts['rigidity_draws']}; expected at most "
                         f"--replacements = {opts['replacements']} (the study's draws)")
    ck.positive_int(opts["rigidity_configs"], "--rigidity-configs")
    for rc in opts["rc"]:
        if not rc >= 1.0:
            raise ValueError(f"--rc: got {rc}; expected contact factors >= 1")
    if args.packings is None:
        from ..resources import check_memory

        ck.grain_count(opts["n"], "--n")
        check_memory("reproduce", opts["n"])
    ck.workers(args.workers)
    ck.check_output_dir(opts["out"], "--out")


def _fm(v) -> str:
    return "none" if v is None else f"{v:.3f}"


def _pebble(opts) -> list[str]:
    v = opts["pebble"]
    if v is None:
        return [] if str(opts["mixture"]) == "equal" else ["central", "frictional"]
    v = [v] if isinstance(v, str) else list(v)
    return [k for k in v if k != "none"]


def run(args) -> int:
    from ..studies.percolation import StudyParams, reproduce
    from ._checks import note_replaced_run

    opts = resolve(args)
    note_replaced_run(opts["out"], "percolation.csv")
    params = StudyParams(n=opts["n"], n_configs=opts["configs"],
                         n_replacements=opts["replacements"], alphas=opts["alphas"],
                         rcs=opts["rc"], threshold=opts["threshold"],
                         mixture=str(opts["mixture"]), fraction=opts["fraction"],
                         placement=opts["placement"], pebble=_pebble(opts),
                         rigidity=bool(opts["rigidity"]), rigidity_draws=opts["rigidity_draws"],
                         rigidity_configs=opts["rigidity_configs"],
                         rigidity_max_steps=opts["rigidity_max_steps"],
                         rigidity_alphas=opts["rigidity_alphas"])
    cmd = "gelgrain " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else None
    meta = reproduce(params, seed=opts["seed"], out=opts["out"], progress=not args.quiet,
                     packing_files=args.packings, command=cmd, scheduler=args.scheduler,
                     workers=args.workers)
    t = meta["tables"][params.rcs[0]]
    out = Path(opts["out"])
    print(f"wrote {out / 'percolation.csv'}, {out / 'report.md'} and figures "
          f"({meta['wall_time_s']:.1f} s, {meta['packings_reused']} packing(s) reused)")
    for key, th in meta.get("thresholds", {}).items():
        eq = meta.get("equal_model", {}).get("thresholds", {}).get(key, {}).get("number")
        print(f"  threshold {key}: mass fraction {_fm(th['mass'])} (number {_fm(th['number'])})"
              + (f"; equal-size model {_fm(eq)}" if "equal_model" in meta else ""))
    rig = meta.get("rigidity")
    if rig:
        th = rig["thresholds"]
        print(f"wrote {out / 'rigidity.csv'}, {out / 'rigidity.png'} ({rig['n_samples']} "
              f"samples, {rig['time_s']:.1f} s); thresholds: "
              + ", ".join(f"{k} {_fm(th[k])}" for k in ("beta_proxy", "beta_central",
                                                       "beta_frictional", "G_network",
                                                       "G_relaxed")))
    xname = "alpha" if params.legacy else f"alpha_{params.fraction}"
    for r in t:
        if any(abs(r["alpha"] - a) < 1e-9 for a in (0.2, 0.3, 0.4, 0.5, 0.6)):
            print(f"  {xname} = {r['alpha']:.2f}: beta_c = {r['beta_c_mean']:.3f} ± "
                  f"{r['beta_c_std']:.3f}, Z = {r['z_cluster_mean']:.3f}, beta_r = "
                  f"{r['beta_r_mean']:.3f} ± {r['beta_r_std']:.3f}")
    return 0
