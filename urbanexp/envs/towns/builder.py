"""Town layouts as highway-env road networks plus the data sensors and planners need.

A town is built from a ``TownSpec`` into a ``Town``: the highway-env ``RoadNetwork`` (lanes with
priorities and speed limits), a ``networkx`` road graph over the same nodes (the documented planning
API: node attribute ``pos``; edge attributes ``length`` [m], ``kind`` (road, straight, turn_short,
turn_long), ``lanes`` and ``geometry``, the (K, 2) centre line of lane 0 [m]), curb segments for the LiDAR and the
junction centres. Coordinates are highway-env's world frame [m]; a lane's lateral axis is its
heading rotated by +90°, and traffic keeps to that side of the road centre line.
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np
from highway_env.road.lane import LineType, StraightLane
from highway_env.road.road import RoadNetwork

from urbanexp.envs.config import TownSpec
from urbanexp.envs.sim.lane_index import IndexedRoadNetwork
from urbanexp.envs.towns.junctions import add_junction, junction_half_size, lateral, mouth_polygon


@dataclass(frozen=True)
class Town:
    spec: TownSpec
    network: RoadNetwork
    graph: nx.DiGraph
    curbs: np.ndarray  # (M, 4) curb segments x0, y0, x1, y1 [m]
    junctions: np.ndarray  # (J, 2) junction centres [m]
    junction_half_sizes: np.ndarray  # (J,) centre to the mouths of each junction's arms [m]
    junction_areas: tuple[np.ndarray, ...]  # per junction, the polygon through its arms' mouth corners
    road_edges: tuple[tuple[str, str], ...]  # edges between junctions (and stubs): routes start and end on these
    sources: tuple[tuple[str, str], ...]  # road edges entering the town (traffic spawns here)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        xy = self.curbs.reshape(-1, 2)
        return float(xy[:, 0].min()), float(xy[:, 1].min()), float(xy[:, 0].max()), float(xy[:, 1].max())


class TownBuilder:
    """Adds roads, junctions and stubs to a road network and its graph; ``town()`` freezes the result."""

    def __init__(self, spec: TownSpec) -> None:
        self.spec = spec
        self.net = IndexedRoadNetwork()
        self.graph = nx.DiGraph()
        self.curbs: list[tuple[float, float, float, float]] = []
        self.road_edges: list[tuple[str, str]] = []
        self.junctions: list[tuple[np.ndarray, float, np.ndarray]] = []

    def offsets(self) -> list[float]:
        w = self.spec.lane_width
        return [(k + 0.5) * w for k in range(self.spec.lanes_per_direction)]

    def road(
        self,
        a: str,
        b: str,
        start: np.ndarray,
        end: np.ndarray,
        priority: int,
        extend: tuple[tuple[float, float], ...] | None = None,
    ) -> None:
        """A directed road from node a to b along the centre line start→end, lanes on its lateral side.

        ``extend`` lengthens lane k by (before start, after end) metres, for lanes that meet a curved
        junction at different points (the roundabout's entries and exits)."""
        u = (end - start) / np.linalg.norm(end - start)
        n = lateral(u)
        s, c = LineType.STRIPED, LineType.CONTINUOUS
        for k, o in enumerate(self.offsets()):
            inner = c if k == 0 else s
            outer = c if k == self.spec.lanes_per_direction - 1 else s
            before, after = extend[k] if extend else (0.0, 0.0)
            lane = StraightLane(
                start - before * u + o * n,
                end + after * u + o * n,
                width=self.spec.lane_width,
                line_types=(inner, outer),
                priority=priority,
                speed_limit=self.spec.speed_limit,
            )
            self.net.add_lane(a, b, lane)
        curb = self.spec.half_road_width
        self.curbs.append((*(start + curb * n), *(end + curb * n)))
        self.edge(a, b, "road")
        self.road_edges.append((a, b))

    def edge(self, a: str, b: str, kind: str) -> None:
        lanes = self.net.graph[a][b]
        longs = np.linspace(0.0, lanes[0].length, max(int(lanes[0].length / 2.0), 1) + 1)
        geometry = np.array([lanes[0].position(x, 0.0) for x in longs])  # lane 0's centre line
        self.graph.add_edge(a, b, length=float(lanes[0].length), kind=kind, lanes=len(lanes), geometry=geometry)
        for node, point in ((a, lanes[0].position(0, 0)), (b, lanes[0].position(lanes[0].length, 0))):
            self.graph.nodes[node].setdefault("pos", (float(point[0]), float(point[1])))

    def junction(self, name: str, centre: np.ndarray, arms: dict[str, np.ndarray], priorities: dict[str, int]) -> float:
        """A junction at ``centre``; returns the distance from its centre to its arms' mouths [m]."""
        half = junction_half_size(list(arms.values()), self.spec.half_road_width, self.offsets())
        add_junction(self, name, centre, arms, priorities, half)
        self.junctions.append(
            (centre, half, mouth_polygon(centre, list(arms.values()), half, self.spec.half_road_width))
        )
        return half

    def stub(self, junction: str, arm: str, mouth: np.ndarray, direction: np.ndarray) -> tuple[str, str]:
        """A two-way road from a junction's arm out of town; returns its incoming (source) edge."""
        far = mouth + self.spec.stub_length * direction
        self.road(f"{junction}:{arm}:out", f"{junction}:{arm}:sink", mouth, far, 0)
        self.road(f"{junction}:{arm}:source", f"{junction}:{arm}:in", far, mouth, 0)
        return (f"{junction}:{arm}:source", f"{junction}:{arm}:in")

    def town(self, sources: list[tuple[str, str]]) -> Town:
        centres = np.array([c for c, _, _ in self.junctions], dtype=np.float64).reshape(-1, 2)
        halves = np.array([h for _, h, _ in self.junctions], dtype=np.float64)
        return Town(
            self.spec,
            self.net,
            self.graph,
            np.asarray(self.curbs, dtype=np.float64),
            centres,
            halves,
            tuple(p for _, _, p in self.junctions),
            tuple(self.road_edges),
            tuple(sources),
        )


def lane_kilometres(town: Town) -> float:
    """Total lane length of the town's roads (junction boxes excluded) [km]: what densities are per."""
    return sum(town.graph.edges[e]["length"] * town.graph.edges[e]["lanes"] for e in town.road_edges) / 1000.0
