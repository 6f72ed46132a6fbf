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
from functools import lru_cache
from typing import Literal

import networkx as nx
import numpy as np
from highway_env.road.lane import CircularLane, LineType, StraightLane
from highway_env.road.road import RoadNetwork

from urbanexp.envs.lane_index import IndexedRoadNetwork

from urbanexp.platform.config import require

# Sides of a junction, as unit vectors pointing from the junction centre outwards.
SIDES = {"E": np.array([1.0, 0.0]), "S": np.array([0.0, 1.0]), "W": np.array([-1.0, 0.0]), "N": np.array([0.0, -1.0])}
OPPOSITE = {"E": "W", "W": "E", "N": "S", "S": "N"}


@dataclass(frozen=True)
class TownSpec:
    """Geometry of a town. ``grid``: rows×cols four-way junctions; ``straight``: one straight road."""

    layout: Literal["grid", "straight"] = "grid"
    rows: int = 2
    cols: int = 2
    block_length: float = 150.0  # [m] junction centre to junction centre
    stub_length: float = 80.0  # [m] roads leaving the grid at its border
    straight_length: float = 100.0  # [m] length of the ``straight`` layout
    lanes_per_direction: int = 2
    lane_width: float = 4.0  # [m]
    speed_limit: float = 13.9  # [m/s] (50 km/h)
    junction_speed_limit: float = 9.0  # [m/s] inside junction boxes

    def validate(self, where: str) -> None:
        require(self.rows >= 1 and self.cols >= 1, where, f"rows and cols must be >= 1, got {self.rows}x{self.cols}")
        require(self.lanes_per_direction in (1, 2, 3), where, f"lanes_per_direction must be 1-3, got {self.lanes_per_direction}")
        require(self.lane_width > 2.5, where, f"lane_width must exceed 2.5 m, got {self.lane_width}")
        half = self.junction_half_size
        require(self.block_length >= 2 * half + 20, where, f"block_length must be at least {2 * half + 20:.0f} m, got {self.block_length}")
        require(self.stub_length > 10 and self.straight_length > 20, where, "stub_length must exceed 10 m and straight_length 20 m")
        require(self.speed_limit > 0 and self.junction_speed_limit > 0, where, "speed limits must be positive")

    @property
    def half_road_width(self) -> float:
        return self.lanes_per_direction * self.lane_width

    @property
    def junction_half_size(self) -> float:
        """Distance from a junction centre to where its approach lanes end [m]."""
        return self.half_road_width + 4.0


@dataclass(frozen=True)
class Town:
    spec: TownSpec
    network: RoadNetwork
    graph: nx.DiGraph
    curbs: np.ndarray  # (M, 4) curb segments x0, y0, x1, y1 [m]
    junctions: np.ndarray  # (J, 2) junction centres [m]
    road_edges: tuple[tuple[str, str], ...]  # edges between junctions (and stubs): routes start and end on these
    sources: tuple[tuple[str, str], ...]  # road edges entering the town (traffic spawns here)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        xy = self.curbs.reshape(-1, 2)
        return float(xy[:, 0].min()), float(xy[:, 1].min()), float(xy[:, 0].max()), float(xy[:, 1].max())


@lru_cache(maxsize=16)
def build_town(spec: TownSpec) -> Town:
    """Build (and cache: towns are immutable) the town described by ``spec``."""
    return _build_straight(spec) if spec.layout == "straight" else _build_grid(spec)


def _lateral(u: np.ndarray) -> np.ndarray:
    return np.array([-u[1], u[0]])


