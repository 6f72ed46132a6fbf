"""Yield violations, judged from the simulator: the rule is platform/right_of_way.py's, applied to lanes and routes.

A town's regulated lanes are its junction connectors and roundabout entries and exits (graph edges of
REGULATED_KINDS). Two lanes conflict where their centre lines cross or join (come within CONFLICT_DISTANCE), unless
they leave from the same node (one approach: that is car following, not the right of way). When the ego enters a
regulated lane, its lane is the one its route takes from that node, and every other vehicle on, or on the lane just
before, a conflicting lane of higher priority arrives at the conflict point after its remaining distance at its
current speed.

highway-env's closest-lane lookup cannot tell apart connectors that are centimetres apart: near a connector's start,
those of one mouth; near its end, those of every mouth that joins the same exit. So one crossing is every step the
ego spends on regulated lanes in a row, whatever lane the lookup gives inside it, and a lookup that flickers back
into the junction just left is not a new entry; other vehicles are placed on the lane they follow (their target
lane), not the one the lookup gives.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from urbanexp.platform.right_of_way import JUNCTION_LANE_KINDS, arrival_time, must_give_way

REGULATED_KINDS = JUNCTION_LANE_KINDS  # connectors of junction boxes, roundabout entries and exits
PRIORITY_KINDS = (*REGULATED_KINDS, "ring")  # the lanes a regulated lane may have to give way to
CONFLICT_DISTANCE = 1.0  # [m] centre lines this close cross or join
SAMPLE_STEP = 0.5  # [m] between the centre-line points compared


@dataclass(frozen=True)
class Conflict:
    edge: tuple[str, str]  # the other lane's graph edge
    priority: int
    at: float  # [m] along the other lane to the point nearest the ego's lane


def _centre_lines(network, edge: tuple[str, str]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per lane of ``edge``: (points (P, 2), longitudinal positions (P,)) every SAMPLE_STEP."""
    out = []
    for lane in network.graph[edge[0]][edge[1]]:
        s = np.linspace(0.0, lane.length, max(int(lane.length / SAMPLE_STEP), 1) + 1)
        out.append((np.array([lane.position(x, 0.0) for x in s]), s))
    return out


_MAPS: dict = {}  # town spec -> its conflict map, for the towns this process built
MAX_MAPS = 64


def conflict_map(town) -> dict[tuple[str, str], tuple[int, tuple[Conflict, ...]]]:
    """Regulated edge -> (its priority, the lanes of strictly higher priority that conflict with it); once per town
    layout (``town.spec``: the training sampler builds a town per episode, 3-5 times faster than this map)."""
    found = _MAPS.get(town.spec)
    if found is None:
        if len(_MAPS) >= MAX_MAPS:
            _MAPS.clear()
        found = _MAPS[town.spec] = _conflict_map(town)
    return found


def _conflict_map(town) -> dict[tuple[str, str], tuple[int, tuple[Conflict, ...]]]:
    network = town.network
    kinds = dict(town.graph.edges.items())
    edges = [e for e, data in kinds.items() if data["kind"] in PRIORITY_KINDS]
    lines = {e: _centre_lines(network, e) for e in edges}
    priority = {e: int(network.graph[e[0]][e[1]][0].priority) for e in edges}
    boxes = {e: (np.min([p.min(0) for p, _ in ls], 0), np.max([p.max(0) for p, _ in ls], 0)) for e, ls in lines.items()}
    out = {}
    for own in (e for e in edges if kinds[e]["kind"] in REGULATED_KINDS):
        lo, hi = boxes[own]
        conflicts = []
        for other in edges:
            if other[0] == own[0] or priority[other] <= priority[own]:
                continue
            if np.any(boxes[other][0] > hi + CONFLICT_DISTANCE) or np.any(boxes[other][1] < lo - CONFLICT_DISTANCE):
                continue  # another junction
            best = np.inf, 0.0
            for p, _ in lines[own]:
                for q, s in lines[other]:
                    d = np.linalg.norm(q[:, None, :] - p[None, :, :], axis=2).min(axis=1)  # (Q,) to the ego's lane
                    k = int(np.argmin(d))
                    if d[k] < best[0]:
                        best = float(d[k]), float(s[k])
            if best[0] <= CONFLICT_DISTANCE:
                conflicts.append(Conflict(other, priority[other], best[1]))
        out[own] = (priority[own], tuple(conflicts))
    return out


def _next_edge(vehicle, node: str) -> tuple[str, str] | None:
    """The edge a background vehicle's route takes from ``node`` (None without a route through it)."""
    for step in getattr(vehicle, "route", None) or ():
        if step[0] == node:
            return step[0], step[1]
    return None


def followed_lane(vehicle):
    """(lane index, lane) of the lane a vehicle follows: a background vehicle's target lane (its route sets it as it
    passes each lane's end), else the lane the closest-lane lookup gives (None, None off the road)."""
    target = getattr(vehicle, "target_lane_index", None)
    if target is not None and vehicle.road is not None:
        return target, vehicle.road.network.get_lane(target)
    return vehicle.lane_index, vehicle.lane


