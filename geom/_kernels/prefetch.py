"""Software prefetch for numba kernels: a hint that a memory line is about to be read.

A search that knows which nodes or items it will visit next (the lanes a segment entered)
can ask for their memory before it needs it, so that the cache misses of several of them
overlap instead of coming one after another (1M segments on the 328k-face icosphere, 2
threads: 466 -> 333 ns a segment).
"""

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["prefetch"]


@intrinsic
def prefetch(typingctx, array, row, offset):
    """Prefetch the cache line at byte ``offset`` of row ``row`` of a C-contiguous
    ``array`` (any dtype and number of dimensions) into every cache level.

    Only a hint (LLVM's ``llvm.prefetch``: no fault, no effect on results): an address
    outside the array is harmless, but callers pass rows that exist.
    """
    if not isinstance(array, types.Array) or not isinstance(row, types.Integer) or not (
            isinstance(offset, types.Integer)):
        return None
    signature = types.void(array, row, offset)

    def codegen(context, builder, signature, args):
        array_value, row_value, offset_value = args
        data = context.make_array(signature.args[0])(context, builder, array_value)
        stride = cgutils.unpack_tuple(builder, data.strides, signature.args[0].ndim)[0]
        i64 = ir.IntType(64)
        row_value = context.cast(builder, row_value, signature.args[1], types.int64)
        offset_value = context.cast(builder, offset_value, signature.args[2], types.int64)
        address = builder.add(builder.ptrtoint(data.data, i64),
                              builder.add(builder.mul(row_value, stride), offset_value))
        byte_pointer = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        function = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [byte_pointer, i32, i32, i32]),
            "llvm.prefetch.p0")
        # read (0), keep in all cache levels (3), data cache (1)
        builder.call(function, [builder.inttoptr(address, byte_pointer), ir.Constant(i32, 0),
                                ir.Constant(i32, 3), ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return signature, codegen
