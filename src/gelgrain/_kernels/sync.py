"""Atomics, a spin barrier and a guarded team start for persistent parallel regions.

numba's ``prange`` has no barrier: every phase of an algorithm that needs all threads' results
(FIRE's force pass needs every particle moved; its step decision needs the sums of every
chunk) would end its parallel region and start a new one, at about 2.2 us each on 2 threads
with the OpenMP layer (0.1 us for the barrier here; ``benchmarks/micro_engine.py``). These
functions let one ``prange(T)`` region whose T iterations run at once on T threads
synchronise itself:

* :func:`team_join` first: every iteration arrives, and they go on only if all T are running
  at the same time. An iteration that waited longer than ``limit`` spins poisons the counter
  (compare-and-swap, so either all T have arrived or none goes on); then all return False and
  the caller runs its ordinary regions instead. This is what makes the barriers safe where a
  threading layer runs a region's iterations one after another (one thread; TBB may).
* :func:`barrier` between phases: a centralised counting barrier (the last to arrive resets
  the count and advances the generation the others spin on). seq_cst read-modify-writes and
  acquire loads order every ordinary load and store around it. A thread that has waited
  ~4000 rounds yields its core at every round after (with more threads than cores, the one
  it waits for may be waiting for that core; GNU OpenMP's own barriers spin, then sleep).

The atomics are LLVM instructions on an int64 array element (numba has none for the CPU).
"""

from __future__ import annotations

import platform
import sys

from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from .._config import NJIT

# sync array layout (int64, zeros on entry): the barrier's count and generation and the join
# counter, each on its own 64-byte line
SYNC_COUNT = 0
SYNC_GEN = 8
SYNC_JOIN = 16
SYNC_SIZE = 24
_POISON = -(1 << 62)
# spin rounds (pause, ~10-50 ns each) before a waiting thread starts yielding its core
_SPINS_BEFORE_YIELD = 1 << 12

_X86 = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686", "x86")


def _element(context, builder, arrty, arr, idx):
    ary = context.make_array(arrty)(context, builder, arr)
    return cgutils.get_item_pointer(context, builder, arrty, ary, [idx], wraparound=False)


@intrinsic
def atomic_add(typingctx, a, i, v):
    """a[i] += v atomically (seq_cst); returns the old value. ``a`` int64 array."""
    sig = types.int64(a, i, types.int64)

    def codegen(context, builder, sig, args):
        p = _element(context, builder, sig.args[0], args[0], args[1])
        val = context.cast(builder, args[2], sig.args[2], types.int64)
        return builder.atomic_rmw("add", p, val, "seq_cst")

    return sig, codegen


@intrinsic
def atomic_load(typingctx, a, i):
    """a[i] read atomically (acquire)."""
    sig = types.int64(a, i)

    def codegen(context, builder, sig, args):
        p = _element(context, builder, sig.args[0], args[0], args[1])
        return builder.load_atomic(p, "acquire", 8)

    return sig, codegen


@intrinsic
def atomic_store(typingctx, a, i, v):
    """a[i] = v atomically (release)."""
    sig = types.void(a, i, types.int64)

    def codegen(context, builder, sig, args):
        p = _element(context, builder, sig.args[0], args[0], args[1])
        val = context.cast(builder, args[2], sig.args[2], types.int64)
        builder.store_atomic(val, p, "release", 8)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def atomic_cas(typingctx, a, i, expected, new):
    """If a[i] == expected, a[i] = new (seq_cst); returns the old value."""
    sig = types.int64(a, i, types.int64, types.int64)

    def codegen(context, builder, sig, args):
        p = _element(context, builder, sig.args[0], args[0], args[1])
        cmp = context.cast(builder, args[2], sig.args[2], types.int64)
        val = context.cast(builder, args[3], sig.args[3], types.int64)
        res = builder.cmpxchg(p, cmp, val, "seq_cst", "seq_cst")
        return builder.extract_value(res, 0)

    return sig, codegen


@intrinsic
def cpu_pause(typingctx):
    """The x86 ``pause`` spin-wait hint (nothing on other CPUs)."""
    sig = types.void()

    def codegen(context, builder, sig, args):
        if _X86:
            fn = cgutils.get_or_insert_function(
                builder.module, ir.FunctionType(ir.VoidType(), []), "llvm.x86.sse2.pause")
            builder.call(fn, [])
        return context.get_dummy_value()

    return sig, codegen


# the OS's yield, called by name (resolved in the process when the kernel is linked; numba's
# cache keeps the name, not an address): Linux and macOS have sched_yield
_YIELD = sys.platform.startswith(("linux", "darwin"))


@intrinsic
def os_yield(typingctx):
    """sched_yield(): give the core to another thread (nothing where there is none)."""
    sig = types.void()

    def codegen(context, builder, sig, args):
        if _YIELD:
            fn = cgutils.get_or_insert_function(
                builder.module, ir.FunctionType(ir.IntType(32), []), "sched_yield")
            builder.call(fn, [])
        return context.get_dummy_value()

    return sig, codegen


@njit(**NJIT)
def _wait(spins):
    """One round of a spin wait: ``pause``, and from the ``_SPINS_BEFORE_YIELD``-th round on
    a yield too (more threads than cores: the one waited for may need this core)."""
    cpu_pause()
    if spins > _SPINS_BEFORE_YIELD:
        os_yield()


@njit(**NJIT)
def team_join(sync, nthr, limit):
    """Arrive at the team start; True once all ``nthr`` have arrived, False (for every one of
    them) if one waited more than ``limit`` spins first. ``sync`` (SYNC_SIZE,) int64 zeros."""
    if atomic_add(sync, SYNC_JOIN, 1) < 0:
        return False
    spins = 0
    while True:
        c = atomic_load(sync, SYNC_JOIN)
        if c == nthr:
            return True
        if c < 0:
            return False
        spins += 1
        if spins > limit and atomic_cas(sync, SYNC_JOIN, c, _POISON) == c:
            return False
        _wait(spins)


@njit(**NJIT)
def barrier(sync, nthr, gen):
    """Wait until all ``nthr`` members of a joined team arrive. ``gen``: the caller's count of
    barriers passed (0 after :func:`team_join`); returns it plus one."""
    if atomic_add(sync, SYNC_COUNT, 1) == nthr - 1:
        atomic_store(sync, SYNC_COUNT, 0)
        atomic_add(sync, SYNC_GEN, 1)
    else:
        spins = 0
        while atomic_load(sync, SYNC_GEN) == gen:
            spins += 1
            _wait(spins)
    return gen + 1