def arrivals(conflicts: tuple[Conflict, ...], vehicles, ego) -> list[tuple[int, float]]:
    """(priority, arrival time [s] at the conflict point) of each other vehicle on or just before a conflicting
    lane."""
    by_edge = {c.edge: c for c in conflicts}
    out = []
    for v in vehicles:
        if v is ego:
            continue
        index, lane = followed_lane(v)
        if not index:
            continue
        here = index[:2]
        conflict = by_edge.get(here)
        before = 0.0  # [m] of the vehicle's own lane left before the conflicting one
        if conflict is None:
            conflict = by_edge.get(_next_edge(v, here[1]))
            if conflict is None:
                continue
            before = lane.length
        remaining = before - float(lane.local_coordinates(v.position)[0]) + conflict.at
        out.append((conflict.priority, arrival_time(remaining, float(v.speed))))
    return out


@dataclass(frozen=True)
class JunctionStep:
    """What one policy step did at junctions."""

    entered: bool = False  # the ego entered a regulated lane
    violation: bool = False  # ... without giving way
    in_violated: bool = False  # the ego is in a regulated lane it entered without giving way


@dataclass
class JunctionEntries:
    """Follows the ego from lane to lane: on each entry into a junction (a run of steps on regulated lanes), whether
    it gave way."""

    conflicts: dict = field(default_factory=dict)  # conflict_map of the town
    _inside: bool = False  # the ego is on a regulated lane
    _violated: bool = False  # whether it entered the junction it is in (or last left) without giving way
    _exits: set = field(default_factory=set)  # end nodes of the regulated lanes of the junctions crossed

    def step(self, ego, vehicles, route_nodes: list[str]) -> JunctionStep:
        edge = tuple(ego.lane_index[:2]) if ego.lane_index else None
        if edge not in self.conflicts:
            self._inside = False
            return JunctionStep()
        if self._inside or edge[1] in self._exits:  # the same crossing; or the lookup back in the junction just left
            self._inside = True
            return JunctionStep(in_violated=self._violated)
        self._inside = True
        if edge[0] in route_nodes[:-1]:  # the connector the route takes from this mouth
            planned = (edge[0], route_nodes[route_nodes.index(edge[0]) + 1])
            edge = planned if planned in self.conflicts else edge
        self._exits.add(edge[1])
        own_priority, conflicts = self.conflicts[edge]
        self._violated = must_give_way(own_priority, arrivals(conflicts, vehicles, ego))
        return JunctionStep(True, self._violated, self._violated)


JUNCTION_HORIZON = 100.0  # [m] junction_distance of a route with no junction lane ahead (and its cap)
CONFLICT_TIME_CAP = 10.0  # [s] conflict_time with no vehicle of higher priority arriving (and its cap)


@dataclass(frozen=True)
class JunctionAhead:
    """The next junction lane on the ego's route, as the telemetry reports it (platform/observations.py)."""

    distance: float = JUNCTION_HORIZON  # [m] along the route to its entry; 0 while in it
    give_way: bool = False  # the lane has conflicting lanes of higher priority
    conflict_time: float = CONFLICT_TIME_CAP  # [s] the earliest arrival of a higher-priority vehicle at its conflicts


@dataclass(frozen=True)
class RouteLanes:
    """Where along a route each of its edges begins, and its lanes' priority (for the graph's waypoint nodes)."""

    starts: np.ndarray  # (E,) [m] along the route
    ends: np.ndarray  # (E,)
    edges: tuple[tuple[str, str], ...]
    priorities: np.ndarray  # (E,) lane priority of each edge

    def priority_at(self, s: np.ndarray) -> np.ndarray:
        return self.priorities[np.clip(np.searchsorted(self.starts, s, side="right") - 1, 0, len(self.edges) - 1)]


def route_lanes(town, route) -> RouteLanes:
    """Each route edge's start and end [m] along ``route``: its first point in the route's polyline, which samples
    each edge's lane with ceil(length) points (towns/route.py ``_polyline``, whose lane choice this follows)."""
    edges = tuple(route.edges)
    index, first, lane_id = 0, [], route.lane_id
    for a, b in edges:
        lane_id = min(lane_id, town.graph.edges[a, b]["lanes"] - 1)
        first.append(index)
        index += max(int(np.ceil(town.network.get_lane((a, b, lane_id)).length)), 1)
    starts = route.s[np.array(first)]
    ends = np.append(starts[1:], route.s[-1])
    priorities = np.array([int(town.network.graph[a][b][0].priority) for a, b in edges])
    return RouteLanes(starts, ends, edges, priorities)


def junction_ahead(lanes: RouteLanes, progress: float, conflicts: dict, vehicles, ego) -> JunctionAhead:
    """The JunctionAhead of an ego at ``progress`` [m] along the route whose RouteLanes are ``lanes``."""
    for start, end, edge in zip(lanes.starts, lanes.ends, lanes.edges, strict=True):
        if end <= progress or edge not in conflicts:
            continue
        distance = max(start - progress, 0.0)
        if distance >= JUNCTION_HORIZON:
            break
        own_priority, lane_conflicts = conflicts[edge]
        times = [t for p, t in arrivals(lane_conflicts, vehicles, ego) if p > own_priority]
        return JunctionAhead(distance, bool(lane_conflicts), min([CONFLICT_TIME_CAP, *times]))
    return JunctionAhead()
