"""Compiled loops (numba) for the simulation's and sensors' small-array arithmetic: one call where numpy makes a dozen.

On arrays of the 8-40 vehicles of one town, numpy's cost is its fixed cost per call, not the arithmetic, so the
vector core's per-sub-step work (lane coordinates, leaders, IDM, the steering controller, the bicycle update, the
closest-lane search), the fast layer's collision pre-check, the camera's raster and the LiDAR's ray cast run here
as loops, each doing the numpy version's operations in its order. The results are the numpy versions' bit for bit
(lane_table.py and vector_control.py say why those are the stock ones): the loops call the C library's sin, cos,
tan, atan, atan2, asin, pow, sqrt and hypot, as numpy's loops do on this build, and a 2-vector dot product is
written the way this machine rounds it (plainly, or with a fused multiply-add in either order): ``np.dot``'s
(``DOT_ROUNDING``, probed once per process) and the camera's matmul (``matmul_rounding``, probed per grid shape).
The pre-selections (closest-lane candidates, collision pairs) keep a slack and are re-checked by stock code.

``ENABLED`` is false, and every caller keeps its numpy version, when numba is missing, when the probe finds that
these loops do not round as numpy does (another libm, BLAS or CPU), or with ``URBANEXP_KERNELS=0``. Compiled on
first use and cached on disk beside this file (numba's ``cache=True``): about 3 s in a fresh install, then about
0.5 s per process to load.
"""

from __future__ import annotations

import functools
import os

import numpy as np

try:
    import numba
    from numba import types
    from numba.core.extending import intrinsic
except ImportError:  # pragma: no cover - numba is a dependency; the numpy versions stay correct without it
    numba = None

STRAIGHT, CIRCULAR, OTHER = 0, 1, 2  # LaneTable.kind
PI = np.pi
TWO_PI = 2 * np.pi
NOT_ZERO = 1e-2  # highway-env's utils.not_zero eps

