"""LLVM-level helpers for the numba kernels.

Internal: not part of the public API (see :mod:`hte_sweep`).

``fma(a, b, c)`` is a * b + c with one rounding (llvm.fma). It vectorises to
the same instruction the scalar path uses, so a case gives bitwise the same
result wherever it sits in a batch; numba's fastmath contraction gives no
such guarantee and is not used.

``prefer_wide_vectors()`` asks LLVM to vectorise the calling function at the
full 512-bit width on CPUs where it would otherwise stop at 256 bits (its
default tuning for recent AVX-512 parts); elsewhere it has no effect.

``align_stack_to_vectors()`` aligns the calling function's stack frame to
64 bytes. A kernel spills vector registers to its frame, and the frame
otherwise sits wherever the caller's stack pointer left it: spills that
straddle cache lines made the same kernel about 20 % slower on one thread
than on another.
"""

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

PREFER_VECTOR_WIDTH = '"prefer-vector-width"="512"'


@intrinsic
def fma(typingctx, a, b, c):
    if not all(isinstance(t, types.Float) for t in (a, b, c)):
        return None
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        args = [context.cast(builder, v, t, types.float64) for v, t in zip(args, signature.args)]
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return sig, codegen


@intrinsic
def prefer_wide_vectors(typingctx):
    def codegen(context, builder, signature, args):
        # A string attribute llvmlite does not list; added to the set directly.
        set.add(builder.function.attributes, PREFER_VECTOR_WIDTH)
        return context.get_dummy_value()

    return types.none(), codegen


VECTOR_BYTES = 64  # one 512-bit register


@intrinsic
def align_stack_to_vectors(typingctx):
    def codegen(context, builder, signature, args):
        builder.function.attributes.alignstack = VECTOR_BYTES
        return context.get_dummy_value()

    return types.none(), codegen
