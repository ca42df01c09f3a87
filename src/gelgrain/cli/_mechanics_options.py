"""Options shared by the commands of the simulated tests (slump, compress, shear, rate): the
argparse options, their validation into the options dict of
:mod:`gelgrain.studies.mechanical_tests`, and running a command's points."""

from __future__ import annotations

import math
from pathlib import Path

__all__ = ["add_common", "params_from_args", "parse_floats", "run_tests", "test_options"]


def add_common(p, n_default: int, shape_default: str = "cylinder", alphas: str = "",
               checkpoint: bool = False):
    """Sample, mixture, model and execution options shared by slump/compress/shear/rate."""
    p.add_argument("--n", type=int, default=n_default,
                   help=f"grains in the sample (default {n_default})")
    p.add_argument("--shape", choices=["cylinder", "block"], default=shape_default)
    p.add_argument("--alphas", default=alphas,
                   help=f"coated fractions (basis --fraction), comma separated (default {alphas})")
    p.add_argument("--fraction", choices=("number", "volume", "mass"), default="number",
                   help="basis of --alphas, converted to the coated number fraction with the "
                        "mixture's size distributions and densities (default number); tables "
                        "give alpha_<fraction> and alpha_number")
    p.add_argument("--mixture", default="equal",
                   help="equal (the paper's simulation: one size distribution, equal "
                        "densities, all fractions coincide), experiment (the paper's two sands: "
                        "species drawn before packing, one bulk per alpha) or FILE.toml "
                        "(default equal)")
    p.add_argument("--seed", type=int, default=1, help="seed of the bulk packing and the draw")
    p.add_argument("--bulk", default=None, help="GSD bulk packing to carve from (default: "
                   "generate one with the paper protocol, cached in OUT/bulk)")
    p.add_argument("--gravity", type=float, default=0.05,
                   help="G = grain weight / k_att (r_c - 1) <d> (default 0.05)")
    p.add_argument("--tau", type=float, default=None, help="bond lifetime [time] (default: "
                   "none)")
    p.add_argument("--friction", type=float, default=1.0,
                   help="factor on the repose-calibrated sliding friction and rolling "
                        "resistance of the grains and walls (default 1; 0: frictionless)")
    p.add_argument("--k-att", type=float, default=0.1,
                   help="stiffness of the coated-coated well [k] (default 0.1)")
    p.add_argument("--rc", type=float, default=1.05,
                   help="range of the well, r < r_c (d_i + d_j)/2 [dimensionless] (default 1.05)")
    p.add_argument("--k-wall", type=float, default=1.0,
                   help="stiffness of the floor and plates [k] (default 1)")
    p.add_argument("--dt", type=float, default=None,
                   help="velocity Verlet time step [time] (default: a fifteenth of the "
                        "shortest contact time; refused above a tenth)")
    p.add_argument("--out", default=".", help="output folder (default .)")
    p.add_argument("--workers", type=int, default=None,
                   help="run the tests as gelgrain.sweep tasks on a Dask LocalCluster of N "
                        "worker processes (0: serially), results in the resumable store "
                        "OUT/store/<command> (a re-run skips finished tests)")
    p.add_argument("--scheduler", default=None,
                   help="run the tests on an existing Dask cluster (tcp://host:8786 or a "
                        "scheduler file), through the store OUT/store/<command>")
    p.add_argument("--force", action="store_true", help="recompute tests already in the store")
    if checkpoint:
        p.add_argument("--checkpoint", type=int, default=None, metavar="K",
                       help="save each test to OUT/checkpoints every K steps and resume from "
                            "there after a crash (bit-identical result)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def parse_floats(text: str, name: str) -> list[float]:
    """Comma-separated numbers; a clear error naming the option otherwise."""
    try:
        vals = [float(t) for t in str(text).split(",") if t.strip()]
    except ValueError:
        raise ValueError(f"{name}: got {text!r}; expected comma-separated numbers") from None
    if not vals:
        raise ValueError(f"{name}: empty; expected at least one value")
    return vals


def params_from_args(args, **override):
    """The :class:`gelgrain.mechanics.MechanicsParams` of the parsed options."""
    from ..mechanics.simulation import MechanicsParams

    kw = {"k_att": args.k_att, "rc": args.rc, "k_wall": args.k_wall, "gravity": args.gravity,
          "tau": args.tau, "dt": args.dt, "seed": args.seed, "friction": args.friction}
    kw.update(override)
    return MechanicsParams(**kw)


def test_options(args, test: str, command: str, **settings) -> dict:
    """The JSON options dict of :mod:`gelgrain.studies.mechanical_tests` from parsed CLI
    arguments (validated here, so bad input fails before anything runs)."""
    from ..mechanics.samples import MIN_GRAINS
    from ..mixture import check_fraction_kind, get_mixture
    from . import _checks as ck

    if args.n < MIN_GRAINS:
        raise ValueError(f"--n: {args.n} grains; expected at least {MIN_GRAINS}")
    ck.nonnegative_int(args.seed, "--seed")
    ck.model_values(args)
    ck.at_least(args.friction, "--friction", 0.0, what="a friction factor")
    ck.mixture(args.mixture)
    ck.positive_int(getattr(args, "checkpoint", None), "--checkpoint")
    ck.workers(args.workers)
    if args.bulk is not None:
        ck.check_input_file(args.bulk, "--bulk")
    ck.check_output_dir(args.out, "--out")
    from ..resources import check_memory

    # the bulk packing carved from has 1.3 x --n grains (studies.mechanical_tests.tasks._bulk_n)
    check_memory("mechanics", math.ceil(1.3 * args.n), f"--n {args.n} (a bulk of 1.3 x --n)")
    mix = get_mixture(args.mixture)
    prm = params_from_args(args).as_dict()
    prm.pop("pair_params")
    # each sand's density relative to the uncoated one's (the reduced mass unit)
    prm["density"] = {"uncoated": 1.0, "coated": mix.coated.density / mix.uncoated.density}
    opts = {"test": test, "command": command, "n": int(args.n), "shape": args.shape,
            "seed": int(args.seed), "bulk": str(Path(args.bulk).resolve()) if args.bulk else None,
            "params": prm, "mixture": mix.to_dict(), "mixture_name": mix.name,
            "fraction": check_fraction_kind(args.fraction), "out": str(Path(args.out).resolve()),
            "checkpoint_every": getattr(args, "checkpoint", None), **settings}
    return opts


def run_tests(args, test: str, command: str, points: list, **settings) -> tuple:
    """Validate the options, run the points (in process or as sweep tasks) and make the output
    folder; returns ``(opts, rows, akey)`` with ``akey`` the alpha column name."""
    from ..studies.mechanical_tests import tasks

    opts = test_options(args, test, command, **settings)
    Path(opts["out"]).mkdir(parents=True, exist_ok=True)
    rows = tasks.run_points(opts, points, workers=args.workers, scheduler=args.scheduler,
                          progress=not args.quiet, force=args.force)
    return opts, rows, tasks.alpha_key(opts["fraction"])
