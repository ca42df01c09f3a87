"""Output helpers of the mechanics CLI commands: CSV tables, GSD trajectories, common options."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from .._version import __version__
from ..io.atomic import atomic_write

__all__ = ["add_common", "params_from_args", "write_csv", "write_json", "write_trajectory"]


def write_csv(path, rows: list, header: dict | None = None) -> Path:
    """Write dict rows as CSV (atomic), with ``# key: value`` comment lines for ``header``."""
    path = Path(path)
    keys = list(rows[0]) if rows else []
    with atomic_write(path) as tmp, open(tmp, "w", newline="") as fh:
        for k, v in {"gelgrain_version": __version__, **(header or {})}.items():
            fh.write(f"# {k}: {json.dumps(v, default=str)}\n")
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow(r)
    return path


def write_json(path, obj) -> Path:
    with atomic_write(path) as tmp, open(tmp, "w") as fh:
        json.dump(obj, fh, indent=1, default=str)
    return Path(path)


def write_trajectory(path, frames) -> Path:
    """All ``frames`` (Packings) into one GSD file, written to a temporary name then renamed."""
    from ..io.gsd import write_packing

    path = Path(path)
    with atomic_write(path) as tmp:
        write_packing(tmp, frames[0], mode="w")
        for f in frames[1:]:
            write_packing(tmp, f, mode="a")
    return path


def add_common(p, n_default: int, shape_default: str = "cylinder"):
    """Sample and model options shared by slump/compress/shear/rate."""
    p.add_argument("--n", type=int, default=n_default,
                   help=f"grains in the sample (default {n_default})")
    p.add_argument("--shape", choices=["cylinder", "block"], default=shape_default)
    p.add_argument("--seed", type=int, default=1, help="seed of the bulk packing and the draw")
    p.add_argument("--bulk", default=None, help="GSD bulk packing to carve from (default: "
                   "generate one with the paper protocol)")
    p.add_argument("--gravity", type=float, default=0.05,
                   help="G = grain weight / k_att (r_c - 1) <d> (default 0.05)")
    p.add_argument("--tau", type=float, default=None, help="bond lifetime [gamma/k] (default: "
                   "none)")
    p.add_argument("--k-att", type=float, default=0.1)
    p.add_argument("--rc", type=float, default=1.05)
    p.add_argument("--k-wall", type=float, default=1.0)
    p.add_argument("--dt", type=float, default=0.1)
    p.add_argument("--out", default=".", help="output folder (default .)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def params_from_args(args):
    from .simulation import MechanicsParams

    return MechanicsParams(k_att=args.k_att, rc=args.rc, k_wall=args.k_wall,
                           gravity=args.gravity, tau=args.tau, dt=args.dt, seed=args.seed)


def bulk_from_args(args):
    if args.bulk is None:
        return None
    from ..packing import Packing

    return Packing.load(args.bulk)
