"""Two-lane floating-point operations for numba kernels, as LLVM vector instructions.

``sqrt2(a, b)`` and ``div2(a, b, c, d)`` compute (sqrt(a), sqrt(b)) and (a / c, b / d) as one
``<2 x double>`` instruction each (``llvm.sqrt.v2f64``, ``fdiv <2 x double>``): target
independent LLVM IR that becomes one packed instruction on x86 (``vsqrtpd``, ``vdivpd``) and on
ARM (``fsqrt.2d``, ``fdiv.2d``). The results are the IEEE-correctly rounded values, bitwise the
same as two scalar operations. Why: the pair loop evaluates two pairs per iteration and its
square roots and divisions share one divider unit, which the packed forms use once instead of
twice (LLVM's SLP vectoriser does not pair them by itself).
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core.extending import intrinsic

_F64 = ir.DoubleType()
_V2 = ir.VectorType(_F64, 2)
_I0 = ir.Constant(ir.IntType(32), 0)
_I1 = ir.Constant(ir.IntType(32), 1)
_PAIR = types.UniTuple(types.float64, 2)


def _pack(builder, a, b):
    v = ir.Constant(_V2, ir.Undefined)
    return builder.insert_element(builder.insert_element(v, a, _I0), b, _I1)


def _unpack(context, builder, sig, v):
    return context.make_tuple(builder, sig.return_type,
                              [builder.extract_element(v, _I0), builder.extract_element(v, _I1)])


@intrinsic
def sqrt2(typingctx, a, b):
    """(sqrt(a), sqrt(b)) of two float64 as one two-lane square root."""
    sig = _PAIR(types.float64, types.float64)

    def codegen(context, builder, signature, args):
        a, b = args
        mod = builder.module
        fn = mod.globals.get("llvm.sqrt.v2f64")
        if fn is None:
            fn = ir.Function(mod, ir.FunctionType(_V2, [_V2]), name="llvm.sqrt.v2f64")
        return _unpack(context, builder, signature, builder.call(fn, [_pack(builder, a, b)]))

    return sig, codegen


@intrinsic
def div2(typingctx, a, b, c, d):
    """(a / c, b / d) of four float64 as one two-lane division."""
    sig = _PAIR(types.float64, types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        a, b, c, d = args
        q = builder.fdiv(_pack(builder, a, b), _pack(builder, c, d))
        return _unpack(context, builder, signature, q)

    return sig, codegen