class _Builder:
    def __init__(self, spec: TownSpec) -> None:
        self.spec = spec
        self.net = IndexedRoadNetwork()
        self.graph = nx.DiGraph()
        self.curbs: list[tuple[float, float, float, float]] = []
        self.road_edges: list[tuple[str, str]] = []

    def offsets(self) -> list[float]:
        w = self.spec.lane_width
        return [(k + 0.5) * w for k in range(self.spec.lanes_per_direction)]

    def road(self, a: str, b: str, start: np.ndarray, end: np.ndarray, priority: int) -> None:
        """A directed road from node a to b along the centre line start→end, lanes on its lateral side."""
        u = (end - start) / np.linalg.norm(end - start)
        n = _lateral(u)
        s, c = LineType.STRIPED, LineType.CONTINUOUS
        for k, o in enumerate(self.offsets()):
            inner = c if k == 0 else s
            outer = c if k == self.spec.lanes_per_direction - 1 else s
            lane = StraightLane(start + o * n, end + o * n, width=self.spec.lane_width, line_types=(inner, outer),
                                priority=priority, speed_limit=self.spec.speed_limit)
            self.net.add_lane(a, b, lane)
        curb = self.spec.half_road_width
        self.curbs.append((*(start + curb * n), *(end + curb * n)))
        self._edge(a, b, "road")
        self.road_edges.append((a, b))

    def _edge(self, a: str, b: str, kind: str) -> None:
        lanes = self.net.graph[a][b]
        longs = np.linspace(0.0, lanes[0].length, max(int(lanes[0].length / 2.0), 1) + 1)
        geometry = np.array([lanes[0].position(x, 0.0) for x in longs])  # lane 0's centre line
        self.graph.add_edge(a, b, length=float(lanes[0].length), kind=kind, lanes=len(lanes), geometry=geometry)
        for node, point in ((a, lanes[0].position(0, 0)), (b, lanes[0].position(lanes[0].length, 0))):
            self.graph.nodes[node].setdefault("pos", (float(point[0]), float(point[1])))

    def junction(self, name: str, centre: np.ndarray, horizontal_priority: bool) -> None:
        """Connector lanes from every approach side to every other side, and the curb corners."""
        d = self.spec.junction_half_size
        none = (LineType.NONE, LineType.NONE)
        for side_in, out_vec in SIDES.items():
            u = -out_vec  # heading of traffic entering from this side
            n = _lateral(u)
            base = 3 if (side_in in "EW") == horizontal_priority else 1
            for side_out, v in SIDES.items():
                if side_out == side_in:
                    continue
                a, b = f"{name}:{side_in}:in", f"{name}:{side_out}:out"
                for o in self.offsets():
                    p = centre - d * u + o * n
                    if np.allclose(v, -out_vec):  # straight on
                        lane = StraightLane(p, centre + d * v + o * _lateral(v), width=self.spec.lane_width,
                                            line_types=none, priority=base, speed_limit=self.spec.junction_speed_limit)
                        kind = "straight"
                    else:
                        short = np.allclose(v, n)  # turning towards the lane side: no crossing traffic
                        arc_centre = centre - d * u + d * v
                        radius = d - o if short else d + o
                        start_phase = float(np.arctan2(*(p - arc_centre)[::-1]))
                        end_phase = start_phase + (np.pi / 2 if short else -np.pi / 2)
                        lane = CircularLane(arc_centre, radius, start_phase, end_phase, clockwise=short,
                                            width=self.spec.lane_width, line_types=none,
                                            priority=base if short else base - 1,
                                            speed_limit=self.spec.junction_speed_limit)
                        kind = "turn_short" if short else "turn_long"
                    self.net.add_lane(a, b, lane)
                self._edge(a, b, kind)
            # Curb corner between this side and the next side clockwise on the lane side, as a 4-chord arc.
            w = self.spec.half_road_width
            corner = centre - d * u + d * n
            phases = np.linspace(0, np.pi / 2, 5) + np.arctan2(*(-n)[::-1])
            pts = corner + (d - w) * np.stack([np.cos(phases), np.sin(phases)], axis=1)
            for p0, p1 in zip(pts[:-1], pts[1:]):
                self.curbs.append((*p0, *p1))

    def town(self, junctions: list[np.ndarray], sources: list[tuple[str, str]]) -> Town:
        return Town(self.spec, self.net, self.graph, np.asarray(self.curbs, dtype=np.float64),
                    np.asarray(junctions, dtype=np.float64).reshape(-1, 2), tuple(self.road_edges), tuple(sources))


def _build_grid(spec: TownSpec) -> Town:
    b = _Builder(spec)
    d = spec.junction_half_size
    centres = {}
    for i in range(spec.cols):
        for j in range(spec.rows):
            centres[(i, j)] = np.array([i * spec.block_length, j * spec.block_length])
            b.junction(f"J{i}{j}", centres[(i, j)], horizontal_priority=True)
    sources = []
    for (i, j), c in centres.items():
        for side, vec in SIDES.items():
            ni, nj = i + int(vec[0]), j + int(vec[1])
            start, name = c + d * vec, f"J{i}{j}:{side}:out"
            if (ni, nj) in centres:
                priority = 3 if side in "EW" else 1
                b.road(name, f"J{ni}{nj}:{OPPOSITE[side]}:in", start, centres[(ni, nj)] - d * vec, priority)
            else:  # a stub leaving the grid, and the one coming back in
                far = c + (d + spec.stub_length) * vec
                b.road(name, f"J{i}{j}:{side}:sink", start, far, 0)
                b.road(f"J{i}{j}:{side}:source", f"J{i}{j}:{side}:in", far, start, 0)
                sources.append((f"J{i}{j}:{side}:source", f"J{i}{j}:{side}:in"))
    return b.town(list(centres.values()), sources)


def _build_straight(spec: TownSpec) -> Town:
    b = _Builder(spec)
    start, end = np.array([0.0, 0.0]), np.array([spec.straight_length, 0.0])
    # The two directions share no node, so traffic never U-turns at the ends.
    b.road("W:source", "E:sink", start, end, 0)
    b.road("E:source", "W:sink", end, start, 0)
    return b.town([], [("W:source", "E:sink"), ("E:source", "W:sink")])

