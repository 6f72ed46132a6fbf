"""Closest-lane lookup that returns exactly what highway-env's full scan returns, in a fraction of the time.

Stock ``RoadNetwork.get_closest_lane_index`` evaluates every lane of the network for every vehicle at
every simulation step. Here each lane gets an axis-aligned box around its centre line; the Euclidean
distance from a point to that box is a lower bound of the lane's (L1) ``distance`` and
``distance_with_heading`` (the L1 sum |lateral| + overshoot is at least the Euclidean distance to the
centre line, and the heading term is non-negative). Lanes are evaluated in order of that bound until
the bound exceeds the best distance found; every lane skipped is strictly farther than the best one,
so the stock answer, ties broken by network order, is unchanged.

Many lookups at once: lane_table.py ``LaneTable.closest`` (the vector core's kinematic step reads its rows;
``closest_lane_indices`` gives the indexes).
"""

from __future__ import annotations

import numpy as np
from highway_env.road.lane import CircularLane, StraightLane
from highway_env.road.road import LaneIndex, RoadNetwork

from urbanexp.envs.sim.lane_table import LaneTable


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
        self._table = LaneTable(self._indexes, lanes, self._boxes)

    @property
    def table(self) -> LaneTable:
        """The network's lanes as arrays (built on first use, again after a lane is added)."""
        if self._indexes is None:
            self._build_index()
        return self._table

    def closest_lane_indices(self, positions: np.ndarray, headings: np.ndarray) -> list[LaneIndex]:
        """``get_closest_lane_index`` of many (position, heading) pairs at once: the same lanes (``LaneTable``)."""
        indexes = self.table.indexes
        return [indexes[k] for k in self.table.closest(positions, headings)]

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
        """Stock behaviour, except past a lane drop (``route_lane_index``)."""
        lane_index = self.route_lane_index(route[0], current_lane_index)
        while len(route) > 1 and longitudinal > self.get_lane(lane_index).length:
            longitudinal -= self.get_lane(lane_index).length
            route = route[1:]
            lane_index = self.route_lane_index(route[0], current_lane_index)
        lane = self.get_lane(lane_index)
        return lane.position(longitudinal, lateral), lane.heading_at(longitudinal)

    def route_lane_index(self, step: LaneIndex, current_lane_index: LaneIndex) -> LaneIndex:
        """The lane of a route step. For steps without a lane id, stock keeps the current lane id after checking
        it against the *current* road's lane count, so a vehicle in a dropped lane raises IndexError on the
        narrower road ahead; here the id is capped by that road's."""
        if step[2] is not None:
            return step
        return (step[0], step[1], min(current_lane_index[2], len(self.graph[step[0]][step[1]]) - 1))


def as_stock(network: RoadNetwork) -> RoadNetwork:
    """A plain RoadNetwork over the same lanes, for side-by-side checks against the stock code path."""
    stock = RoadNetwork()
    stock.graph = network.graph
    return stock
