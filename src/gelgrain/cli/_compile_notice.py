"""One line on stderr when a command starts compiling numba kernels.

A first run spends a minute or two in numba compiling the engine before any progress can show;
the line says so at the moment it starts (numba's ``numba:compile`` event fires only on a
cache miss), so a command refused by its checks, or run on a warm cache, prints nothing.
"""

from __future__ import annotations

import contextlib
import sys

from numba.core import event
from tqdm import tqdm

from .._config import CACHE


class _FirstCompile(event.Listener):
    def __init__(self):
        self.said = False

    def on_start(self, ev):
        if self.said:
            return
        disp = ev.data.get("dispatcher")
        module = getattr(getattr(disp, "py_func", None), "__module__", "") or ""
        if not module.startswith("gelgrain."):
            return
        self.said = True
        # tqdm.write: a line of its own above a progress bar already drawn
        if CACHE:
            tqdm.write("Compiling gelgrain's numba kernels: first run on this machine only, "
                       "about 1-2 minutes on 2 cores; later runs load them from the cache.",
                       file=sys.stderr)
        else:
            tqdm.write("Compiling gelgrain's numba kernels (numba's cache is off: "
                       "GELGRAIN_NUMBA_CACHE=0), about 1-2 minutes on 2 cores.",
                       file=sys.stderr)

    def on_end(self, ev):
        pass


@contextlib.contextmanager
def compile_notice():
    """Within the block, the first compile of a gelgrain kernel prints one line on stderr."""
    with event.install_listener("numba:compile", _FirstCompile()):
        yield
