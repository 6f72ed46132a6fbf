"""``astar``: A* over the town's road graph, then a rule-based tracking controller.

It uses only what every agent gets: the observations (telemetry pose and speed, graph nodes for
other vehicles) and the reset info of the documented scenario API (``road_graph``, ``goal``,
``action_scale``). Steering is pure pursuit along the planned node polyline; speed follows IDM,
keeping a gap to the vehicle ahead and yielding to vehicles inside the next junction.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from urbanexp.agents.base import ActResult, Agent
from urbanexp.agents.registry import register_agent

JUNCTION_KINDS = ("straight", "turn_short", "turn_long")
CURVE_KINDS = ("turn_short", "turn_long", "ring")  # slow down through these


@dataclass(frozen=True)
class AStarConfig:
    cruise_speed: float = 11.0  # [m/s], capped by the lane speed limit
    turn_speed: float = 6.5  # [m/s] through turns
    max_acceleration: float = 2.0  # IDM a [m/s²]
    comfortable_deceleration: float = 3.0  # IDM b [m/s²]
    time_headway: float = 1.5  # IDM T [s]
    min_gap: float = 6.0  # IDM s0 [m], bumper to bumper
    wheelbase: float = 5.0  # [m] of the ego's bicycle model
    lookahead_min: float = 6.0  # [m]
    lookahead_time: float = 0.8  # [s]
    yield_radius: float = 14.0  # [m] around a junction's centre where other vehicles make us wait
    yield_distance: float = 18.0  # [m] before a junction where we decide to wait
    max_wait: float = 8.0  # [s] after which we go anyway, to break deadlocks


@dataclass
class _Plan:
    path: np.ndarray  # (P, 2) polyline [m]
    s: np.ndarray  # (P,) arc length [m]
    junctions: list[tuple[float, np.ndarray]] = field(default_factory=list)  # (s at entry, centre [m])
    turn_s: list[tuple[float, float]] = field(default_factory=list)  # (s in, s out) of turns
    waited: float = 0.0


def astar_path(graph: nx.DiGraph, start: str, goal: str) -> list[str]:
    """A* over node positions with the straight-line distance as (admissible) heuristic."""
    pos = nx.get_node_attributes(graph, "pos")
    h = lambda a, b: float(np.hypot(pos[a][0] - pos[b][0], pos[a][1] - pos[b][1]))  # noqa: E731
    return nx.astar_path(graph, start, goal, heuristic=h, weight="length")


@register_agent("astar")
class AStarAgent(Agent):
    config_class = AStarConfig

    def __init__(self, observation_space, action_space, config: AStarConfig, seed: int = 0) -> None:
        super().__init__(observation_space, action_space, config, seed)
        self._info: dict[int, dict] = {}
        self._plans: dict[int, _Plan] = {}

    def on_episode_start(self, slot: int, info: dict) -> None:
        self._info[slot] = info
        self._plans.pop(slot, None)

    def act(self, observations: dict, deterministic: bool = True) -> ActResult:
        tel = observations["telemetry"]
        nodes, mask = observations["graph"]["nodes"], observations["graph"]["mask"]
        actions = np.zeros((len(tel), 2), dtype=np.float32)
        for slot in range(len(tel)):
            if slot not in self._info:  # no reset info: brake and keep straight
                actions[slot] = (-1.0, 0.0)
                continue
            actions[slot] = self._control(slot, tel[slot], nodes[slot][mask[slot] > 0])
        return ActResult(actions)

    def _control(self, slot: int, tel: np.ndarray, nodes: np.ndarray) -> np.ndarray:
        cfg, info = self.config, self._info[slot]
        speed, heading, position, limit = float(tel[0]), float(tel[2]), tel[5:7].astype(np.float64), float(tel[10])
        plan = self._plans.get(slot) or self._plan(slot, position, heading)
        d2 = np.sum((plan.path - position) ** 2, axis=1)
        here = float(plan.s[int(np.argmin(d2))])
        lookahead = max(cfg.lookahead_min, cfg.lookahead_time * speed)
        target = np.array([np.interp(here + lookahead, plan.s, plan.path[:, i]) for i in range(2)])
        c, s = np.cos(heading), np.sin(heading)
        dx, dy = target - position
        local_y = -s * dx + c * dy
        curvature = 2.0 * local_y / max(dx * dx + dy * dy, 1e-6)
        steering = np.arctan(cfg.wheelbase * curvature)

        desired = min(cfg.cruise_speed, limit)
        if any(a - 10.0 <= here <= b for a, b in plan.turn_s):
            desired = min(desired, cfg.turn_speed)
        gap, lead_speed = self._lead(nodes)
        gap_to_stop = self._yield_gap(plan, here, nodes, position, heading)
        if gap_to_stop is not None:
            plan.waited += 1.0 / 5.0
            if plan.waited < cfg.max_wait and gap_to_stop < gap:
                gap, lead_speed = gap_to_stop, 0.0
        else:
            plan.waited = 0.0
        remaining = plan.s[-1] - here
        if remaining < gap:
            gap, lead_speed = remaining + cfg.min_gap, 0.0  # come to rest near the goal, not past it
        acc = self._idm(speed, desired, gap, lead_speed)
        scale = info["action_scale"]
        return np.clip([acc / scale["acceleration"], steering / scale["steering"]], -1.0, 1.0)

    def _idm(self, speed: float, desired: float, gap: float, lead_speed: float) -> float:
        cfg = self.config
        a, b = cfg.max_acceleration, cfg.comfortable_deceleration
        free = 1.0 - (speed / max(desired, 0.1)) ** 4
        if not np.isfinite(gap):
            return a * free
        wanted = cfg.min_gap + speed * cfg.time_headway + speed * (speed - lead_speed) / (2 * np.sqrt(a * b))
        return a * (free - (max(wanted, 0.0) / max(gap, 0.5)) ** 2)

    def _lead(self, nodes: np.ndarray) -> tuple[float, float]:
        """Bumper gap [m] and speed [m/s] of the nearest vehicle in the lane corridor ahead."""
        vehicles = nodes[nodes[:, 7] > 0]
        ahead = vehicles[(vehicles[:, 0] > 0) & (np.abs(vehicles[:, 1]) < 2.5)]
        if len(ahead) == 0:
            return np.inf, 0.0
        i = int(np.argmin(ahead[:, 0]))
        return float(ahead[i, 0] - 5.0), float(ahead[i, 2])

    def _yield_gap(
        self, plan: _Plan, here: float, nodes: np.ndarray, position: np.ndarray, heading: float
    ) -> float | None:
        """Distance to the next junction entry if other vehicles occupy that junction, else None."""
        for s_in, centre in plan.junctions:  # noqa: B007 (centre is used after the break)
            if 0.0 < s_in - here <= self.config.yield_distance:
                break
        else:
            return None
        c, s = np.cos(heading), np.sin(heading)
        rel = centre - position
        centre_ego = np.array([c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1]])
        vehicles = nodes[nodes[:, 7] > 0, :2]
        if len(vehicles) and np.any(np.linalg.norm(vehicles - centre_ego, axis=1) < self.config.yield_radius):
            return s_in - here
        return None

    def _plan(self, slot: int, position: np.ndarray, heading: float) -> _Plan:
        info = self._info[slot]
        graph: nx.DiGraph = info["road_graph"]
        goal = np.asarray(info["goal"], dtype=np.float64)
        start_edge = _nearest_edge(graph, position, np.array([np.cos(heading), np.sin(heading)]))
        goal_edge = _nearest_edge(graph, goal, None)
        if start_edge == goal_edge:
            nodes = list(start_edge)
        else:
            nodes = [start_edge[0], *astar_path(graph, start_edge[1], goal_edge[0]), goal_edge[1]]
        pieces, junctions, turns, offset = [], [], [], 0.0
        for a, b in zip(nodes[:-1], nodes[1:], strict=False):
            edge = graph.edges[a, b]
            geometry = np.asarray(edge["geometry"])
            pieces.append(geometry if not pieces else geometry[1:])
            if edge["kind"] in JUNCTION_KINDS:
                # Where the approach and exit lines cross is near enough the junction centre.
                junctions.append((offset, 0.5 * (geometry[0] + geometry[-1])))
            if edge["kind"] in CURVE_KINDS:
                turns.append((offset, offset + edge["length"]))
            offset += edge["length"]
        path = np.concatenate(pieces)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
        goal_s = float(s[int(np.argmin(np.sum((path - goal) ** 2, axis=1)))])
        keep = s <= goal_s
        plan = _Plan(path[keep], s[keep], junctions, turns)
        self._plans[slot] = plan
        return plan


def _nearest_edge(graph: nx.DiGraph, point: np.ndarray, direction: np.ndarray | None) -> tuple[str, str]:
    """The road edge whose chord is nearest to ``point`` (and, if given, heads along ``direction``)."""
    best, best_d = None, np.inf
    for a, b, kind in graph.edges(data="kind"):
        if kind != "road":
            continue
        p, q = np.asarray(graph.nodes[a]["pos"]), np.asarray(graph.nodes[b]["pos"])
        e = q - p
        length = np.linalg.norm(e)
        if direction is not None and np.dot(e, direction) < 0.5 * length:
            continue
        t = np.clip(np.dot(point - p, e) / (length * length), 0.0, 1.0)
        d = np.linalg.norm(point - (p + t * e))
        if d < best_d:
            best, best_d = (a, b), d
    if best is None:
        raise ValueError("the road graph has no road edge near the ego")
    return best
