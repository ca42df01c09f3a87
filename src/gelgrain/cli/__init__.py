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

# module names inside gelgrain.cli providing add_parser(subparsers)
# commands that only read and write files: no numba kernel runs
FILE_COMMANDS = ("labdata", "export-lammps")
COMMANDS = ["pack", "rigidity", "export-lammps", "reproduce", "labdata", "sweep", "elasticity",
            "slump", "compress", "shear", "rate", "repose"]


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
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    if args.command not in FILE_COMMANDS:
        _say_if_compiling()
    try:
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


def _say_if_compiling() -> None:
    """One line before a first run, which spends its first minute or two in numba compiling the
    engine (FIRE's kernel alone ~40 s on 2 cores) with no progress to show."""
    from .._config import CACHE, kernel_cached
    from .._kernels.fire import fire_minimize

    if not CACHE:
        print("numba's cache is off (GELGRAIN_NUMBA_CACHE=0): compiling gelgrain's kernels "
              "first, about 1-2 minutes on 2 cores.", file=sys.stderr)
    elif not kernel_cached(fire_minimize):
        print("Compiling gelgrain's numba kernels: first run on this machine only, about 1-2 "
              "minutes on 2 cores; later runs load them from the cache.", file=sys.stderr)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