if numba is not None:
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
    def _local(kind, origin, direction, lateral, start_phase, sign, radius, k, x, y, rounding):
        """LaneTable.local of one (lane k, point): (longitudinal, lateral); NaN for other kinds."""
        dx, dy = x - origin[k, 0], y - origin[k, 1]
        if kind[k] == STRAIGHT:
            s = _dot(dx, dy, direction[k, 0], direction[k, 1], rounding)
            r = _dot(dx, dy, lateral[k, 0], lateral[k, 1], rounding)
            return s, r
        if kind[k] == CIRCULAR:
            start = start_phase[k]
            phi = start + wrap_to_pi(np.arctan2(dy, dx) - start)
            s = sign[k] * (phi - start) * radius[k]
            r = sign[k] * (radius[k] - np.sqrt(_dot(dx, dy, dx, dy, rounding)))
            return s, r
        return np.nan, np.nan

    @jit
    def local(kind, origin, direction, lateral, start_phase, sign, radius, rows, positions, rounding):
        n = rows.shape[0]
        s, r = np.empty(n), np.empty(n)
        for i in range(n):
            s[i], r[i] = _local(
                kind, origin, direction, lateral, start_phase, sign, radius, rows[i], positions[i, 0],
                positions[i, 1], rounding,
            )  # fmt: skip
        return s, r

    @jit
    def _heading_at(kind, heading, start_phase, sign, radius, k, longitudinal):
        if kind[k] == CIRCULAR:
            phi = sign[k] * longitudinal / radius[k] + start_phase[k]
            return phi + PI / 2 * sign[k]
        return heading[k]  # straight: constant; other kinds are set by their own method afterwards

    @jit
    def heading_at(kind, heading, start_phase, sign, radius, rows, longitudinal):
        out = np.empty(rows.shape[0])
        for i in range(rows.shape[0]):
            out[i] = _heading_at(kind, heading, start_phase, sign, radius, rows[i], longitudinal[i])
        return out

    @jit
    def on_lane(width, vehicle_length, length, rows, longitudinal, lateral, margin):
        out = np.empty(rows.shape[0], dtype=np.bool_)
        for i in range(rows.shape[0]):
            k, s = rows[i], longitudinal[i]
            out[i] = (
                abs(lateral[i]) <= width[k] / 2 + margin
                and -vehicle_length[k] <= s
                and s < length[k] + vehicle_length[k]
            )
        return out

    @jit
    def leaders(
        kind, origin, direction, lateral, start_phase, sign, radius, width, vehicle_length, length, lanes,
        positions, landmark, inverse, who, margin, rounding,
    ):  # fmt: skip
        """vector_control._leaders for lanes of the stock on_lane (straight and circular): every entity's
        longitudinal coordinate on each query's lane (rows of ``lanes``), and the index of the leader (-1: none)."""
        m = positions.shape[0]
        s_all = np.empty((lanes.shape[0], m))
        on_all = np.empty((lanes.shape[0], m), dtype=np.bool_)
        for a in range(lanes.shape[0]):
            k = lanes[a]
            for j in range(m):
                s, r = _local(
                    kind, origin, direction, lateral, start_phase, sign, radius, k, positions[j, 0],
                    positions[j, 1], rounding,
                )  # fmt: skip
                s_all[a, j] = s
                on_all[a, j] = (
                    abs(r) <= width[k] / 2 + margin and -vehicle_length[k] <= s and s < length[k] + vehicle_length[k]
                )
        q_count = who.shape[0]
        s_out = np.empty((q_count, m))
        front = np.full(q_count, -1, dtype=np.int64)
        for q in range(q_count):
            a = inverse[q]
            s_out[q] = s_all[a]
            own = s_all[a, who[q]]
            nearest = np.inf
            for j in range(m):  # the last entity at the smallest s ahead, as the stock loop keeps it
                if j == who[q] or landmark[j] or not on_all[a, j]:
                    continue
                s = s_all[a, j]
                if own <= s and s <= nearest:
                    nearest, front[q] = s, j
        return s_out, front

    @jit
    def _not_zero(x):
        if abs(x) > NOT_ZERO:
            return x
        return NOT_ZERO if x >= 0 else -NOT_ZERO

    @jit
    def _clip(x, low, high):
        return min(max(x, low), high)

    @jit
    def idm(speed, comfort_max, comfort_min, delta, distance_wanted, time_wanted, target, d, dv, has_front):
        """ScalarControl.acceleration of each vehicle (vector_control.idm's arithmetic): ``target`` its speed
        target (clipped to the lane's limit by the caller), ``d`` and ``dv`` the gap and closing speed to its
        leader where ``has_front``."""
        out = np.empty(speed.shape[0])
        for i in range(speed.shape[0]):
            v = speed[i]
            a = comfort_max[i] * (1 - np.power(max(v, 0) / abs(_not_zero(target[i])), delta[i]))
            if has_front[i]:
                ab = -comfort_max[i] * comfort_min[i]
                gap = distance_wanted[i] + v * time_wanted[i] + v * dv[i] / (2 * np.sqrt(ab))
                a -= comfort_max[i] * np.power(gap / _not_zero(d[i]), 2)
            out[i] = a
        return out

    @jit
    def steering(
        kind, origin, direction, lateral, heading_table, start_phase, sign, radius, rows, positions, speed, heading,
        tau_pursuit, kp_lateral, kp_heading, half_length, max_steering, rounding,
    ):  # fmt: skip
        """vector_control.steering_control for lanes of known kinds (straight and circular)."""
        out = np.empty(rows.shape[0])
        for i in range(rows.shape[0]):
            k = rows[i]
            s, r = _local(
                kind, origin, direction, lateral, start_phase, sign, radius, k, positions[i, 0], positions[i, 1],
                rounding,
            )  # fmt: skip
            future_heading = _heading_at(
                kind, heading_table, start_phase, sign, radius, k, s + speed[i] * tau_pursuit[i]
            )
            lateral_speed_command = -kp_lateral[i] * r
            heading_command = np.arcsin(_clip(lateral_speed_command / _not_zero(speed[i]), -1, 1))
            heading_ref = future_heading + _clip(heading_command, -PI / 4, PI / 4)
            heading_rate_command = kp_heading[i] * wrap_to_pi(heading_ref - heading[i])
            slip = np.arcsin(_clip(half_length[i] / _not_zero(speed[i]) * heading_rate_command, -1, 1))
            out[i] = _clip(np.arctan(2 * np.tan(slip)), -max_steering[i], max_steering[i])
        return out

    @jit
    def bicycle(steering, acceleration, heading, speed, half_length, dt):
        """Vehicle.step's kinematic update: (velocity (N, 2), new heading, new speed)."""
        n = speed.shape[0]
        velocity = np.empty((n, 2))
        new_heading, new_speed = np.empty(n), np.empty(n)
        for i in range(n):
            beta = np.arctan(1 / 2 * np.tan(steering[i]))
            course = heading[i] + beta
            velocity[i, 0] = speed[i] * np.cos(course)
            velocity[i, 1] = speed[i] * np.sin(course)
            new_heading[i] = heading[i] + speed[i] * np.sin(beta) / half_length[i] * dt
            new_speed[i] = speed[i] + acceleration[i] * dt
        return velocity, new_heading, new_speed

    @jit
    def close_pairs(pos_a, diag_a, speed_a, pos_b, diag_b, dt, slack, upper):
        """The pairs (i, j) in row-major order that may pass the stock spherical collision pre-check (within
        ``slack`` metres of its reach, which rounding never exceeds; the stock check runs again on each):
        entities a against b, only i < j where ``upper`` (a and b the same vehicles)."""
        ii, jj = [], []
        for i in range(pos_a.shape[0]):
            for j in range(i + 1 if upper else 0, pos_b.shape[0]):
                dx, dy = pos_b[j, 0] - pos_a[i, 0], pos_b[j, 1] - pos_a[i, 1]
                reach = (diag_a[i] + diag_b[j]) / 2 + speed_a[i] * dt + slack
                if dx * dx + dy * dy <= reach * reach:
                    ii.append(i)
                    jj.append(j)
        return ii, jj

    @jit
    def matmul_rows2(points, matrix, rounding):
        """``points @ matrix`` for (N, 2) points and a 2x2 matrix, rounded as ``rounding`` says."""
        out = np.empty((points.shape[0], 2))
        for i in range(points.shape[0]):
            for j in range(2):
                out[i, j] = _dot(points[i, 0], points[i, 1], matrix[0, j], matrix[1, j], rounding)
        return out

    @jit
    def camera_image(
        grid, ego, rotation, origin, resolution, labels, route, colours, route_layer, road, off_road, boxes, cos,
        sin, box_colours, rounding,
    ):  # fmt: skip
        """sensors/camera.py ``camera_frame`` before the weather: the world raster's label (or the route) under
        every pixel of ``grid`` (H, W, 2), then each box (x, y, heading, length, width, in the ego frame) painted
        over it in order with its colour, with camera_frame's arithmetic."""
        h, w = grid.shape[0], grid.shape[1]
        image = np.empty((h, w, 3), dtype=np.uint8)
        nx, ny = labels.shape[0], labels.shape[1]
        for a in range(h):
            for b in range(w):
                g0, g1 = grid[a, b, 0], grid[a, b, 1]
                x = ego[0] + _dot(g0, g1, rotation[0, 0], rotation[1, 0], rounding)
                y = ego[1] + _dot(g0, g1, rotation[0, 1], rotation[1, 1], rounding)
                ix = np.int64(np.floor((x - origin[0]) / resolution))
                iy = np.int64(np.floor((y - origin[1]) / resolution))
                layer = off_road
                if 0 <= ix < nx and 0 <= iy < ny:
                    layer = labels[ix, iy]
                    if route[ix, iy] and layer == road:
                        layer = route_layer
                image[a, b, 0], image[a, b, 1], image[a, b, 2] = colours[layer, 0], colours[layer, 1], colours[layer, 2]
        for k in range(boxes.shape[0]):
            bx, by, length, width = boxes[k, 0], boxes[k, 1], boxes[k, 3], boxes[k, 4]
            reach = (length + width) / 2 + 1e-6
            for a in range(h):
                if abs(grid[a, 0, 0] - bx) > reach:
                    continue
                for b in range(w):
                    if abs(grid[0, b, 1] - by) > reach:
                        continue
                    d0, d1 = grid[a, b, 0] - bx, grid[a, b, 1] - by
                    along = d0 * cos[k] + d1 * sin[k]
                    across = -d0 * sin[k] + d1 * cos[k]
                    if abs(along) <= length / 2 and abs(across) <= width / 2:
                        image[a, b, 0], image[a, b, 1], image[a, b, 2] = (
                            box_colours[k, 0], box_colours[k, 1], box_colours[k, 2],
                        )  # fmt: skip
        return image

    @jit
    def _append(out, kinds, count, x0, y0, x1, y1, kind, ego):
        out[count, 0], out[count, 1], out[count, 2], out[count, 3] = x0 - ego[0], y0 - ego[1], x1 - x0, y1 - y0
        kinds[count] = kind
        return count + 1

    @jit
    def lidar_cast(directions, ego, curbs, vehicle_corners, obstacle_corners, reach, codes, nothing):
        """sensors/lidar.py ``lidar_scan``'s nearest hits: for each ray (unit ``directions``, from ``ego``), the
        nearest of the segments ``_segments_near`` keeps (its tests, its order: the curbs, then the vehicles' and
        the obstacles' box edges; ``codes``: their hit kinds) hit before ``reach``: (distance, kind), or (reach,
        ``nothing``)."""
        total = curbs.shape[0] + 4 * (vehicle_corners.shape[0] + obstacle_corners.shape[0])
        segments, kinds = np.empty((total, 4)), np.empty(total)
        m = 0
        for j in range(curbs.shape[0]):
            x0, y0, x1, y1 = curbs[j, 0], curbs[j, 1], curbs[j, 2], curbs[j, 3]
            mx, my = 0.5 * (x0 + x1) - ego[0], 0.5 * (y0 + y1) - ego[1]
            half = 0.5 * np.sqrt((x1 - x0) * (x1 - x0) + (y1 - y0) * (y1 - y0))
            if np.sqrt(mx * mx + my * my) - half < reach:
                m = _append(segments, kinds, m, x0, y0, x1, y1, codes[0], ego)
        for corners, code in ((vehicle_corners, codes[1]), (obstacle_corners, codes[2])):
            for b in range(corners.shape[0]):
                cx = (((corners[b, 0, 0] + corners[b, 1, 0]) + corners[b, 2, 0]) + corners[b, 3, 0]) / 4
                cy = (((corners[b, 0, 1] + corners[b, 1, 1]) + corners[b, 2, 1]) + corners[b, 3, 1]) / 4
                cx, cy = cx - ego[0], cy - ego[1]
                if not np.sqrt(cx * cx + cy * cy) < reach + 5.0:
                    continue
                for c in range(4):
                    d = (c + 1) % 4
                    m = _append(segments, kinds, m, corners[b, c, 0], corners[b, c, 1], corners[b, d, 0],
                                corners[b, d, 1], code, ego)  # fmt: skip
        rays = directions.shape[0]
        t, kind = np.full(rays, reach), np.full(rays, nothing)
        for i in range(rays):
            d0, d1 = directions[i, 0], directions[i, 1]
            best, which = np.inf, -1
            for j in range(m):
                a0, a1, e0, e1 = segments[j, 0], segments[j, 1], segments[j, 2], segments[j, 3]
                denom = d0 * e1 - d1 * e0
                if not abs(denom) > 1e-9:
                    continue
                tt = (a0 * e1 - a1 * e0) / denom
                ss = (a0 * d1 - a1 * d0) / denom
                if tt > 0 and ss >= 0 and ss <= 1 and tt < reach and tt < best:
                    best, which = tt, j
            if which >= 0:
                t[i], kind[i] = best, kinds[which]
        return t, kind

    @jit
    def maybe_on(kind, origin, direction, lateral, radius, width, vehicle_length, length, stock_on_lane, positions,
                 margin, slack):  # fmt: skip
        """LaneTable.maybe_on: (L, N) mask of the positions that may pass each lane's on_lane (a pre-filter)."""
        lanes, n = kind.shape[0], positions.shape[0]
        out = np.ones((lanes, n), dtype=np.bool_)
        for k in range(lanes):
            if not stock_on_lane[k]:
                continue
            half, reach = width[k] / 2 + margin + slack, vehicle_length[k] + slack
            for i in range(n):
                dx, dy = positions[i, 0] - origin[k, 0], positions[i, 1] - origin[k, 1]
                if kind[k] == STRAIGHT:
                    s = dx * direction[k, 0] + dy * direction[k, 1]
                    r = dx * lateral[k, 0] + dy * lateral[k, 1]
                    out[k, i] = abs(r) <= half and s >= -reach and s < length[k] + reach
                else:
                    out[k, i] = abs(radius[k] - np.hypot(dx, dy)) <= half
        return out

    @jit
    def _math_probe(x, y, speed):
        out = np.empty((10, x.shape[0]))
        for i in range(x.shape[0]):
            out[0, i], out[1, i], out[2, i] = np.sin(y[i]), np.cos(y[i]), np.tan(x[i])
            out[3, i], out[4, i], out[5, i] = np.arctan(y[i]), np.arctan2(x[i], y[i]), np.arcsin(x[i])
            out[6, i], out[7, i] = np.power(speed[i], x[i] + 4), np.sqrt(speed[i])
            out[8, i], out[9, i] = np.hypot(x[i], y[i]), wrap_to_pi(y[i])
        return out

    @jit
    def lane_candidates(kind, origin, direction, lateral, heading, start_phase, sign, radius, length, positions,
                        headings, slack):  # fmt: skip
        """LaneTable.closest's pre-selection: for each (position, heading), the lanes whose distance_with_heading
        (array arithmetic, within rounding of stock) is within ``slack`` of the smallest; lanes of other kinds
        are always candidates (evaluated by stock)."""
        n, lanes = positions.shape[0], kind.shape[0]
        d = np.empty(lanes)
        out = np.zeros((n, lanes), dtype=np.bool_)
        for i in range(n):
            x, y, h = positions[i, 0], positions[i, 1], headings[i]
            best = np.inf
            for k in range(lanes):
                dx, dy = x - origin[k, 0], y - origin[k, 1]
                if kind[k] == STRAIGHT:
                    s = dx * direction[k, 0] + dy * direction[k, 1]
                    r = dx * lateral[k, 0] + dy * lateral[k, 1]
                    lane_heading = heading[k]
                elif kind[k] == CIRCULAR:
                    start = start_phase[k]
                    phi = start + wrap_to_pi(np.arctan2(dy, dx) - start)
                    s = sign[k] * (phi - start) * radius[k]
                    r = sign[k] * (radius[k] - np.hypot(dx, dy))
                    lane_heading = sign[k] * s / radius[k] + start + PI / 2 * sign[k]
                else:
                    d[k] = np.nan
                    continue
                d[k] = abs(r) + max(s - length[k], 0) + max(-s, 0) + abs(wrap_to_pi(h - lane_heading))
                best = min(best, d[k])
            for k in range(lanes):
                out[i, k] = kind[k] == OTHER or d[k] <= best + slack
        return out


