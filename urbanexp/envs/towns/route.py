"""Routes: sampled over the road graph, followed as a polyline that measures progress."""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np

from urbanexp.envs.towns.builder import Town

TURN_KINDS = ("turn_short", "turn_long")


@dataclass
class Route:
    """A route along lane ``lane_id`` of consecutive graph edges, sampled every metre."""

    nodes: list[str]
    lane_id: int
    points: np.ndarray  # (P, 2) world positions [m]
    s: np.ndarray  # (P,) arc length at each point [m]
    start_s: float  # where the ego starts along the route [m]
    goal_s: float  # where the destination lies [m]

    @property
    def edges(self) -> list[tuple[str, str]]:
        return list(zip(self.nodes[:-1], self.nodes[1:], strict=False))

    @property
    def goal(self) -> np.ndarray:
        return self.position_at(self.goal_s)

    def position_at(self, s: np.ndarray | float) -> np.ndarray:
        s = np.clip(s, 0.0, self.s[-1])
        return np.stack([np.interp(s, self.s, self.points[:, 0]), np.interp(s, self.s, self.points[:, 1])], axis=-1)

    def remaining(self, s: float) -> float:
        """Distance [m] along the route from arc length ``s`` to the goal."""
        return max(self.goal_s - s, 0.0)

    def project(self, position: np.ndarray, hint_s: float, window: float = 30.0) -> tuple[float, float]:
        """Arc length of the route point nearest to ``position`` within ±window of ``hint_s``, and the distance [m]."""
        lo, hi = np.searchsorted(self.s, [hint_s - window, hint_s + window])
        seg = self.points[lo : hi + 1]
        d2 = np.sum((seg - position) ** 2, axis=1)
        i = int(np.argmin(d2))
        return float(self.s[lo + i]), float(np.sqrt(d2[i]))


def sample_route(
    town: Town, rng: np.random.Generator, min_segments: int, min_turns: int, lanes: int, tries: int = 200
) -> Route:
    """A random start road edge to a random destination road edge, by shortest path over the road graph."""
    edges = list(town.road_edges)

    def route_nodes(a, b) -> list | None:
        """The nodes of the shortest route from road edge ``a`` to ``b``, if it meets the minimums."""
        if a == b:
            if min_segments > 1:
                return None
            nodes = list(a)
        else:
            try:
                tail = nx.shortest_path(town.graph, a[1], b[0], weight="length")
            except nx.NetworkXNoPath:
                return None
            nodes = [a[0], *tail, b[1]]
        kinds = [town.graph.edges[e]["kind"] for e in zip(nodes[:-1], nodes[1:], strict=False)]
        segments = sum(k == "road" for k in kinds)
        turns = sum(k in TURN_KINDS for k in kinds)
        ok = segments >= min_segments and turns >= min_turns and len(set(nodes)) == len(nodes)
        return nodes if ok else None

    best = None
    for _ in range(tries):
        best = route_nodes(edges[rng.integers(len(edges))], edges[rng.integers(len(edges))])
        if best is not None:
            break
    if best is None:  # a town with few such routes can miss them all in ``tries`` draws: every pair in random order
        pairs = [(a, b) for a in edges for b in edges]
        best = next((n for i in rng.permutation(len(pairs)) if (n := route_nodes(*pairs[i])) is not None), None)
    if best is None:
        raise ValueError(f"no route with {min_segments} segments and {min_turns} turns in this town")
    lane_id = int(rng.integers(lanes))
    points, s = _polyline(town, best, lane_id)
    first = town.graph.edges[best[0], best[1]]["length"]
    last = town.graph.edges[best[-2], best[-1]]["length"]
    start_s = float(rng.uniform(0.05, 0.25) * first)
    goal_s = float(s[-1] - rng.uniform(0.1, 0.3) * last)
    return Route(best, lane_id, points, s, start_s, goal_s)


