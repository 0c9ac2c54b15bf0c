"""A fused multiply-add for numba kernels.

``fma(a, b, c)`` is a * b + c with one rounding (llvm.fma). It vectorises to
the same instruction the scalar path uses, so a case gives bitwise the same
result wherever it sits in a batch; numba's fastmath contraction gives no
such guarantee and is not used.
"""

from llvmlite import ir
from numba import types
from numba.extending import intrinsic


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
