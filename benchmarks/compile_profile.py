"""Which numba kernels a command compiles on a cold cache, how many specializations, how long.

Runs one gelgrain command in this process with an empty ``NUMBA_CACHE_DIR`` and numba's compile
events recorded, then prints a table: kernel, specializations (one per distinct argument type
signature), CPU seconds of the compiling thread (nested callees included in their caller's
time; CPU time, so that other load on the machine does not count), sorted by time.

    python benchmarks/compile_profile.py reproduce --n 2000 --configs 1 --replacements 1 \
        --rigidity-alphas 0.6 --out /tmp/cp

The first line of the table is the whole command's wall time; the total of the top-level compile
times is what a first run pays over a warm one.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from collections import defaultdict

if "NUMBA_CACHE_DIR" not in os.environ:  # must be set before numba is imported
    os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="gelgrain-cold-cache-")

from numba.core import event


class _Recorder(event.Listener):
    def __init__(self):
        self.stack = []
        self.rows = defaultdict(lambda: [0, 0.0, 0.0])  # name -> [count, total s, top-level s]

    def on_start(self, ev):
        self.stack.append(time.thread_time())

    def on_end(self, ev):
        t = time.thread_time() - self.stack.pop()
        disp = ev.data.get("dispatcher")
        name = getattr(getattr(disp, "py_func", None), "__qualname__", str(disp))
        mod = getattr(getattr(disp, "py_func", None), "__module__", "")
        row = self.rows[f"{mod.replace('gelgrain._kernels.', '')}.{name}"]
        row[0] += 1
        row[1] += t
        if not self.stack:
            row[2] += t


def main(argv):
    from gelgrain.cli import main as cli_main

    rec = _Recorder()
    t0 = time.perf_counter()
    with event.install_listener("numba:compile", rec):
        code = cli_main(argv)
    wall = time.perf_counter() - t0
    top = sum(r[2] for r in rec.rows.values())
    print(f"\n{'kernel':58s} {'specs':>5s} {'s (incl.)':>9s} {'s (top)':>8s}")
    print(f"{'whole command (wall)':58s} {'':5s} {wall:9.1f}")
    print(f"{'all top-level compiles':58s} {sum(r[0] for r in rec.rows.values()):5d} "
          f"{'':9s} {top:8.1f}")
    for name, (n, t, tt) in sorted(rec.rows.items(), key=lambda kv: -kv[1][1]):
        print(f"{name[:58]:58s} {n:5d} {t:9.2f} {tt:8.2f}")
    _print_duplicate_specializations()
    return code


def _print_duplicate_specializations():
    """Kernels compiled for more than one argument signature (each one is a full compile)."""
    import importlib
    import pkgutil

    import numba

    import gelgrain._kernels as kernels

    print("\nkernels with several specializations:")
    prefix = "gelgrain._kernels."
    for info in pkgutil.walk_packages(kernels.__path__, prefix):  # fire/ is a package
        mod = importlib.import_module(info.name)
        for name, obj in vars(mod).items():
            if (isinstance(obj, numba.core.registry.CPUDispatcher) and len(obj.signatures) > 1
                    and obj.__module__ == info.name):
                for sig in obj.signatures:
                    print(f"  {info.name[len(prefix):]}.{name}: {sig}")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]) or 0)
