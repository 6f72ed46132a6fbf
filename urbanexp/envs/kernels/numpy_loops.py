"""numpy's own float64 loops for tan, arctan, arctan2, arcsin and power, called from the compiled loops.

numpy computes these five with SIMD code of its own (Intel's SVML) on CPUs with AVX-512, where they differ from the C
library's in the last bit on a few draws in a hundred; highway-env calls numpy's, so a compiled loop that called the
C library's would drift from the stock simulation there. Each function here calls, from compiled code, the inner
loop that numpy itself runs for that ufunc on float64 (``PyUFuncObject.functions``, public C API), on one element
with the strides numpy gives a call on scalars (0), so that the loop takes the paths highway-env's scalar calls take
(power's square for an exponent of 2 among them): numpy's bits on every CPU, by construction, for about 45 ns more per
call than the C library's.

The loop's address is found once per process and handed to the compiled code through a symbol of its own
(``urbanexp_numpy_<name>``, a cell holding the loop and its data), so numba's on-disk cache keeps working: cached code
names the symbol, not an address. Where the ufunc object does not have the documented layout, ``LayoutError`` is
raised at import and the kernels stay off.
"""

from __future__ import annotations

import ctypes

import llvmlite.binding as llvm
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core.extending import intrinsic

from urbanexp.envs.kernels import LayoutError


class _UFunc(ctypes.Structure):  # the head of numpy/_core/include/numpy/ufuncobject.h's PyUFuncObject
    _fields_ = [
        ("ob_refcnt", ctypes.c_ssize_t), ("ob_type", ctypes.c_void_p), ("nin", ctypes.c_int), ("nout", ctypes.c_int),
        ("nargs", ctypes.c_int), ("identity", ctypes.c_int), ("functions", ctypes.POINTER(ctypes.c_void_p)),
        ("data", ctypes.POINTER(ctypes.c_void_p)), ("ntypes", ctypes.c_int), ("reserved1", ctypes.c_int),
        ("name", ctypes.c_char_p), ("types", ctypes.POINTER(ctypes.c_char)),
    ]  # fmt: skip


_CELLS: dict[str, ctypes.Array] = {}  # kept alive: the compiled code reads them


def _register(ufunc: np.ufunc) -> str:
    """Publish the address of ``ufunc``'s all-float64 loop (and its data) as a symbol; its name."""
    head = _UFunc.from_address(id(ufunc))
    if (head.name, head.nin, head.nout, head.ntypes) != (ufunc.__name__.encode(), ufunc.nin, ufunc.nout, ufunc.ntypes):
        raise LayoutError(f"np.{ufunc.__name__} does not have ufuncobject.h's layout in numpy {np.__version__}")
    signature = "d" * ufunc.nin + "->d"
    k = ufunc.types.index(signature)
    double = np.dtype(np.float64).num
    if any(ord(head.types[k * head.nargs + j]) != double for j in range(head.nargs)):
        raise LayoutError(f"np.{ufunc.__name__}'s type table does not list {signature} at {k}")
    name = f"urbanexp_numpy_{ufunc.__name__}"
    _CELLS[name] = cell = (ctypes.c_void_p * 2)(head.functions[k], head.data[k])
    llvm.add_symbol(name, ctypes.addressof(cell))
    return name


def _one_element(symbol: str, nin: int):
    """Code that calls the loop behind ``symbol`` on one element: ``loop(args, dimensions=[1], steps=[0...], data)``."""

    def codegen(context, builder, signature, args):
        pointer, wide = ir.IntType(8).as_pointer(), ir.IntType(64)
        cell = builder.module.globals.get(symbol)
        if cell is None:
            cell = ir.GlobalVariable(builder.module, ir.ArrayType(pointer, 2), symbol)
            cell.linkage = "external"
        zero, one = ir.Constant(ir.IntType(32), 0), ir.Constant(ir.IntType(32), 1)
        loop, data = builder.load(builder.gep(cell, [zero, zero])), builder.load(builder.gep(cell, [zero, one]))
        values = cgutils.alloca_once(builder, ir.DoubleType(), size=nin + 1)
        pointers = cgutils.alloca_once(builder, pointer, size=nin + 1)
        steps = cgutils.alloca_once(builder, wide, size=nin + 1)
        count = cgutils.alloca_once_value(builder, ir.Constant(wide, 1))
        for j in range(nin + 1):
            slot = builder.gep(values, [ir.Constant(wide, j)])
            if j < nin:
                builder.store(args[j], slot)
            builder.store(builder.bitcast(slot, pointer), builder.gep(pointers, [ir.Constant(wide, j)]))
            builder.store(ir.Constant(wide, 0), builder.gep(steps, [ir.Constant(wide, j)]))  # as for scalars
        arguments = [pointer.as_pointer(), wide.as_pointer(), wide.as_pointer(), pointer]  # args, counts, steps, data
        loop_type = ir.FunctionType(ir.VoidType(), arguments)
        builder.call(builder.bitcast(loop, loop_type.as_pointer()), [pointers, count, steps, data])
        return builder.load(builder.gep(values, [ir.Constant(wide, nin)]))

    return codegen


def _unary(ufunc: np.ufunc):
    symbol = _register(ufunc)

    @intrinsic
    def call(typingctx, x):
        return types.float64(types.float64), _one_element(symbol, 1)

    return call


def _binary(ufunc: np.ufunc):
    symbol = _register(ufunc)

    @intrinsic
    def call(typingctx, x, y):
        return types.float64(types.float64, types.float64), _one_element(symbol, 2)

    return call


tan = _unary(np.tan)
arctan = _unary(np.arctan)
arcsin = _unary(np.arcsin)
arctan2 = _binary(np.arctan2)
power = _binary(np.power)