def _probe_rounding() -> int | None:
    """Which of the kernels' dot products rounds as ``np.dot`` of two 2-vectors here, and whether their sin, cos,
    tan, atan, atan2, asin, pow, sqrt and remainder give numpy's bits; None: some do not (kernels off)."""
    rng = np.random.default_rng(0)
    a, b = rng.uniform(-300, 300, (512, 2)), rng.uniform(-1, 1, (512, 2))
    expected = np.array([np.dot(p, q) for p, q in zip(a, b, strict=True)])
    found = next((m for m in (0, 1, 2) if np.array_equal(dots(a, b, m), expected)), None)
    if found is None:
        return None
    x = rng.uniform(-1, 1, 512)
    y = rng.uniform(-60, 60, 512)
    speed = np.abs(y)
    expected_math = np.stack(
        [
            np.sin(y), np.cos(y), np.tan(x), np.arctan(y), np.arctan2(x, y), np.arcsin(x),
            np.power(speed, x + 4), np.sqrt(speed), np.hypot(x, y), ((y + np.pi) % TWO_PI) - np.pi,
        ]
    )  # fmt: skip
    got = bicycle(x, y, y, speed, speed + 1, 0.1)
    want = _bicycle_numpy(x, y, y, speed, speed + 1, 0.1)
    same = np.array_equal(_math_probe(x, y, speed), expected_math)
    return found if same and all(np.array_equal(g, w) for g, w in zip(got, want, strict=True)) else None


