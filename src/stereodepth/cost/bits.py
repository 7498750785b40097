"""Single CPU instructions for Numba kernels: population count (Hamming distances) and float32 min/max.

The min/max intrinsics exist for AVX2 CPUs without AVX-512 (AMD's Zen among them): a plain ``min`` of a value
loaded from the place it is stored back to (``a[x] = min(a[x], b[x])``, ``best = v if v < best else best``) is
turned by LLVM into a masked store, which those CPUs run microcoded, several times slower than a store. LLVM's
``minnum``/``maxnum`` are stored like any other value and vectorise to vminps/vmaxps.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.extending import intrinsic


@intrinsic
def popcount64(typingctx, value):
    """Number of set bits of a uint64, compiled to the CPU's popcnt instruction (LLVM ctpop)."""
    sig = types.uint64(types.uint64)

    def codegen(context, builder, signature, args):
        return builder.ctpop(args[0])

    return sig, codegen


def _float32_pair(name: str, flags: tuple[str, ...]):
    @intrinsic
    def call(typingctx, a, b):
        def codegen(context, builder, signature, args):
            f32 = ir.FloatType()
            fn = builder.module.declare_intrinsic(name, [f32], ir.FunctionType(f32, [f32, f32]))
            return builder.call(fn, args, fastmath=flags)

        return types.float32(types.float32, types.float32), codegen

    return call


#: min(a, b) of two float32 that are never NaN (LLVM minnum with the no-NaN flag: one vminps).
fmin32 = _float32_pair("llvm.minnum", ("nnan",))
#: max(a, b) of two float32 that are never NaN (LLVM maxnum with the no-NaN flag: one vmaxps).
fmax32 = _float32_pair("llvm.maxnum", ("nnan",))
#: IEEE minNum of two float32: the smaller one, or the other one where one is NaN (LLVM minnum).
minnum32 = _float32_pair("llvm.minnum", ())
