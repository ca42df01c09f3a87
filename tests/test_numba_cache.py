"""numba's on-disk cache and kernels called directly from a fresh process.

As a cached serial kernel calling ``fire._resort_build`` (a serial kernel whose callees run
parallel regions), ``fire.resort_and_build``, compiled in a process that loaded
``_resort_build`` from the cache, crashes when loaded as the first numba call of the next
process ("LLVM ERROR: Symbol not found: allocate_sched" or a segfault; docs/architecture.md,
numba pitfalls): in the sequence below the third process exited -11 every time on this
project's machine. So it is Python calling ``_resort_build`` after starting numba's threading
layer.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent("""
    import sys
    import numpy as np
    from gelgrain._kernels import cells as kc
    from gelgrain._kernels import fire as kf
    fn = getattr(kf, sys.argv[1])
    rng = np.random.default_rng(0)
    n = 3000
    L = (n * np.pi / 6 / 0.6) ** (1 / 3)
    xd = np.column_stack([rng.uniform(-L / 2, L / 2, (n, 3)), np.full(n, 0.5)])
    h = np.diag([L, L, L])
    out = fn(xd, n, np.zeros((n, 3), np.int64), np.zeros(n, np.int64), np.zeros((n, 3)),
             np.arange(n), h, kc.cell_grid(h, 1.3), 1.0, 0.3, 0)
    print("status", out[10], "pairs", out[7].shape[0])
""")


@pytest.mark.slow
def test_resort_and_build_from_cache_in_fresh_processes(tmp_path):
    """The kernel compiled by one process (as FIRE compiles it), then the wrapper called first
    in two more processes on the same cache (the second loads everything from it): both run
    and agree."""
    script = tmp_path / "build.py"
    script.write_text(SCRIPT)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"),
           "GELGRAIN_NUMBA_CACHE": "1"}
    outs = []
    for fn in ("_resort_build", "resort_and_build", "resort_and_build"):
        r = subprocess.run([sys.executable, str(script), fn], env=env, capture_output=True,
                           text=True, timeout=600)
        assert r.returncode == 0, f"{fn}: exit {r.returncode}\n{r.stderr[-2000:]}"
        outs.append(r.stdout.strip().splitlines()[-1])
    assert outs[0].startswith("status 0 pairs ")
    assert outs[0] == outs[1] == outs[2]


def test_kernel_cached_follows_numbas_cache_and_the_cli_says_it_compiles(tmp_path):
    """kernel_cached is False for a cache=True kernel never compiled into this cache directory
    and True once its first call wrote it; a CLI command on an empty cache says that it is
    compiling before any work."""
    mod = tmp_path / "tiny_kernel.py"
    mod.write_text("from numba import njit\n\n@njit(cache=True)\ndef f(x):\n    return x + 1\n")
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import tiny_kernel as t; "
            "from gelgrain._config import kernel_cached as k; "
            "a = k(t.f); t.f(1); print(a, k(t.f))")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path)], env=env,
                         capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "True"]
    r = subprocess.run([sys.executable, "-m", "gelgrain.cli", "pack", "--n", "-5"], env=env,
                       capture_output=True, text=True)
    assert r.returncode != 0
    assert "Compiling gelgrain's numba kernels: first run" in r.stderr
