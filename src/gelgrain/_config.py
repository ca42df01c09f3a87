"""Numba decorator flags shared by every kernel, and a thread-count context manager.

Kernels import ``NJIT`` and ``NJIT_PAR`` from here so that caching and fastmath flags are set in
one place. ``fastmath`` is enabled without ``nnan``/``ninf`` so that a non-finite value is still
detected by the wrappers (STUMPY's convention).
"""

from __future__ import annotations

import contextlib
import os

import numba
import numpy as np

FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}
CACHE = os.environ.get("GELGRAIN_NUMBA_CACHE", "1") != "0"

# Number of force-accumulation chunks of the half-list force kernel (each has its own force
# buffer). A fixed number, not the thread count, so results are bitwise identical whatever the
# number of threads (for the mechanics engine, set GELGRAIN_FORCE_CHUNKS to the core count on a
# many-core machine).
# The value is compiled into the cached kernels: after changing it, clear numba's cache
# (`make clean-cache`) or run with GELGRAIN_NUMBA_CACHE=0. Bitwise reproducibility holds on one
# machine and installation: fastmath lets the compiler reassociate sums differently on another
# CPU (e.g. AVX2 vs AVX-512), which changes FIRE trajectories at rounding level.
# (This fixed value is the mechanics engine's; FIRE and the overdamped dynamics take theirs from
# force_chunks below, at run time.)
FORCE_CHUNKS = max(1, int(os.environ.get("GELGRAIN_FORCE_CHUNKS", "2")))

# FIRE / overdamped: at most this many force chunks (see force_chunks)
MAX_FORCE_CHUNKS = 64


def force_chunks(n: int) -> int:
    """Number of force chunks of FIRE and the overdamped dynamics for ``n`` particles.

    ``GELGRAIN_FORCE_CHUNKS`` if set, else as many as the machine has CPUs (``os.cpu_count()``,
    at most 64), but no more than 0.5 n^(1/3), about the number of cell layers across the box
    at phi ~ 0.65 (the chunks are slabs of cell layers; a chunk's head, the rows whose forces
    go to its buffer, spans about the layer the previous chunk's pairs reach into,
    :func:`gelgrain._kernels.pair.chunk_heads`, so thinner chunks would be mostly head: 16
    chunks at N = 32768 cost 7% of a 1-thread FIRE step over 2). It depends on the machine
    and on N, never on the thread count, so results are bitwise identical for any number of
    threads on one machine (and differ at rounding level between machines with different CPU
    counts, as they do between CPU models). On this project's 2-core machine it is 2 for
    every N >= 2."""
    env = os.environ.get("GELGRAIN_FORCE_CHUNKS")
    if env is not None:
        return max(1, int(env))
    cpus = min(os.cpu_count() or 1, MAX_FORCE_CHUNKS)
    root = round(max(n, 1) ** (1.0 / 3.0))  # integer cube root (4096 ** (1/3) is 15.99...)
    if root**3 > n:
        root -= 1
    layers = root // 2
    return max(1, min(2, cpus, n), min(cpus, layers))


NJIT = {"cache": CACHE, "fastmath": FASTMATH, "nogil": True}
NJIT_PAR = {"cache": CACHE, "fastmath": FASTMATH, "nogil": True, "parallel": True}
# Hot loops of the engine: numpy's error model (x / 0 gives inf or nan, caught by the callers'
# finiteness checks) instead of Python's, which puts a zero test and a ZeroDivisionError branch
# on every division and keeps LLVM from vectorising the loop.
NJIT_NP = {**NJIT, "error_model": "numpy"}

# Unsigned index constants for those loops: in numba ``4 * i`` with an unsigned ``i`` is
# signed (int64 literal), which brings back the negative-index wrap-around code; ``U4 * i``
# stays unsigned.
U1 = np.uint64(1)
U2 = np.uint64(2)
U3 = np.uint64(3)
U4 = np.uint64(4)


