"""The compiled loops' building blocks: numba's ``jit`` as every loop uses it, the 2-vector dot product in the three
roundings a machine's numpy may use, and the scalar helpers the loops share (highway-env's ``wrap_to_pi`` and
``not_zero``, the vehicles' ``min(max())`` clip)."""

from __future__ import annotations

import numba
import numpy as np
from numba import types
from numba.core.extending import intrinsic

from urbanexp.envs.kernels import NOT_ZERO, PI, TWO_PI
from urbanexp.envs.kernels.numpy_loops import arcsin, arctan, arctan2, power, tan

jit = numba.njit(cache=True, nogil=True)


@intrinsic
def _fma(typingctx, a, b, c):
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@jit
def _dot(a0, a1, b0, b1, rounding):
    """np.dot of (a0, a1) and (b0, b1) as this machine rounds it: 0 plainly, 1 fma(a1, b1, a0 b0), 2 the
    other fused order."""
    if rounding == 1:
        return _fma(a1, b1, a0 * b0)
    if rounding == 2:
        return _fma(a0, b0, a1 * b1)
    return a0 * b0 + a1 * b1


@jit
def wrap_to_pi(x):
    return ((x + PI) % TWO_PI) - PI


@jit
def dots(a, b, rounding):
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        out[i] = _dot(a[i, 0], a[i, 1], b[i, 0], b[i, 1], rounding)
    return out


@jit
def _not_zero(x):
    if abs(x) > NOT_ZERO:
        return x
    return NOT_ZERO if x >= 0 else -NOT_ZERO


@jit
def _clip(x, low, high):
    return min(max(x, low), high)


@jit
def matmul_rows2(points, matrix, rounding):
    """``points @ matrix`` for (N, 2) points and a 2x2 matrix, rounded as ``rounding`` says."""
    out = np.empty((points.shape[0], 2))
    for i in range(points.shape[0]):
        for j in range(2):
            out[i, j] = _dot(points[i, 0], points[i, 1], matrix[0, j], matrix[1, j], rounding)
    return out


@jit
def _math_probe(x, y, speed):
    out = np.empty((10, x.shape[0]))
    for i in range(x.shape[0]):
        out[0, i], out[1, i], out[2, i] = np.sin(y[i]), np.cos(y[i]), tan(x[i])
        out[3, i], out[4, i], out[5, i] = arctan(y[i]), arctan2(x[i], y[i]), arcsin(x[i])
        out[6, i], out[7, i] = power(speed[i], x[i] + 4), np.sqrt(speed[i])
        out[8, i], out[9, i] = np.hypot(x[i], y[i]), wrap_to_pi(y[i])
    return out