def _bicycle_numpy(steering, acceleration, heading, speed, half_length, dt):
    """vector_road.step_kinematics's numpy arithmetic, the reference of the probe."""
    beta = np.arctan(1 / 2 * np.tan(steering))
    course = heading + beta
    velocity = speed[:, None] * np.stack([np.cos(course), np.sin(course)], axis=1)
    return velocity, heading + speed * np.sin(beta) / half_length * dt, speed + acceleration * dt


@functools.cache
def matmul_rounding(shape: tuple[int, ...]) -> int | None:
    """Which dot product rounds as numpy's ``(points of shape) @ (2, 2)`` does here (numpy picks its matmul loop
    by the arrays' shapes, so the camera asks for its pixel grid's); None: none does (or the loops are off)."""
    if not ENABLED:
        return None
    rng = np.random.default_rng(1)
    points = rng.uniform(-60, 60, shape)
    angle = rng.uniform(-np.pi, np.pi)
    rotation = np.array([[np.cos(angle), np.sin(angle)], [-np.sin(angle), np.cos(angle)]])
    expected = (points @ rotation).reshape(-1, 2)
    flat = points.reshape(-1, 2)
    return next((m for m in (0, 1, 2) if np.array_equal(matmul_rows2(flat, rotation, m), expected)), None)


DOT_ROUNDING = _probe_rounding() if numba is not None and os.environ.get("URBANEXP_KERNELS", "1") != "0" else None
ENABLED = DOT_ROUNDING is not None
