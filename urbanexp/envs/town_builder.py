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
from highway_env.road.lane import LineType, StraightLane
from highway_env.road.road import RoadNetwork

from urbanexp.envs.junctions import add_junction, junction_half_size, lateral, mouth_polygon
from urbanexp.envs.lane_index import IndexedRoadNetwork

from urbanexp.platform.config import require

# Sides of a junction, as unit vectors pointing from the junction centre outwards.
SIDES = {"E": np.array([1.0, 0.0]), "S": np.array([0.0, 1.0]), "W": np.array([-1.0, 0.0]), "N": np.array([0.0, -1.0])}
OPPOSITE = {"E": "W", "W": "E", "N": "S", "S": "N"}


@dataclass(frozen=True)
class TownSpec:
    """Geometry of a town.

    ``grid``: rows×cols four-way junctions; ``straight``: one straight road; ``t-junction``,
    ``skewed`` (two roads crossing at ``skew_angle``) and ``five-way``: one junction whose arms run
    ``stub_length`` metres out of town; ``mixed``: a T-junction, a skewed crossing and a four-way
    junction in a row, ``block_length`` apart; ``bridge``: a straight road whose two lanes per
    direction drop to one across a ``bridge_length`` span with no shoulder (traffic must merge);
    ``roundabout``: a ring of ``ring_lanes`` lanes around an island of ``ring_radius`` with four arms.
    """

    layout: Literal["grid", "straight", "t-junction", "skewed", "five-way", "mixed", "bridge", "roundabout"] = "grid"
    rows: int = 2
    cols: int = 2
    block_length: float = 150.0  # [m] junction centre to junction centre
    stub_length: float = 80.0  # [m] roads leaving the grid at its border
    straight_length: float = 100.0  # [m] length of the ``straight`` layout
    lanes_per_direction: int = 2
    lane_width: float = 4.0  # [m]
    speed_limit: float = 13.9  # [m/s] (50 km/h)
    junction_speed_limit: float = 9.0  # [m/s] inside junction boxes
    skew_angle: float = 60.0  # [deg] between the two roads of the ``skewed`` layout
    bridge_length: float = 200.0  # [m] of the one-lane span of the ``bridge`` layout
    taper_length: float = 40.0  # [m] over which the dropped lane merges into the other
    ring_radius: float = 20.0  # [m] of the roundabout's central island
    ring_lanes: int = 2  # lanes of the roundabout's ring (1 or 2)
    entry_radius: float = 12.0  # [m] of the arcs joining the arms to the ring

    def validate(self, where: str) -> None:
        require(self.rows >= 1 and self.cols >= 1, where, f"rows and cols must be >= 1, got {self.rows}x{self.cols}")
        require(self.lanes_per_direction in (1, 2, 3), where, f"lanes_per_direction must be 1-3, got {self.lanes_per_direction}")
        require(self.lane_width > 2.5, where, f"lane_width must exceed 2.5 m, got {self.lane_width}")
        half = self.half_road_width + 4.0
        require(self.block_length >= 2 * half + 20, where, f"block_length must be at least {2 * half + 20:.0f} m, got {self.block_length}")
        require(20.0 <= self.skew_angle <= 90.0, where, f"skew_angle must be 20-90 degrees, got {self.skew_angle}")
        require(self.ring_lanes in (1, 2) and self.ring_radius >= 8.0 and self.entry_radius >= 5.0, where,
                "ring_lanes must be 1 or 2, ring_radius at least 8 m and entry_radius at least 5 m")
        require(self.stub_length > 10 and self.straight_length > 20, where, "stub_length must exceed 10 m and straight_length 20 m")
        require(self.speed_limit > 0 and self.junction_speed_limit > 0, where, "speed limits must be positive")

    @property
    def label(self) -> str:
        """Layout and size, e.g. grid-2x2, as in the episode records."""
        return f"grid-{self.rows}x{self.cols}" if self.layout == "grid" else self.layout

    @property
    def half_road_width(self) -> float:
        return self.lanes_per_direction * self.lane_width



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


