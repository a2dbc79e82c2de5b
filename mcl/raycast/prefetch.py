"""Cache-line prefetch hints for the random table rows of the lookup kernels (``llvm.prefetch``).

A hint changes no result: it only hides the memory latency of reading a later pose's (or
particle's) row of a large range table while the current one is scored.
"""

from __future__ import annotations

from llvmlite import ir  # type: ignore[import-untyped]
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from mcl.raycast.ray_map import KERNEL_FASTMATH as _FM

__all__ = ["prefetch", "prefetch_bins"]


@intrinsic
def prefetch(typingctx, arr, idx):  # type: ignore[no-untyped-def]
    """Hint the CPU to fetch the cache line of 1D ``arr[idx]`` (``llvm.prefetch``; no effect on
    results). ``idx`` must be in range; used to hide the latency of random table rows."""
    if not isinstance(arr, types.Array) or arr.ndim != 1 or not isinstance(idx, types.Integer):
        return None

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        aty = signature.args[0]
        ary = context.make_array(aty)(context, builder, args[0])
        ptr = cgutils.get_item_pointer(  # type: ignore[no-untyped-call]
            context, builder, aty, ary, [args[1]], wraparound=False
        )
        i32 = ir.IntType(32)
        ptr = builder.bitcast(ptr, ir.IntType(8).as_pointer())  # one declaration for any dtype
        fnty = ir.FunctionType(ir.VoidType(), [ptr.type, i32, i32, i32])
        fn = cgutils.get_or_insert_function(  # type: ignore[no-untyped-call]
            builder.module, fnty, "llvm.prefetch.p0"
        )
        builder.call(fn, [ptr, i32(0), i32(3), i32(1)])  # read, high locality, data cache
        return context.get_dummy_value()

    return types.void(arr, idx), codegen


@njit(cache=True, fastmath=_FM, inline="always")
def prefetch_bins(flat, base, first, span, n_angles):  # type: ignore[no-untyped-def]
    """Prefetch ``flat[base + (first + m) % n_angles]`` for m in [0, span] (uint16, 64 B lines)."""
    for m in range(0, span + 32, 32):
        a = first + (m if m < span else span)
        prefetch(flat, base + (a - n_angles if a >= n_angles else a))  # type: ignore[call-arg]
