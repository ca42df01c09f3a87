"""A software prefetch for numba kernels: ``prefetch(a, k)`` asks the CPU to bring the cache
line of ``a[k]`` (a 1-D array, ``k`` an unsigned index) into all cache levels ahead of its
use (LLVM's ``llvm.prefetch``, read, high locality). It is a hint: no load, no fault, no
result; an index past the array's end only wastes the hint.

The pair loops gather the second particle of each pair, which sits within a few cell layers
of the first one in the cell order. Past the L3 those gathers are misses the hardware
prefetchers do not foresee (they follow the list's streams, not the indices in it), and the
loop waits for them. The list holds them ahead of time: prefetching the pair ``D`` entries
ahead (:data:`PAIR_AHEAD`) hides that wait.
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


@intrinsic
def prefetch(typingctx, arr, idx):
    """Prefetch hint for ``arr[idx]`` (see the module docstring)."""
    if not isinstance(arr, types.Array) or arr.ndim != 1 or not isinstance(idx, types.Integer):
        return None
    sig = types.void(arr, idx)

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
        # read (0), highest temporal locality (3), data cache (1)
        builder.call(fn, [ptr, i32(0), i32(3), i32(1)])
        return context.get_dummy_value()

    return sig, codegen
