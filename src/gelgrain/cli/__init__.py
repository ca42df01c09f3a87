"""Command-line interface: ``gelgrain <command> ...``.

Each subcommand lives in its own module of this package and registers itself through
``add_parser(subparsers)``; it only parses arguments, calls the public API and writes files.
Errors print ``Error: ...`` and exit 1; ``--debug`` shows the traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .._version import __version__
from ._compile_notice import compile_notice

# module names inside gelgrain.cli providing add_parser(subparsers)
COMMANDS = ["pack", "coat", "rigidity", "export-lammps", "reproduce", "labdata", "sweep",
            "elasticity", "slump", "compress", "shear", "rate", "repose", "experiment"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gelgrain",
        description="Simulate and analyse gel-like granular mixtures (coated + uncoated grains).",
    )
    parser.add_argument("--version", action="version", version=f"gelgrain {__version__}")
    parser.add_argument("--debug", action="store_true", help="show full tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name.replace('-', '_')}").add_parser(sub)
    for p in sub.choices.values():  # one --threads for every command
        p.add_argument("--threads", type=int, default=None, metavar="N",
                       help="threads of numba's parallel kernels in this process (default: "
                            "NUMBA_NUM_THREADS, all cores); Dask workers of --workers get "
                            "cores / workers each")
    return parser


def _threads(n):
    """A context that runs the command on ``n`` numba threads (None: numba's default)."""
    import contextlib

    if n is None:
        return contextlib.nullcontext()
    import numba

    from .._config import num_threads

    top = numba.config.NUMBA_NUM_THREADS
    if isinstance(n, bool) or not 1 <= n <= top:
        raise ValueError(f"--threads: got {n}; expected an integer in [1, {top}] (at most "
                         "NUMBA_NUM_THREADS, the cores numba may use)")
    return num_threads(n)


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    from ._log import run_log

    argv = sys.argv[1:] if argv is None else list(argv)
    with run_log(args, argv) as status:
        status["rc"] = rc = _run(args)
    return rc


def _run(args) -> int:
    try:
        with _threads(getattr(args, "threads", None)), compile_notice():
            rc = args.func(args)
    except KeyboardInterrupt:
        print("Interrupted.", file=sys.stderr)
        return 130
    except Exception as exc:
        if args.debug:
            raise
        print(f"Error: {exc}", file=sys.stderr)
        return 1
    return 0 if rc is None else int(rc)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