@lru_cache(maxsize=16)
def build_town(spec: TownSpec) -> Town:
    """Build (and cache: towns are immutable) the town described by ``spec``."""
    from urbanexp.envs.roundabout import build_roundabout

    builders = {"grid": _build_grid, "straight": _build_straight, "mixed": _build_mixed, "bridge": _build_bridge,
                "roundabout": lambda s: build_roundabout(_Builder(s))}
    return builders.get(spec.layout, _build_single_junction)(spec)


class _Builder:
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

    def road(self, a: str, b: str, start: np.ndarray, end: np.ndarray, priority: int,
             extend: tuple[tuple[float, float], ...] | None = None) -> None:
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
            lane = StraightLane(start - before * u + o * n, end + after * u + o * n, width=self.spec.lane_width,
                                line_types=(inner, outer), priority=priority, speed_limit=self.spec.speed_limit)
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
        self.junctions.append((centre, half, mouth_polygon(centre, list(arms.values()), half, self.spec.half_road_width)))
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
        return Town(self.spec, self.net, self.graph, np.asarray(self.curbs, dtype=np.float64), centres, halves,
                    tuple(p for _, _, p in self.junctions), tuple(self.road_edges), tuple(sources))


def _build_grid(spec: TownSpec) -> Town:
    b = _Builder(spec)
    centres = {(i, j): np.array([i * spec.block_length, j * spec.block_length])
               for i in range(spec.cols) for j in range(spec.rows)}
    priorities = {"E": 3, "W": 3, "N": 1, "S": 1}  # east-west roads have the right of way
    halves = {key: b.junction(f"J{key[0]}{key[1]}", c, SIDES, priorities) for key, c in centres.items()}
    sources = []
    for (i, j), c in centres.items():
        for side, vec in SIDES.items():
            neighbour = (i + int(vec[0]), j + int(vec[1]))
            start = c + halves[(i, j)] * vec
            if neighbour in centres:
                end = centres[neighbour] - halves[neighbour] * vec
                b.road(f"J{i}{j}:{side}:out", f"J{neighbour[0]}{neighbour[1]}:{OPPOSITE[side]}:in", start, end,
                       priorities[side])
            else:  # a stub leaving the grid, and the one coming back in
                sources.append(b.stub(f"J{i}{j}", side, start, vec))
    return b.town(sources)


def _arms(spec: TownSpec) -> dict[str, np.ndarray]:
    """Arm directions of the single-junction layouts."""
    if spec.layout == "t-junction":
        angles = {"E": 0.0, "S": 90.0, "W": 180.0}
    elif spec.layout == "skewed":
        angles = {"E": 0.0, "A": spec.skew_angle, "W": 180.0, "B": 180.0 + spec.skew_angle}
    else:  # five-way
        angles = {f"A{k}": 72.0 * k for k in range(5)}
    return {name: np.array([np.cos(np.radians(a)), np.sin(np.radians(a))]) for name, a in angles.items()}


def _build_single_junction(spec: TownSpec) -> Town:
    b = _Builder(spec)
    arms = _arms(spec)
    main = {"t-junction": "EW", "skewed": "EW"}.get(spec.layout, "")  # the through road has the right of way
    priorities = {name: (3 if name in main else 1) if main else 2 for name in arms}
    half = b.junction("J", np.zeros(2), arms, priorities)
    sources = [b.stub("J", name, half * vec, vec) for name, vec in arms.items()]
    return b.town(sources)


def _unit(degrees: float) -> np.ndarray:
    return np.array([np.cos(np.radians(degrees)), np.sin(np.radians(degrees))])


