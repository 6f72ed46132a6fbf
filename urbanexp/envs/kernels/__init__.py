"""Compiled loops (numba) for the simulation's and sensors' small-array arithmetic: one call where numpy makes a dozen.

On arrays of the 8-40 vehicles of one town, numpy's cost is its fixed cost per call, not the arithmetic, so the
vector core's per-sub-step work (lane coordinates, leaders, IDM, the steering controller, the bicycle update, the
closest-lane search), the fast layer's collision pre-check, the camera's raster and the LiDAR's ray cast run here
as loops, each doing the numpy version's operations in its order. The results are the numpy versions' bit for bit
(lane_table.py and vector_control.py say why those are the stock ones): the loops call the C library's sin, cos,
sqrt and hypot as numpy's loops do, numpy's own loops for tan, arctan, arctan2, arcsin and power (numpy_loops.py:
they are SVML's on an AVX-512 CPU), and a 2-vector dot product is written the way this machine rounds it (plainly,
or with a fused multiply-add in either order): ``np.dot``'s (``DOT_ROUNDING``, probed once per process), the camera's
matmul (``matmul_rounding``, probed per grid shape) and the products of highway-env's rectangle test that the
regulation's conflict test makes (``rectangle_rounding``).
The pre-selections (closest-lane candidates, collision pairs) keep a slack and are re-checked by stock code.

Each caller asks ``runs(loop)`` and keeps its numpy version where it is false: for every loop when numba is missing,
when no dot product rounds as ``np.dot`` does, inside ``numpy_versions()`` or with ``URBANEXP_KERNELS=0``; and for a
loop that calls a C library function whose bits differ from numpy's here (``MATCHING``: each probed once per
process), while the others run. Which functions each loop calls (``LOOP_FUNCTIONS``) is read from the loops' sources.
Compiled on
first use and cached on disk beside these files (numba's ``cache=True``): about 3 s in a fresh install, then about
0.5 s per process to load. numba compiles a loop again when its own file changes, not when a helper in another file
does: after editing arith.py or numpy_loops.py, delete this package's ``__pycache__``.
"""

from __future__ import annotations

import ast
import functools
import inspect
import os
import textwrap
from contextlib import contextmanager

import numpy as np

STRAIGHT, CIRCULAR, OTHER = 0, 1, 2  # LaneTable.kind
PI = np.pi
TWO_PI = 2 * np.pi
NOT_ZERO = 1e-2  # highway-env's utils.not_zero eps


class LayoutError(RuntimeError):
    """numpy's ufunc objects without the layout of its ufuncobject.h (numpy_loops.py cannot reach their loops)."""


try:  # the loops, defined below these constants (their modules import them)
    from urbanexp.envs.kernels.arith import _math_probe, dots, matmul_rows2
    from urbanexp.envs.kernels.lanes import ends_passed, heading_at, lane_candidates, local, maybe_on, on_lane
    from urbanexp.envs.kernels.sensors import camera_image, lidar_cast
    from urbanexp.envs.kernels.traffic import (
        _corners,
        _in_rotated,
        bicycle,
        close_pairs,
        commands,
        kinematic_path,
        neighbours,
        paths_conflict,
        steering,
    )
except ModuleNotFoundError as missing:  # pragma: no cover - numba is a dependency; without it the numpy versions
    if missing.name not in ("numba", "llvmlite"):
        raise
    dots = None
except LayoutError as error:  # pragma: no cover - another numpy than the pinned one
    import warnings

    warnings.warn(f"urbanexp's compiled loops are off: {error}", stacklevel=1)
    dots = None

__all__ = [
    "bicycle", "camera_image", "close_pairs", "commands", "dots", "ends_passed", "heading_at", "kinematic_path",
    "lane_candidates", "lidar_cast", "local", "matmul_rows2", "maybe_on", "neighbours", "on_lane", "paths_conflict",
    "steering",
]  # fmt: skip


def _dot_rounding() -> int | None:
    """Which of the kernels' dot products rounds as ``np.dot`` of two 2-vectors here; None: none does (loops off)."""
    rng = np.random.default_rng(0)
    a, b = rng.uniform(-300, 300, (512, 2)), rng.uniform(-1, 1, (512, 2))
    expected = np.array([np.dot(p, q) for p, q in zip(a, b, strict=True)])
    return next((m for m in (0, 1, 2) if np.array_equal(dots(a, b, m), expected)), None)


PROBED = ("sin", "cos", "tan", "arctan", "arctan2", "arcsin", "power", "sqrt", "hypot", "remainder")  # probe's rows
EXACT = frozenset({"array", "empty", "zeros", "ones", "full", "abs", "floor", "int64"})  # calls that round nothing


