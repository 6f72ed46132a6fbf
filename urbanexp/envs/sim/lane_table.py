"""The lanes of a road network as arrays: what the vector core and the fast layer's searches compute for many
positions at once.

Exact where the stock result is a number that later arithmetic uses (``local``, ``heading_at``): the same operations
in the same order on arrays. numpy's array loops round sin, cos, tan, arctan, arctan2, arcsin, power, remainder and
sqrt as its scalar calls do on this build, and a stack of 1x2 by 2x1 matmuls rounds as ``np.dot`` of two 2-vectors
(whether or not the BLAS's ddot fuses the multiply-add: it does on one machine this ran on, not on another; see
``dot_rows``): tests/envs/sim/test_vector_core.py checks each premise. Lanes of kinds
other than straight and circular are evaluated one by one by their own methods.

Approximate (within rounding, about 1e-13 m at town scale) where the result only selects (``distances``,
``maybe_on``): the caller re-checks the near cases by stock code (``closest``: lanes within LOOKUP_SLACK of the
nearest; fast_road.py: positions within EPS of a lane's on_lane bounds).
"""

from __future__ import annotations

import numpy as np
from highway_env.road.lane import AbstractLane, CircularLane, StraightLane

from urbanexp.envs import kernels

LOOKUP_SLACK = 1e-6  # [m] lanes this close to the nearest (by array arithmetic) are evaluated again by stock code
TWO_PI = 2 * np.pi


def wrap_to_pi(x: np.ndarray) -> np.ndarray:
    """highway-env's ``utils.wrap_to_pi``, on arrays, bit for bit."""
    return ((x + np.pi) % TWO_PI) - np.pi