def _build_mixed(spec: TownSpec) -> Town:
    """Three junction geometries on one east-west main road (which has the right of way)."""
    b = _Builder(spec)
    arms = {"J0": {"W": _unit(180), "E": _unit(0), "S": _unit(90)},
            "J1": {"W": _unit(180), "E": _unit(0), "A": _unit(180 + spec.skew_angle), "B": _unit(spec.skew_angle)},
            "J2": dict(SIDES)}
    centres = {name: np.array([k * spec.block_length, 0.0]) for k, name in enumerate(arms)}
    halves = {name: b.junction(name, centres[name], a, {arm: 3 if arm in "EW" else 1 for arm in a})
              for name, a in arms.items()}
    links = {("J0", "E"): ("J1", "W"), ("J1", "E"): ("J2", "W")}
    links.update({v: k for k, v in links.items()})
    sources = []
    for name, a in arms.items():
        for arm, vec in a.items():
            start = centres[name] + halves[name] * vec
            if (name, arm) in links:
                other, other_arm = links[(name, arm)]
                end = centres[other] + halves[other] * arms[other][other_arm]
                b.road(f"{name}:{arm}:out", f"{other}:{other_arm}:in", start, end, 3)
            else:
                sources.append(b.stub(name, arm, start, vec))
    return b.town(sources)


def _build_bridge(spec: TownSpec) -> Town:
    """Each direction: a two-lane approach, a taper where the outer lane merges, the one-lane span, a
    two-lane exit. The span's curb hugs its single lane: there is no shoulder to escape to."""
    b = _Builder(spec)
    w = spec.lane_width
    approach, taper, span = spec.stub_length, spec.taper_length, spec.bridge_length
    total = 2 * approach + 2 * taper + span
    for sign, (src, dst) in ((1.0, ("W", "E")), (-1.0, ("E", "W"))):
        u = np.array([sign, 0.0])
        n = lateral(u)
        origin = np.array([0.0 if sign > 0 else total, 0.0])
        at = lambda s: origin + s * u  # noqa: E731  (a point on the centre line, s metres along this direction)
        nodes = [f"{src}:source", f"{dst}bound:taper", f"{dst}bound:span", f"{dst}bound:exit", f"{dst}:sink"]
        b.road(nodes[0], nodes[1], at(0.0), at(approach), 0)
        # The taper: lane 0 runs on, lane 1 closes in on it and ends where the span begins.
        t0, t1 = at(approach), at(approach + taper)
        lanes = [StraightLane(t0 + 0.5 * w * n, t1 + 0.5 * w * n, width=w, priority=1, speed_limit=spec.speed_limit,
                              line_types=(LineType.CONTINUOUS, LineType.STRIPED)),
                 StraightLane(t0 + 1.5 * w * n, t1 + 0.5 * w * n, width=w, priority=0, speed_limit=spec.speed_limit,
                              line_types=(LineType.STRIPED, LineType.CONTINUOUS))]
        for lane in lanes:
            b.net.add_lane(nodes[1], nodes[2], lane)
        b.curbs.append((*(t0 + 2 * w * n), *(t1 + w * n)))
        b.edge(nodes[1], nodes[2], "road")
        b.road_edges.append((nodes[1], nodes[2]))
        s0, s1 = at(approach + taper), at(approach + taper + span)
        b.net.add_lane(nodes[2], nodes[3], StraightLane(s0 + 0.5 * w * n, s1 + 0.5 * w * n, width=w, priority=1,
                                                       speed_limit=spec.speed_limit,
                                                       line_types=(LineType.CONTINUOUS, LineType.CONTINUOUS)))
        b.curbs.append((*(s0 + w * n), *(s1 + w * n)))
        b.edge(nodes[2], nodes[3], "road")
        b.road_edges.append((nodes[2], nodes[3]))
        b.road(nodes[3], nodes[4], s1, at(total), 0)
    return b.town([("W:source", "Ebound:taper"), ("E:source", "Wbound:taper")])


def _build_straight(spec: TownSpec) -> Town:
    b = _Builder(spec)
    start, end = np.array([0.0, 0.0]), np.array([spec.straight_length, 0.0])
    # The two directions share no node, so traffic never U-turns at the ends.
    b.road("W:source", "E:sink", start, end, 0)
    b.road("E:source", "W:sink", end, start, 0)
    return b.town([("W:source", "E:sink"), ("E:source", "W:sink")])
