"""numba's on-disk cache and kernels called directly from a fresh process.

As a cached serial kernel calling ``fire.lists._resort_build`` (a serial kernel whose callees run
parallel regions), ``fire.lists.resort_and_build``, compiled in a process that loaded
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
    from gelgrain._kernels.fire import lists as kfl
    fn = getattr(kfl, sys.argv[1])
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



def test_cli_says_when_it_compiles_and_only_then(tmp_path):
    """The first compile of a gelgrain kernel inside a command prints one line on stderr; the
    same kernel loaded from the cache by a second process prints nothing, and so does a
    command refused by its checks before any kernel runs."""
    code = ("import numpy as np; from gelgrain.cli._compile_notice import compile_notice; "
            "from gelgrain._kernels.graph import degrees\n"
            "with compile_notice():\n"
            "    degrees(3, np.array([0, 1]), np.array([1, 2]), np.ones(2, np.bool_))\n"
            "    degrees(3, np.array([0, 1]), np.array([1, 2]), np.ones(2, np.bool_))\n")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    line = "Compiling gelgrain's numba kernels: first run"
    runs = [subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                           text=True, check=True).stderr for _ in range(2)]
    assert runs[0].count(line) == 1 and line not in runs[1]
    r = subprocess.run([sys.executable, "-m", "gelgrain.cli", "pack", "--n", "-5"],
                       env={**env, "NUMBA_CACHE_DIR": str(tmp_path / "empty")},
                       capture_output=True, text=True)
    assert r.returncode != 0 and r.stderr.startswith("Error: ") and line not in r.stderr
