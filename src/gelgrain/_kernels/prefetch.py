"""A software prefetch for numba kernels: ``prefetch(a, k)`` asks the CPU to bring the cache
line of ``a[k]`` (a 1-D array, ``k`` an unsigned index) into all cache levels ahead of its
use (LLVM's ``llvm.prefetch``, read, high locality). It is a hint: no load, no fault, no
result; an index past the array's end only wastes the hint.

The pair loops gather the second particle of each pair, which sits within a few cell layers
of the first one in the cell order. Past the L3 those gathers are misses the hardware
prefetchers do not foresee (they follow the list's streams, not the indices in it), and the
loop waits for them. The list holds them ahead of time: prefetching the pair ``D`` entries
ahead (:data:`PAIR_AHEAD`) hides that wait.

``prefetch_write(a, k)`` asks for the line to write it. In a team of threads (FIRE's, module
fire) some rows are shared: chunk c's pairs read the positions of chunk c + 1's first rows
(and of the ghost rows, copies of particles near the box faces), so those lines sit in the
other core's cache too. A store to them waits for the other copy to be invalidated, and in a
sequential pass those waits add up (the hardware prefetchers bring lines in to read, not to
own). The update pass and the ghost updates ask for the rows they are about to write
:data:`ROW_AHEAD` / :data:`GHOST_AHEAD` rows ahead. Measured on 2 threads at N = 32768 (AMD
EPYC, Zen 3): the update of the 2048 rows after the force chunks' boundary cost 3.5 times
that of other rows, and the member that updated them took 280 instead of 207 thousand cycles
a step (both now about 207); the first pass chunks' ghost rows cost 35% less.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

# list entries ahead of the pair in use whose second particle is prefetched. Measured on the
# inner list at N = 262144, one thread, AMD EPYC (Zen 3): 8 / 16 / 32 / 64 / 128 ahead gave
# 4 / 9 / 13 / 15 / 15% less time per pair than none; at N = 32768 (in the L3) no change.
PAIR_AHEAD = 64
# rows ahead of the row in use that the update pass (positions) and the ghost updates and
# folds (ghost positions, ghost forces) prefetch for writing; on 1 thread no change
ROW_AHEAD = 32
GHOST_AHEAD = 16


def _prefetch_codegen(rw):
    """Code generator of ``llvm.prefetch`` (``rw`` 0 read, 1 write) for ``arr[idx]``."""

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [args[1]],
                                       wraparound=False, boundscheck=False)
        i32 = ir.IntType(32)
        if getattr(ptr.type, "is_opaque", False):
            name = "llvm.prefetch.p0"
        else:  # typed pointers (LLVM before 15)
            ptr = builder.bitcast(ptr, ir.IntType(8).as_pointer())
            name = "llvm.prefetch.p0i8"
        fnty = ir.FunctionType(ir.VoidType(), [ptr.type, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, name)
        # read (0) or write (1), highest temporal locality (3), data cache (1)
        builder.call(fn, [ptr, i32(rw), i32(3), i32(1)])
        return context.get_dummy_value()

    return codegen


def _prefetch_signature(arr, idx):
    if not isinstance(arr, types.Array) or arr.ndim != 1 or not isinstance(idx, types.Integer):
        return None
    return types.void(arr, idx)


@intrinsic
def prefetch(typingctx, arr, idx):
    """Prefetch hint for reading ``arr[idx]`` (see the module docstring)."""
    sig = _prefetch_signature(arr, idx)
    return None if sig is None else (sig, _prefetch_codegen(0))


@intrinsic
def prefetch_write(typingctx, arr, idx):
    """Prefetch hint for writing ``arr[idx]``: the line comes in owned (x86 ``prefetchw``), so
    a store to a line that another core holds does not wait for the other copies to be
    invalidated (see the module docstring)."""
    sig = _prefetch_signature(arr, idx)
    return None if sig is None else (sig, _prefetch_codegen(1))
