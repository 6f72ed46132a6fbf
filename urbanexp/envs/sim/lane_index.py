"""Closest-lane lookup that returns exactly what highway-env's full scan returns, in a fraction of the time.

Stock ``RoadNetwork.get_closest_lane_index`` evaluates every lane of the network for every vehicle at
every simulation step. Here each lane gets an axis-aligned box around its centre line; the Euclidean
distance from a point to that box is a lower bound of the lane's (L1) ``distance`` and
``distance_with_heading`` (the L1 sum |lateral| + overshoot is at least the Euclidean distance to the
centre line, and the heading term is non-negative). Lanes are evaluated in order of that bound until
the bound exceeds the best distance found; every lane skipped is strictly farther than the best one,
so the stock answer, ties broken by network order, is unchanged.

Many lookups at once (``closest_lane_indices``, the vector core's): ``LaneTable`` computes
``distance_with_heading`` of every position to every straight or circular lane in one array expression; only the
lanes within LOOKUP_SLACK of the nearest (and lanes of other kinds) are evaluated again by the stock method, in
network order, ties to the first. The array distances differ from the stock ones by rounding (about 1e-13 m at
town scale, far below LOOKUP_SLACK), so the stock lane is always among those evaluated again, and is the one kept.
"""

from __future__ import annotations

import numpy as np
from highway_env.road.lane import AbstractLane, CircularLane, StraightLane
from highway_env.road.road import LaneIndex, RoadNetwork

LOOKUP_SLACK = 1e-6  # [m] lanes this close to the nearest (by array arithmetic) are evaluated again by stock code
TWO_PI = 2 * np.pi


def _wrap(x: np.ndarray) -> np.ndarray:
    """highway-env's ``wrap_to_pi``, on arrays."""
    return ((x + np.pi) % TWO_PI) - np.pi


def _l1_with_heading(s, r, length, lane_heading, heading) -> np.ndarray:
    """AbstractLane.distance_with_heading from local coordinates, on arrays."""
    return np.abs(r) + np.maximum(s - length, 0) + np.maximum(-s, 0) + np.abs(_wrap(heading - lane_heading))


class LaneTable:
    """The straight and circular lanes of a network as arrays, in the stock scan order (which breaks ties)."""

    def __init__(self, indexes: list, lanes: list) -> None:
        self.indexes, self.lanes = indexes, lanes
        n = len(lanes)
        self.straight = np.array([type(lane) is StraightLane for lane in lanes], dtype=bool)
        self.circular = np.array([type(lane) is CircularLane for lane in lanes], dtype=bool)
        self.other = ~(self.straight | self.circular)  # always evaluated by the stock method
        self.straight_rows, self.circular_rows = np.flatnonzero(self.straight), np.flatnonzero(self.circular)
        self.origin = np.zeros((n, 2))  # straight: start; circular: centre
        self.direction = np.zeros((n, 2))
        self.lateral = np.zeros((n, 2))
        self.length = np.zeros(n)
        self.heading = np.zeros(n)
        self.radius = np.ones(n)
        self.start_phase = np.zeros(n)
        self.sign = np.ones(n)  # circular: +1 clockwise, -1 counter-clockwise
        self.row = {id(lane): k for k, lane in enumerate(lanes)}
        self.half_width = np.array([lane.width / 2 if not self.other[k] else 0.0 for k, lane in enumerate(lanes)])
        self.vehicle_length = np.array([lane.VEHICLE_LENGTH for lane in lanes], dtype=float)
        # lanes whose on_lane is the stock one (a subclass may override it): the neighbour pre-filter's
        self.stock_on_lane = ~self.other & np.array([type(lane).on_lane is AbstractLane.on_lane for lane in lanes])
        for k, lane in enumerate(lanes):
            if self.straight[k]:
                self.origin[k], self.direction[k], self.lateral[k] = lane.start, lane.direction, lane.direction_lateral
                self.length[k], self.heading[k] = lane.length, lane.heading
            elif self.circular[k]:
                self.origin[k], self.length[k], self.radius[k] = lane.center, lane.length, lane.radius
                self.start_phase[k], self.sign[k] = lane.start_phase, lane.direction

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
            phi = start + _wrap(np.arctan2(dy, dx) - start)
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
        dx = positions[None, :, 0] - self.origin[:, None, 0]
        dy = positions[None, :, 1] - self.origin[:, None, 1]
        half = (self.half_width + margin + slack)[:, None]
        s = dx * self.direction[:, 0, None] + dy * self.direction[:, 1, None]
        lat = dx * self.lateral[:, 0, None] + dy * self.lateral[:, 1, None]
        reach = (self.vehicle_length + slack)[:, None]
        straight = (np.abs(lat) <= half) & (s >= -reach) & (s < self.length[:, None] + reach)
        circular = np.abs(self.radius[:, None] - np.hypot(dx, dy)) <= half
        near = np.where(self.straight[:, None], straight, circular)
        near[~self.stock_on_lane] = True
        return near

    def closest(self, positions: np.ndarray, headings: np.ndarray) -> list:
        """The stock ``get_closest_lane_index`` of each (position, heading)."""
        d = self.distances(positions, headings)
        nearest = np.nanmin(d, axis=1) if (~self.other).any() else np.full(len(d), np.inf)
        candidates = (d <= nearest[:, None] + LOOKUP_SLACK) | self.other
        single = candidates.sum(axis=1) == 1  # the stock lane is among the candidates: a single one is it
        first = candidates.argmax(axis=1)
        found = []
        for i, row in enumerate(candidates):
            if single[i]:
                found.append(self.indexes[first[i]])
                continue
            best_d, best_k = np.inf, -1
            for k in np.flatnonzero(row):  # ascending: network order, so strict < keeps the first of equals
                dk = self.lanes[k].distance_with_heading(positions[i], headings[i])
                if dk < best_d:
                    best_d, best_k = dk, k
            found.append(self.indexes[best_k])
        return found


