"""The vector core's traffic decisions and steps as compiled loops: the traffic's commands (leaders, IDM, the steering
controller), MOBIL's neighbour search and the bicycle update (vector_control.py, vector_road.py); and the fast
layer's (fast_road.py), which both cores use: the collision pre-check, the regulation's conflict test over two
predicted paths (highway-env's rectangle test) and the ego's predicted path."""

from __future__ import annotations

import numpy as np

from urbanexp.envs.kernels import PI
from urbanexp.envs.kernels.arith import _clip, _dot, _not_zero, jit, wrap_to_pi
from urbanexp.envs.kernels.lanes import _heading_at, _local
from urbanexp.envs.kernels.numpy_loops import arcsin, arctan, power, tan


@jit
def neighbours(
    kind, origin, direction, lateral, start_phase, sign, radius, width, vehicle_length, length, k, positions,
    landmark, who, margin, rounding,
):  # fmt: skip
    """The stock ``Road.neighbour_vehicles`` of entity ``who`` on the lane of row ``k`` (the stock on_lane, no
    connected lanes): the indices of the vehicle in front and the one behind (-1: none), kept as the stock loop over
    the entities keeps them (the last at the smallest s ahead, the first at the largest s behind)."""
    own, _ = _local(kind, origin, direction, lateral, start_phase, sign, radius, k, positions[who, 0],
                    positions[who, 1], rounding)  # fmt: skip
    front, rear = -1, -1
    s_front, s_rear = 0.0, 0.0
    for j in range(positions.shape[0]):
        if j == who or landmark[j]:
            continue
        s, r = _local(
            kind, origin, direction, lateral, start_phase, sign, radius, k, positions[j, 0], positions[j, 1],
            rounding,
        )  # fmt: skip
        if not (abs(r) <= width[k] / 2 + margin and -vehicle_length[k] <= s and s < length[k] + vehicle_length[k]):
            continue
        if own <= s and (front < 0 or s <= s_front):
            s_front, front = s, j
        if s < own and (rear < 0 or s > s_rear):
            s_rear, rear = s, j
    return front, rear


@jit
def commands(
    kind, origin, direction, lateral, start_phase, sign, radius, width, vehicle_length, length, heading_table,
    positions, headings, speeds, landmark, ego, current, target, changing, target_speed, comfort_max, comfort_min,
    delta, distance_wanted, time_wanted, acc_max, tau_pursuit, kp_lateral, kp_heading, half_length, max_steering,
    margin, rounding,
):  # fmt: skip
    """vector_control.commands for lanes of the stock on_lane: ScalarControl.act's (acceleration, steering) of each
    vehicle i, entity ``ego[i]`` on lane row ``current[i]`` heading for ``target[i]``. The entities' ``positions``,
    ``headings`` and ``speeds`` are all the stock act reads of the others (a velocity is speed times (cos, sin) of
    the heading); ``target_speed`` is already clipped to the lane's limit."""
    n = ego.shape[0]
    acceleration = np.empty(n)
    for i in range(n):
        a = _idm(
            kind, origin, direction, lateral, start_phase, sign, radius, width, vehicle_length, length, positions,
            headings, speeds, landmark, ego[i], current[i], current[i], target_speed[i], comfort_max[i],
            comfort_min[i], delta[i], distance_wanted[i], time_wanted[i], margin, rounding,
        )  # fmt: skip
        if changing[i]:  # the slower of the current and target lanes (Python's min: the first of equals)
            b = _idm(
                kind, origin, direction, lateral, start_phase, sign, radius, width, vehicle_length, length,
                positions, headings, speeds, landmark, ego[i], target[i], current[i], target_speed[i],
                comfort_max[i], comfort_min[i], delta[i], distance_wanted[i], time_wanted[i], margin, rounding,
            )  # fmt: skip
            if b < a:
                a = b
        acceleration[i] = _clip(a, -acc_max[i], acc_max[i])
    steer = steering(
        kind, origin, direction, lateral, start_phase, sign, radius, heading_table, target, positions[ego],
        speeds[ego], headings[ego], tau_pursuit, kp_lateral, kp_heading, half_length, max_steering, rounding,
    )  # fmt: skip
    return acceleration, steer