def parallel_and_serial(fn):
    """Two numba dispatchers of one kernel with ``prange`` loops: (parallel, serial).

    The serial one runs the same loops in order on the calling thread (``prange`` is
    ``range`` there): callers pick it when numba runs on one thread, since entering a
    parallel region costs about 2 us even then (3 regions per FIRE step: 3-4% of a step at
    N = 4096). Their results are bitwise the same (the kernels' chunks are fixed, not one
    per thread). The serial twin is a copy of the function under the name ``<name>_serial``,
    so that numba's on-disk cache, keyed by qualified name, keeps the two apart.
    """
    import types

    twin = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__ + "_serial",
                              fn.__defaults__, fn.__closure__)
    twin.__qualname__ = fn.__qualname__ + "_serial"
    twin.__doc__ = fn.__doc__
    twin.__module__ = fn.__module__
    return numba.njit(**NJIT_PAR)(fn), numba.njit(**NJIT)(twin)


def kernel_cached(dispatcher) -> bool:
    """Whether numba's on-disk cache holds ``dispatcher`` (a ``cache=True`` kernel) already, so
    that its first call loads machine code instead of compiling. False with the cache off."""
    cache = getattr(dispatcher, "_cache", None)
    path = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
    return path is not None and os.path.exists(path)


def get_num_threads() -> int:
    """Number of threads numba's parallel kernels use."""
    return numba.get_num_threads()


# threading layers that run a parallel region's iterations at once, one per thread, when
# there are no more iterations than threads (TBB may run them in turn)
_TEAM_LAYERS = ("omp", "workqueue")


def team_threads() -> int:
    """Threads of FIRE's persistent parallel region (:func:`gelgrain._kernels.fire._team_steps`,
    whose threads meet at spin barriers instead of entering a region per pass): numba's
    thread count when it is at least 2 and the threading layer is OpenMP or workqueue, else 0
    (a region per pass, as on TBB). ``GELGRAIN_TEAM=0`` turns it off (the results are the
    same either way)."""
    nthr = numba.get_num_threads()  # also starts the threading layer
    if nthr < 2 or os.environ.get("GELGRAIN_TEAM", "1") == "0":
        return 0
    return nthr if numba.threading_layer() in _TEAM_LAYERS else 0


# the wavefront sweeps pay once the engine's arrays (~300 bytes per grain) outgrow the L3: on
# this project's VM (32 MB) -1.5% at N = 32768, +1% at 110592, +2-20% at 262144 (one thread;
# the most when the memory is contended)
WAVE_MIN_N = 1 << 17


def wave_mode(n: int) -> int:
    """FIRE's wavefront steps (:mod:`gelgrain._kernels.wavefront`) for ``n`` grains, from
    ``GELGRAIN_WAVE``: unset, 1 from ``WAVE_MIN_N`` grains on, else 0; 1 on one thread at any
    N; 2 in the persistent 2+-thread region too (on this project's 2-core VM it gained
    nothing there: benchmarks/HISTORY.md); 0 off, for A/B runs; 3 also the steps expected to
    end at a list event (tests). The results are the same whichever."""
    env = os.environ.get("GELGRAIN_WAVE")
    if env is None:
        return 1 if n >= WAVE_MIN_N else 0
    if env not in ("0", "1", "2", "3"):
        raise ValueError(f"GELGRAIN_WAVE = {env!r}; expected 0, 1, 2 or 3")
    return int(env)


@contextlib.contextmanager
def num_threads(n: int):
    """Temporarily run numba's parallel kernels on ``n`` threads.

    Args:
        n (int): number of threads, between 1 and ``numba.config.NUMBA_NUM_THREADS``.
    """
    n = int(n)
    if not 1 <= n <= numba.config.NUMBA_NUM_THREADS:
        raise ValueError(
            f"num_threads: n = {n}; expected 1 <= n <= {numba.config.NUMBA_NUM_THREADS}"
        )
    old = numba.get_num_threads()
    numba.set_num_threads(n)
    try:
        yield
    finally:
        numba.set_num_threads(old)