def _matching_functions() -> frozenset[str]:
    """The functions of ``PROBED`` whose compiled bits are numpy's here on 512 draws each: the C library's sin, cos,
    sqrt and hypot and the compiled remainder where numpy calls the same; tan, arctan, arctan2, arcsin and power call
    numpy's own loops (numpy_loops.py), which this checks too."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, 512)
    y = rng.uniform(-60, 60, 512)
    speed = np.abs(y)
    expected = [
        np.sin(y), np.cos(y), np.tan(x), np.arctan(y), np.arctan2(x, y), np.arcsin(x),
        np.power(speed, x + 4), np.sqrt(speed), np.hypot(x, y), ((y + np.pi) % TWO_PI) - np.pi,
    ]  # fmt: skip
    found = _math_probe(x, y, speed)
    return frozenset(name for name, got, want in zip(PROBED, found, expected, strict=True) if np.array_equal(got, want))


def _functions_called(loop) -> frozenset[str]:
    """The numpy functions a compiled loop calls (``%`` as remainder, ``**`` as power), read from its source and the
    sources of the compiled helpers it calls, less those that round nothing."""
    from numba.core.registry import CPUDispatcher  # here: numba may be missing (then no loop is read)

    found: set[str] = set()
    todo, seen = [loop.py_func], set()
    while todo:
        function = todo.pop()
        if function in seen:
            continue
        seen.add(function)
        for node in ast.walk(ast.parse(textwrap.dedent(inspect.getsource(function)))):
            if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mod | ast.Pow):
                found.add("remainder" if isinstance(node.op, ast.Mod) else "power")
            elif not isinstance(node, ast.Call):
                continue
            elif isinstance(node.func, ast.Attribute) and getattr(node.func.value, "id", None) == "np":
                found.add(node.func.attr)
            elif isinstance(node.func, ast.Name) and isinstance(function.__globals__.get(node.func.id), CPUDispatcher):
                todo.append(function.__globals__[node.func.id].py_func)
    return frozenset(found - EXACT)


def loops_running(matching: frozenset[str]) -> frozenset[str]:
    """The loops (``__all__``'s names) that call no function outside ``matching``."""
    return frozenset(loop for loop, used in LOOP_FUNCTIONS.items() if used <= matching)


def runs(loop: str) -> bool:
    """Whether the compiled loop named ``loop`` (one of ``__all__``) runs here, or its caller's numpy version."""
    return ENABLED and loop in RUNNING


@functools.cache
def matmul_rounding(shape: tuple[int, ...]) -> int | None:
    """Which dot product rounds as numpy's ``(points of shape) @ (2, 2)`` does here (numpy picks its matmul loop
    by the arrays' shapes, so the camera asks for its pixel grid's); None: none does (or the loops are off)."""
    if not runs("camera_image"):
        return None
    rng = np.random.default_rng(1)
    points = rng.uniform(-60, 60, shape)
    angle = rng.uniform(-np.pi, np.pi)
    rotation = np.array([[np.cos(angle), np.sin(angle)], [-np.sin(angle), np.cos(angle)]])
    expected = (points @ rotation).reshape(-1, 2)
    flat = points.reshape(-1, 2)
    return next((m for m in (0, 1, 2) if np.array_equal(matmul_rows2(flat, rotation, m), expected)), None)


@functools.cache
def rectangle_rounding() -> tuple[int, int] | None:
    """Which dot products round as highway-env's rectangle test (utils.py ``rotated_rectangles_intersect``) does here:
    its corners' (2, 2) @ (2, 9) rotation and its points' (2, 2) dot (2,) offset; None: none does (or the loops are
    off)."""
    if not runs("paths_conflict"):
        return None
    from highway_env import utils

    rng = np.random.default_rng(2)
    rects = [(rng.uniform(-300, 300, 2), *rng.uniform((2, 1, -np.pi), (8, 3, np.pi))) for _ in range(64)]
    expected = [np.array(utils.rect_corners(*r, include_midpoints=True, include_center=True)) for r in rects]

    def corners_match(m: int) -> bool:
        return all(
            np.array_equal(_corners(c[0], c[1], ln, w, a, m), e)
            for (c, ln, w, a), e in zip(rects, expected, strict=True)
        )

    points = rng.uniform(-300, 300, (64, 2))
    offsets = [np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]).dot(p - c) for p, (c, *_, a) in
               zip(points, rects, strict=True)]  # fmt: skip

    def offsets_match(m: int) -> bool:
        return all(
            np.array_equal(np.array(_in_rotated(p[0], p[1], c[0], c[1], ln, w, a, m)[1:]), e)
            for p, (c, ln, w, a), e in zip(points, rects, offsets, strict=True)
        )

    corner = next((m for m in (0, 1, 2) if corners_match(m)), None)
    point = next((m for m in (0, 1, 2) if offsets_match(m)), None)
    return None if corner is None or point is None else (corner, point)


DOT_ROUNDING = _dot_rounding() if dots is not None and os.environ.get("URBANEXP_KERNELS", "1") != "0" else None
LOOP_FUNCTIONS = {} if dots is None else {loop: _functions_called(globals()[loop]) for loop in __all__}
MATCHING = _matching_functions() if DOT_ROUNDING is not None else frozenset()
RUNNING = loops_running(MATCHING) if DOT_ROUNDING is not None else frozenset()
ENABLED = bool(RUNNING)


@contextmanager
def numpy_versions():
    """Every caller on its numpy version while inside (the speed and the results without the loops)."""
    global ENABLED
    saved, ENABLED = ENABLED, False
    matmul_rounding.cache_clear()
    rectangle_rounding.cache_clear()
    try:
        yield
    finally:
        ENABLED = saved
        matmul_rounding.cache_clear()
        rectangle_rounding.cache_clear()