def lane_box(lane) -> tuple[float, float, float, float]:
    """(xmin, ymin, xmax, ymax) enclosing the lane's centre line; an infinite box for unknown lane kinds."""
    if type(lane) is StraightLane:  # subclasses (SineLane) bend away from the chord
        pts = np.array([lane.start, lane.end])
        pad = 0.0
    elif type(lane) is CircularLane:
        phases = np.linspace(lane.start_phase, lane.end_phase, 65)
        pts = lane.center + lane.radius * np.stack([np.cos(phases), np.sin(phases)], axis=1)
        pad = lane.radius * (1.0 - np.cos(abs(lane.end_phase - lane.start_phase) / 128.0))  # chord sagitta
    else:
        return (-np.inf, -np.inf, np.inf, np.inf)
    lo, hi = pts.min(axis=0) - pad - 1e-9, pts.max(axis=0) + pad + 1e-9
    return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))


class IndexedRoadNetwork(RoadNetwork):
    """A RoadNetwork whose ``get_closest_lane_index`` prunes lanes by a lower bound (same results as stock)."""

    def __init__(self) -> None:
        super().__init__()
        self._indexes: list[LaneIndex] | None = None

    def add_lane(self, _from: str, _to: str, lane) -> None:
        super().add_lane(_from, _to, lane)
        self._indexes = None

    def _build_index(self) -> None:
        self._indexes, lanes = [], []
        for _from, to_dict in self.graph.items():  # the stock scan order, which breaks ties
            for _to, group in to_dict.items():
                for _id, lane in enumerate(group):
                    self._indexes.append((_from, _to, _id))
                    lanes.append(lane)
        self._lanes = lanes
        self._boxes = np.array([lane_box(lane) for lane in lanes]).reshape(-1, 4)
        self._table = LaneTable(self._indexes, lanes)

    @property
    def table(self) -> LaneTable:
        """The network's lanes as arrays (built on first use, again after a lane is added)."""
        if self._indexes is None:
            self._build_index()
        return self._table

    def closest_lane_indices(self, positions: np.ndarray, headings: np.ndarray) -> list[LaneIndex]:
        """``get_closest_lane_index`` of many (position, heading) pairs at once: the same lanes (``LaneTable``)."""
        return self.table.closest(positions, headings)

    def get_closest_lane_index(self, position: np.ndarray, heading: float | None = None) -> LaneIndex:
        if self._indexes is None:
            self._build_index()
        x, y = float(position[0]), float(position[1])
        b = self._boxes
        dx = np.maximum(np.maximum(b[:, 0] - x, x - b[:, 2]), 0.0)
        dy = np.maximum(np.maximum(b[:, 1] - y, y - b[:, 3]), 0.0)
        bound = np.sqrt(dx * dx + dy * dy)
        order = np.argsort(bound, kind="stable")
        best_d, best_k = np.inf, -1
        for k in order:
            if bound[k] > best_d:
                break
            d = self._lanes[k].distance_with_heading(position, heading)
            if d < best_d or (d == best_d and k < best_k):
                best_d, best_k = d, k
        return self._indexes[best_k]

    def position_heading_along_route(self, route, longitudinal: float, lateral: float, current_lane_index: LaneIndex):
        """Stock behaviour, except past a lane drop: for route steps without a lane id, stock keeps the
        current lane id after checking it against the *current* road's lane count, so a vehicle in a
        dropped lane raises IndexError on the narrower road ahead. Here the id is capped by that road's."""

        def head(step):
            if step[2] is not None:
                return step
            return (step[0], step[1], min(current_lane_index[2], len(self.graph[step[0]][step[1]]) - 1))

        lane_index = head(route[0])
        while len(route) > 1 and longitudinal > self.get_lane(lane_index).length:
            longitudinal -= self.get_lane(lane_index).length
            route = route[1:]
            lane_index = head(route[0])
        lane = self.get_lane(lane_index)
        return lane.position(longitudinal, lateral), lane.heading_at(longitudinal)


def as_stock(network: RoadNetwork) -> RoadNetwork:
    """A plain RoadNetwork over the same lanes, for side-by-side checks against the stock code path."""
    stock = RoadNetwork()
    stock.graph = network.graph
    return stock
