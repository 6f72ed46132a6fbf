"""The vector core's traffic decisions and steps as compiled loops: leaders, IDM, the steering controller and the
bicycle update (vector_control.py, vector_road.py), and the collision pre-check of the fast layer (fast_road.py)."""

from __future__ import annotations

import numpy as np

from urbanexp.envs.kernels import PI
from urbanexp.envs.kernels.arith import _clip, _not_zero, jit, wrap_to_pi
from urbanexp.envs.kernels.lanes import _heading_at, _local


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
