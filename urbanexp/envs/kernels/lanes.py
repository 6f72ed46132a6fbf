"""Lane geometry as compiled loops: ``LaneTable``'s local coordinates, headings and on-lane tests, the neighbour
search's pre-filter and the closest-lane candidates (lane_table.py), with its arithmetic in its order."""

from __future__ import annotations

import numpy as np

from urbanexp.envs.kernels import CIRCULAR, OTHER, PI, STRAIGHT
from urbanexp.envs.kernels.arith import _dot, jit, wrap_to_pi
from urbanexp.envs.kernels.numpy_loops import arctan2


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
        phi = start + wrap_to_pi(arctan2(dy, dx) - start)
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
def ends_passed(kind, origin, direction, lateral, start_phase, sign, radius, length, vehicle_length, stock_after_end,
                rows, positions, which, rounding):  # fmt: skip
    """``AbstractLane.after_end`` of lane ``rows[i]`` at ``positions[which[i]]`` (longitudinal > length - VEHICLE_LENGTH
    / 2): (tested, passed); a row < 0 or of a lane whose after_end is not the stock one is not tested."""
    n = rows.shape[0]
    tested, passed = np.zeros(n, dtype=np.bool_), np.zeros(n, dtype=np.bool_)
    for i in range(n):
        k = rows[i]
        if k < 0 or not stock_after_end[k]:
            continue
        s, _ = _local(kind, origin, direction, lateral, start_phase, sign, radius, k, positions[which[i], 0],
                      positions[which[i], 1], rounding)  # fmt: skip
        tested[i], passed[i] = True, s > length[k] - vehicle_length[k] / 2
    return tested, passed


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
            abs(lateral[i]) <= width[k] / 2 + margin and -vehicle_length[k] <= s and s < length[k] + vehicle_length[k]
        )
    return out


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
def _distance_with_heading(kind, origin, direction, lateral, heading, start_phase, sign, radius, length, k, x, y, h):
    """AbstractLane.distance_with_heading of lane k (straight or circular) in array arithmetic (within rounding)."""
    dx, dy = x - origin[k, 0], y - origin[k, 1]
    if kind[k] == STRAIGHT:
        s = dx * direction[k, 0] + dy * direction[k, 1]
        r = dx * lateral[k, 0] + dy * lateral[k, 1]
        lane_heading = heading[k]
    else:
        start = start_phase[k]
        phi = start + wrap_to_pi(arctan2(dy, dx) - start)
        s = sign[k] * (phi - start) * radius[k]
        r = sign[k] * (radius[k] - np.hypot(dx, dy))
        lane_heading = sign[k] * s / radius[k] + start + PI / 2 * sign[k]
    return abs(r) + max(s - length[k], 0) + max(-s, 0) + abs(wrap_to_pi(h - lane_heading))


@jit
def lane_candidates(kind, origin, direction, lateral, heading, start_phase, sign, radius, length, box, positions,
                    headings, slack):  # fmt: skip
    """LaneTable.closest's pre-selection: for each (position, heading), the lanes whose distance_with_heading
    (array arithmetic, within rounding of stock) is within ``slack`` of the smallest; lanes of other kinds
    are always candidates (evaluated by stock). A lane whose ``box`` (lane_index.py ``lane_box``: the Euclidean
    distance to it is a lower bound of the distance) is farther than ``slack`` beyond the best distance found so far
    cannot be a candidate and is not evaluated; the lane of the nearest box is evaluated first."""
    n, lanes = positions.shape[0], kind.shape[0]
    d, bound = np.empty(lanes), np.empty(lanes)
    out = np.zeros((n, lanes), dtype=np.bool_)
    for i in range(n):
        x, y, h = positions[i, 0], positions[i, 1], headings[i]
        first, low = -1, np.inf
        for k in range(lanes):
            bx = max(max(box[k, 0] - x, x - box[k, 2]), 0.0)
            by = max(max(box[k, 1] - y, y - box[k, 3]), 0.0)
            bound[k] = np.sqrt(bx * bx + by * by)
            if kind[k] != OTHER and bound[k] < low:
                first, low = k, bound[k]
        best = np.inf
        if first >= 0:
            best = _distance_with_heading(
                kind, origin, direction, lateral, heading, start_phase, sign, radius, length, first, x, y, h
            )  # fmt: skip
        for k in range(lanes):
            if kind[k] == OTHER:
                d[k] = np.nan
            elif k == first:
                d[k] = best
            elif bound[k] > best + slack:
                d[k] = np.inf  # farther than any candidate
            else:
                d[k] = _distance_with_heading(
                    kind, origin, direction, lateral, heading, start_phase, sign, radius, length, k, x, y, h
                )  # fmt: skip
                best = min(best, d[k])
        for k in range(lanes):
            out[i, k] = kind[k] == OTHER or d[k] <= best + slack
    return out