def reroute(town: Town, route: Route, edge: tuple[str, str], position: np.ndarray) -> Route | None:
    """A new shortest route from ``edge`` (where the ego now is) to the same goal, or None if none exists.

    This is the navigation system recalculating after the ego left its route: equally short
    alternatives (a grid has many) and detours are allowed; only a dead end fails.
    """
    destination = (route.nodes[-2], route.nodes[-1])
    if edge not in town.graph.edges:
        return None
    if edge == destination:
        nodes = list(edge)
    else:
        try:
            nodes = [edge[0], *nx.shortest_path(town.graph, edge[1], destination[0], weight="length"), destination[1]]
        except nx.NetworkXNoPath:
            return None
    points, s = _polyline(town, nodes, route.lane_id)
    goal_from_end = route.s[-1] - route.goal_s
    new = Route(nodes, route.lane_id, points, s, 0.0, float(s[-1] - goal_from_end))
    new.start_s, _ = new.project(position, 0.0, window=town.graph.edges[edge]["length"] + 1.0)
    return new


def _polyline(town: Town, nodes: list[str], lane_id: int) -> tuple[np.ndarray, np.ndarray]:
    chunks = []
    for a, b in zip(nodes[:-1], nodes[1:], strict=False):
        lane_id = min(lane_id, town.graph.edges[a, b]["lanes"] - 1)  # a dropped lane merges into the next one
        lane = town.network.get_lane((a, b, lane_id))
        n = max(int(np.ceil(lane.length)), 1)
        longs = np.linspace(0.0, lane.length, n + 1)[:-1]
        chunks.append(np.array([lane.position(x, 0.0) for x in longs]))
    last = town.network.get_lane(
        (nodes[-2], nodes[-1], min(lane_id, town.graph.edges[nodes[-2], nodes[-1]]["lanes"] - 1))
    )
    chunks.append(last.position(last.length, 0.0)[None, :])
    points = np.concatenate(chunks)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    return points, s


class GoalDistance:
    """Road distance [m] from any pose to a route's goal, independent of which plan is current.

    The distance runs along the lane the pose is on (highway-env's heading-aware closest lane), to that
    lane's end, then along the shortest road-graph path (edge ``length``, lane 0) to the goal's road edge,
    then along it to the goal. It is a potential of the state alone: re-planning does not change it, and
    turning around puts the pose on a lane heading away from the goal, so a U-turn never shortens it.
    """

    def __init__(self, town: Town, route: Route) -> None:
        self.town = town
        self.goal_edge = (route.nodes[-2], route.nodes[-1])
        lane = town.network.get_lane((*self.goal_edge, 0))
        self.goal_offset = float(lane.length - (route.s[-1] - route.goal_s))  # [m] along the goal edge
        to_goal_edge = nx.single_source_dijkstra_path_length(
            town.graph.reverse(copy=False), self.goal_edge[0], weight="length"
        )
        self.from_node = {n: d + self.goal_offset for n, d in to_goal_edge.items()}  # node -> distance to the goal [m]
        self.unreachable = 2.0 * sum(town.graph.edges[e]["length"] for e in town.graph.edges)  # [m] beyond any path

    def __call__(self, position: np.ndarray, heading: float) -> tuple[float, tuple[str, str, int]]:
        """(distance to the goal [m], the lane index it was measured from)."""
        lane_index = self.town.network.get_closest_lane_index(position, heading)
        lane = self.town.network.get_lane(lane_index)
        s = float(np.clip(lane.local_coordinates(position)[0], 0.0, lane.length))
        if lane_index[:2] == self.goal_edge and s <= self.goal_offset:
            return self.goal_offset - s, lane_index
        return lane.length - s + self.from_node.get(lane_index[1], self.unreachable), lane_index


def road_successors(town: Town) -> dict[str, frozenset[str]]:
    """For each node where a road edge ends: the start nodes of the road edges a car may legally enter next,
    through junction connectors (every non-road edge) only. Entering any other road edge is a U-turn or a
    wrong-way entry."""
    connectors = nx.DiGraph([e for e in town.graph.edges if town.graph.edges[e]["kind"] != "road"])
    ends = {b for _, b in town.road_edges}
    starts = {a for a, _ in town.road_edges}
    out = {}
    for end in ends:
        reachable = nx.descendants(connectors, end) | {end} if end in connectors else {end}
        out[end] = frozenset(reachable & starts)
    return out