@jit
def _idm(
    kind, origin, direction, lateral, start_phase, sign, radius, width, vehicle_length, length, positions, headings,
    speeds, landmark, e, k, own_lane, target_speed, comfort_max, comfort_min, delta, distance_wanted, time_wanted,
    margin, rounding,
):  # fmt: skip
    """ScalarControl.acceleration of entity ``e`` behind the leader the stock search finds on lane row ``k``, the
    gap measured on the vehicle's own lane ``own_lane`` (lane_distance_to), with the stock arithmetic."""
    v = speeds[e]
    a = comfort_max * (1 - power(max(v, 0) / abs(_not_zero(target_speed)), delta))
    front, _ = neighbours(
        kind, origin, direction, lateral, start_phase, sign, radius, width, vehicle_length, length, k, positions,
        landmark, e, margin, rounding,
    )  # fmt: skip
    if front < 0:
        return a
    s_front, _ = _local(kind, origin, direction, lateral, start_phase, sign, radius, own_lane, positions[front, 0],
                        positions[front, 1], rounding)  # fmt: skip
    s_own, _ = _local(kind, origin, direction, lateral, start_phase, sign, radius, own_lane, positions[e, 0],
                      positions[e, 1], rounding)  # fmt: skip
    d = s_front - s_own
    cos_e, sin_e = np.cos(headings[e]), np.sin(headings[e])
    dx = speeds[e] * cos_e - speeds[front] * np.cos(headings[front])
    dy = speeds[e] * sin_e - speeds[front] * np.sin(headings[front])
    dv = _dot(dx, dy, cos_e, sin_e, rounding)  # np.dot(ego.velocity - front.velocity, ego.direction)
    ab = -comfort_max * comfort_min
    gap = distance_wanted + v * time_wanted + v * dv / (2 * np.sqrt(ab))
    return a - comfort_max * power(gap / _not_zero(d), 2.0)