def dot_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise ``np.dot`` of two (N, 2) arrays with np.dot's rounding (a fused multiply-add per row on CPUs where
    np.dot fuses one, which a0*b0 + a1*b1 does not)."""
    return np.matmul(a[:, None, :], b[:, :, None])[:, 0, 0]


def _l1_with_heading(s, r, length, lane_heading, heading) -> np.ndarray:
    """AbstractLane.distance_with_heading from local coordinates, on arrays."""
    return np.abs(r) + np.maximum(s - length, 0) + np.maximum(-s, 0) + np.abs(wrap_to_pi(heading - lane_heading))


class LaneTable:
    """The straight and circular lanes of a network as arrays, in the stock scan order (which breaks ties)."""

    def __init__(self, indexes: list, lanes: list, boxes: np.ndarray) -> None:
        """``boxes``: (L, 4) xmin, ymin, xmax, ymax around each lane's centre line (lane_index.py ``lane_box``)."""
        self.indexes, self.lanes, self.boxes = indexes, lanes, boxes
        n = len(lanes)
        self.straight = np.array([type(lane) is StraightLane for lane in lanes], dtype=bool)
        self.circular = np.array([type(lane) is CircularLane for lane in lanes], dtype=bool)
        self.other = ~(self.straight | self.circular)  # always evaluated by the stock method
        self.kind = np.where(self.straight, kernels.STRAIGHT, np.where(self.circular, kernels.CIRCULAR, kernels.OTHER))
        self.straight_rows, self.circular_rows = np.flatnonzero(self.straight), np.flatnonzero(self.circular)
        self.origin = np.zeros((n, 2))  # straight: start; circular: centre
        self.direction = np.zeros((n, 2))
        self.lateral = np.zeros((n, 2))
        self.length = np.array([lane.length for lane in lanes], dtype=float)  # every kind: routes walk them all
        self.heading = np.zeros(n)
        self.radius = np.ones(n)
        self.start_phase = np.zeros(n)
        self.sign = np.ones(n)  # circular: +1 clockwise, -1 counter-clockwise
        self.row = {id(lane): k for k, lane in enumerate(lanes)}
        self.row_of_index = {index: k for k, index in enumerate(indexes)}  # (from, to, id) -> row
        self.width = np.array([lane.width if not self.other[k] else 0.0 for k, lane in enumerate(lanes)])
        self.vehicle_length = np.array([lane.VEHICLE_LENGTH for lane in lanes], dtype=float)
        # lanes whose on_lane is the stock one (a subclass may override it): the neighbour pre-filter's
        self.stock_on_lane = ~self.other & np.array([type(lane).on_lane is AbstractLane.on_lane for lane in lanes])
        self.stock_after_end = ~self.other & np.array([type(ln).after_end is AbstractLane.after_end for ln in lanes])
        for k, lane in enumerate(lanes):
            if self.straight[k]:
                self.origin[k], self.direction[k], self.lateral[k] = lane.start, lane.direction, lane.direction_lateral
                self.heading[k] = lane.heading
            elif self.circular[k]:
                self.origin[k], self.radius[k] = lane.center, lane.radius
                self.start_phase[k], self.sign[k] = lane.start_phase, lane.direction

    @property
    def geometry(self) -> tuple:
        """The arrays the kernels' lane coordinates read (kernels/lanes.py ``_local``), in their order."""
        return self.kind, self.origin, self.direction, self.lateral, self.start_phase, self.sign, self.radius

    def local(self, rows: np.ndarray, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``lanes[rows[i]].local_coordinates(positions[i])`` for every i, bit for bit: (longitudinal, lateral)."""
        if kernels.runs("local"):
            s, r = kernels.local(*self.geometry, rows, positions, kernels.DOT_ROUNDING)
            for i in np.flatnonzero(self.other[rows]):
                s[i], r[i] = self.lanes[rows[i]].local_coordinates(positions[i])
            return s, r
        s, r = np.empty(len(rows)), np.empty(len(rows))
        straight, circular = self.straight[rows], self.circular[rows]
        if straight.any():
            k = rows[straight]
            delta = positions[straight] - self.origin[k]
            s[straight] = dot_rows(delta, self.direction[k])
            r[straight] = dot_rows(delta, self.lateral[k])
        if circular.any():
            k = rows[circular]
            delta = positions[circular] - self.origin[k]
            start, sign = self.start_phase[k], self.sign[k]
            phi = start + wrap_to_pi(np.arctan2(delta[:, 1], delta[:, 0]) - start)
            s[circular] = sign * (phi - start) * self.radius[k]
            r[circular] = sign * (self.radius[k] - np.sqrt(dot_rows(delta, delta)))
        for i in np.flatnonzero(~(straight | circular)):
            s[i], r[i] = self.lanes[rows[i]].local_coordinates(positions[i])
        return s, r

    def heading_at(self, rows: np.ndarray, longitudinal: np.ndarray) -> np.ndarray:
        """``lanes[rows[i]].heading_at(longitudinal[i])`` for every i, bit for bit."""
        if kernels.runs("heading_at"):
            heading = kernels.heading_at(
                self.kind, self.heading, self.start_phase, self.sign, self.radius, rows, longitudinal
            )
        else:
            heading = self.heading[rows].copy()
            circular = self.circular[rows]
            if circular.any():
                k = rows[circular]
                sign = self.sign[k]
                phi = sign * longitudinal[circular] / self.radius[k] + self.start_phase[k]
                heading[circular] = phi + np.pi / 2 * sign
        for i in np.flatnonzero(self.other[rows]):
            heading[i] = self.lanes[rows[i]].heading_at(longitudinal[i])
        return heading

    def centre_at(self, rows: np.ndarray, longitudinal: np.ndarray) -> np.ndarray:
        """``lanes[rows[i]].position(longitudinal[i], 0)`` for every i, bit for bit: (N, 2) points on the centre
        lines."""
        points = np.empty((len(rows), 2))
        straight, circular = self.straight[rows], self.circular[rows]
        if straight.any():
            k, s = rows[straight], longitudinal[straight, None]
            points[straight] = self.origin[k] + s * self.direction[k] + 0 * self.lateral[k]
        if circular.any():
            k = rows[circular]
            phi = self.sign[k] * longitudinal[circular] / self.radius[k] + self.start_phase[k]
            radius = (self.radius[k] - 0 * self.sign[k])[:, None]
            points[circular] = self.origin[k] + radius * np.stack([np.cos(phi), np.sin(phi)], axis=1)
        for i in np.flatnonzero(self.other[rows]):
            points[i] = self.lanes[rows[i]].position(longitudinal[i], 0)
        return points

    def on_lane(self, rows, positions, longitudinal, lateral, margin: float) -> np.ndarray:
        """``lanes[rows[i]].on_lane(positions[i], longitudinal[i], lateral[i], margin)`` for every i (lanes whose
        on_lane is not the stock one by their own method)."""
        k = rows
        if kernels.runs("on_lane"):
            on = kernels.on_lane(self.width, self.vehicle_length, self.length, k, longitudinal, lateral, margin)
        else:
            on = (np.abs(lateral) <= self.width[k] / 2 + margin) & (-self.vehicle_length[k] <= longitudinal)
            on &= longitudinal < self.length[k] + self.vehicle_length[k]
        for i in np.flatnonzero(~self.stock_on_lane[k]):
            on[i] = self.lanes[k[i]].on_lane(positions[i], longitudinal[i], lateral[i], margin)
        return on

    def distances(self, positions: np.ndarray, headings: np.ndarray) -> np.ndarray:
        """(N, L) ``distance_with_heading`` of every position and heading to every lane; NaN for other kinds."""
        d = np.full((len(positions), len(self.lanes)), np.nan)
        h = headings[:, None]
        k = self.straight_rows
        if k.size:  # local coordinates along and across the lane; its heading is constant
            dx = positions[:, None, 0] - self.origin[k, 0]
            dy = positions[:, None, 1] - self.origin[k, 1]
            s = dx * self.direction[k, 0] + dy * self.direction[k, 1]
            r = dx * self.lateral[k, 0] + dy * self.lateral[k, 1]
            d[:, k] = _l1_with_heading(s, r, self.length[k], self.heading[k], h)
        k = self.circular_rows
        if k.size:  # the stock CircularLane.local_coordinates and heading_at
            dx = positions[:, None, 0] - self.origin[k, 0]
            dy = positions[:, None, 1] - self.origin[k, 1]
            start, sign, radius = self.start_phase[k], self.sign[k], self.radius[k]
            phi = start + wrap_to_pi(np.arctan2(dy, dx) - start)
            s = sign * (phi - start) * radius
            r = sign * (radius - np.hypot(dx, dy))
            d[:, k] = _l1_with_heading(s, r, self.length[k], sign * s / radius + start + np.pi / 2 * sign, h)
        return d

    def maybe_on(self, positions: np.ndarray, margin: float, slack: float) -> np.ndarray:
        """(L, N) mask of the positions that may pass each lane's ``on_lane(p, margin=margin)``.

        A position left out is farther from the lane than the stock test allows by more than ``slack`` metres
        (array and stock arithmetic differ by rounding only); lanes whose ``on_lane`` is not the stock straight or
        circular one keep every position. Circular lanes are tested across only (the along test is left to stock).
        """
        if kernels.runs("maybe_on"):
            return kernels.maybe_on(
                self.kind, self.origin, self.direction, self.lateral, self.radius, self.width, self.vehicle_length,
                self.length, self.stock_on_lane, positions, margin, slack,
            )  # fmt: skip
        dx = positions[None, :, 0] - self.origin[:, None, 0]
        dy = positions[None, :, 1] - self.origin[:, None, 1]
        half = (self.width / 2 + margin + slack)[:, None]
        s = dx * self.direction[:, 0, None] + dy * self.direction[:, 1, None]
        lat = dx * self.lateral[:, 0, None] + dy * self.lateral[:, 1, None]
        reach = (self.vehicle_length + slack)[:, None]
        straight = (np.abs(lat) <= half) & (s >= -reach) & (s < self.length[:, None] + reach)
        circular = np.abs(self.radius[:, None] - np.hypot(dx, dy)) <= half
        near = np.where(self.straight[:, None], straight, circular)
        near[~self.stock_on_lane] = True
        return near

    def closest(self, positions: np.ndarray, headings: np.ndarray) -> list[int]:
        """The row of the stock ``get_closest_lane_index`` of each (position, heading)."""
        if kernels.runs("lane_candidates"):
            candidates = kernels.lane_candidates(
                self.kind, self.origin, self.direction, self.lateral, self.heading, self.start_phase, self.sign,
                self.radius, self.length, self.boxes, positions, headings, LOOKUP_SLACK,
            )  # fmt: skip
        else:
            d = self.distances(positions, headings)
            nearest = np.nanmin(d, axis=1) if (~self.other).any() else np.full(len(d), np.inf)
            candidates = (d <= nearest[:, None] + LOOKUP_SLACK) | self.other
        found = candidates.argmax(axis=1).tolist()  # the stock lane is among the candidates: a single one is it
        for i in np.flatnonzero(candidates.sum(axis=1) != 1):
            best_d, best_k = np.inf, -1
            for k in np.flatnonzero(candidates[i]):  # ascending: network order, so strict < keeps the first of equals
                dk = self.lanes[k].distance_with_heading(positions[i], headings[i])
                if dk < best_d:
                    best_d, best_k = dk, k
            found[i] = int(best_k)
        return found