@jit
def steering(
    kind, origin, direction, lateral, start_phase, sign, radius, heading_table, rows, positions, speed, heading,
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
        future_heading = _heading_at(kind, heading_table, start_phase, sign, radius, k, s + speed[i] * tau_pursuit[i])
        lateral_speed_command = -kp_lateral[i] * r
        heading_command = arcsin(_clip(lateral_speed_command / _not_zero(speed[i]), -1, 1))
        heading_ref = future_heading + _clip(heading_command, -PI / 4, PI / 4)
        heading_rate_command = kp_heading[i] * wrap_to_pi(heading_ref - heading[i])
        slip = arcsin(_clip(half_length[i] / _not_zero(speed[i]) * heading_rate_command, -1, 1))
        out[i] = _clip(arctan(2 * tan(slip)), -max_steering[i], max_steering[i])
    return out


@jit
def bicycle(steering, acceleration, heading, speed, half_length, dt):
    """Vehicle.step's kinematic update: (velocity (N, 2), new heading, new speed)."""
    n = speed.shape[0]
    velocity = np.empty((n, 2))
    new_heading, new_speed = np.empty(n), np.empty(n)
    for i in range(n):
        beta = arctan(1 / 2 * tan(steering[i]))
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
def _corners(cx, cy, length, width, angle, rounding):
    """highway-env's ``rect_corners(center, length, width, angle, include_midpoints=True, include_center=True)``:
    the 9 points (the corners, the centre, the edge midpoints), its rotation matmul rounded as ``rounding`` says."""
    hl, hw = length / 2, width / 2
    x = np.array([-hl - 0.0, -hl + 0.0, hl + 0.0, hl - 0.0, 0.0, -hl, hl, -0.0, 0.0])
    y = np.array([-0.0 - hw, -0.0 + hw, 0.0 + hw, 0.0 - hw, 0.0, -0.0, 0.0, -hw, hw])
    c, s = np.cos(angle), np.sin(angle)
    out = np.empty((9, 2))
    for k in range(9):
        out[k, 0] = _dot(c, -s, x[k], y[k], rounding) + cx
        out[k, 1] = _dot(s, c, x[k], y[k], rounding) + cy
    return out


@jit
def _in_rotated(px, py, cx, cy, length, width, angle, rounding):
    """highway-env's ``point_in_rotated_rectangle`` (its rotation as it writes it), the 2x2 dot rounded as
    ``rounding`` says: (inside, the rotated offset's x and y)."""
    c, s = np.cos(angle), np.sin(angle)
    dx, dy = px - cx, py - cy
    ux = _dot(c, -s, dx, dy, rounding)
    uy = _dot(s, c, dx, dy, rounding)
    return -length / 2 <= ux <= length / 2 and -width / 2 <= uy <= width / 2, ux, uy


@jit
def _corner_inside(x1, y1, l1, w1, a1, x2, y2, l2, w2, a2, corner_rounding, point_rounding):
    corners = _corners(x1, y1, l1, w1, a1, corner_rounding)
    for k in range(9):
        if _in_rotated(corners[k, 0], corners[k, 1], x2, y2, l2, w2, a2, point_rounding)[0]:
            return True
    return False


@jit
def paths_conflict(p1, h1, length1, width1, p2, h2, length2, width2, reach, dot_rounding, corner_rounding,
                   point_rounding):  # fmt: skip
    """The stock RegulatedRoad.is_conflict_possible's loop over the predicted paths: at some time the two come
    within ``reach`` (the stock 1-D ``np.linalg.norm``, the square root of ``np.dot``: ``dot_rounding``) and
    highway-env's ``rotated_rectangles_intersect`` of the (length, width) boxes there holds (a corner, the centre or
    an edge midpoint of either inside the other)."""
    for k in range(p1.shape[0]):
        dx, dy = p2[k, 0] - p1[k, 0], p2[k, 1] - p1[k, 1]
        if not np.sqrt(_dot(dx, dy, dx, dy, dot_rounding)) <= reach:
            continue
        x1, y1, x2, y2 = p1[k, 0], p1[k, 1], p2[k, 0], p2[k, 1]
        if _corner_inside(x1, y1, length1, width1, h1[k], x2, y2, length2, width2, h2[k], corner_rounding,
                          point_rounding):  # fmt: skip
            return True
        if _corner_inside(x2, y2, length2, width2, h2[k], x1, y1, length1, width1, h1[k], corner_rounding,
                          point_rounding):  # fmt: skip
            return True
    return False


@jit
def kinematic_path(x, y, heading, speed, steering, crashed, impact_x, impact_y, has_impact, max_speed, min_speed,
                   half_length, dts):  # fmt: skip
    """fast_road.predict_trajectory's loop for a plain kinematic vehicle: positions (T, 2) and headings (T,) after
    each of ``dts``, at zero acceleration and constant steering, with the stock step's crash and speed clamping."""
    positions, headings = np.empty((dts.shape[0], 2)), np.empty(dts.shape[0])
    acceleration = 0.0
    for k in range(dts.shape[0]):
        dt = dts[k]
        if crashed:
            steering, acceleration = 0.0, -1.0 * speed
        if speed > max_speed:
            limit = 1.0 * (max_speed - speed)
            acceleration = limit if limit < acceleration else acceleration  # Python's min: the first of equals
        elif speed < min_speed:
            limit = 1.0 * (min_speed - speed)
            acceleration = limit if limit > acceleration else acceleration
        beta = arctan(1 / 2 * tan(steering))
        x = x + speed * np.cos(heading + beta) * dt
        y = y + speed * np.sin(heading + beta) * dt
        if has_impact:
            x, y = x + impact_x, y + impact_y
            crashed, has_impact = True, False
        heading = heading + speed * np.sin(beta) / half_length * dt
        speed = speed + acceleration * dt
        positions[k, 0], positions[k, 1], headings[k] = x, y, heading
    return positions, headings
