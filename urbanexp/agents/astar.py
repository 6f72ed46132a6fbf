"""``astar``: A* over the town's road graph, then a rule-based tracking controller.

It uses only what every agent gets: the observations, read by name through the observation schema
(telemetry pose and speed, graph nodes for other vehicles and their sizes), and the reset info of the
documented planning API (``road_graph``, ``goal``, ``action_scale``, ``policy_dt``, ``ego_size``).
Steering is pure pursuit along the planned node polyline; speed follows IDM, keeping a gap to the
vehicle ahead and yielding to vehicles inside the next junction. While the telemetry is blanked
(``valid`` says so) it dead-reckons from the last valid reading.

The reactive layer (``reactive``, on by default) is what a competent rule-based planner adds, from the
same observations (the graph's vehicle nodes: ego-frame position, velocity, heading and size):
- **TTC braking**: the ego is predicted along its planned path at its current speed, every other
  vehicle at constant velocity, over ``ttc_horizon``; the first time their footprints would overlap
  ahead of the ego is the time to collision. Below ``ttc_brake`` the conflict point becomes a virtual
  lead for IDM (a cut-in or a hard-braking lead is braked for before it is in the lane corridor),
  below ``ttc_emergency`` the ego brakes fully.
- **Caution beside a possible cut-in**: a vehicle just ahead in a neighbouring lane, heading our way, is
  kept ``adjacent_headway`` plus the minimum gap ahead, since a cut-in that starts beside the bumper
  leaves no time to brake.
- **Gap acceptance at junctions**: besides vehicles inside the junction, a vehicle that would reach it
  within ``gap_time`` (closing on its centre) makes the ego wait at the entry.
docs/agents.md has its before/after numbers (bench/astar_reactive.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import networkx as nx
import numpy as np

from urbanexp.agents.base import LABEL_ACTION, ActResult, Agent
from urbanexp.agents.registry import register_agent
from urbanexp.platform import observations as schema
from urbanexp.platform.geometry import headings
from urbanexp.platform.right_of_way import JUNCTION_LANE_KINDS, YIELD_GAP_TIME

CURVE_KINDS = ("turn_short", "turn_long", "ring")  # slow down through these


@dataclass(frozen=True)
class AStarConfig:
    cruise_speed: float = 11.0  # [m/s], capped by the lane speed limit
    turn_speed: float = 6.5  # [m/s] through turns
    max_acceleration: float = 2.0  # IDM a [m/s²]
    comfortable_deceleration: float = 3.0  # IDM b [m/s²]
    time_headway: float = 1.5  # IDM T [s]
    min_gap: float = 6.0  # IDM s0 [m], bumper to bumper
    lateral_margin: float = 0.5  # [m] beyond the two half-widths within which a vehicle ahead is in our lane
    lookahead_min: float = 6.0  # [m]
    lookahead_time: float = 0.8  # [s]
    yield_radius: float = 14.0  # [m] around a junction's centre where other vehicles make us wait
    yield_distance: float = 18.0  # [m] before a junction where we decide to wait
    max_wait: float = 8.0  # [s] after which we go anyway, to break deadlocks
    reactive: bool = True  # the reactive layer (module docstring); False is the plain planner
    ttc_horizon: float = 4.0  # [s] how far ahead the ego and the other vehicles are predicted
    ttc_step: float = 0.1  # [s] time step of that prediction
    ttc_brake: float = 3.0  # [s] below this time to collision the conflict point is a virtual lead
    ttc_emergency: float = 1.2  # [s] below this the ego brakes fully
    conflict_margin: tuple[float, float] = (1.5, 0.3)  # [m] longitudinal, lateral, beyond the two footprints
    gap_time: float = YIELD_GAP_TIME
    """[s] a vehicle reaching the next junction sooner than this makes us wait: the right of way's own gap
    (platform/right_of_way.py), applied to every vehicle we see, whatever its lane's priority (so it gives way more
    often than the rule asks; 3.5 s timed out more often in town-grid traffic: 3 of 10 episodes against 1 of 10)."""
    adjacent_headway: float = 0.5
    """[s] IDM time headway kept to a vehicle just ahead in a neighbouring lane, heading our way: it may cut in,
    and once it does braking is too late (a cut-in 1 m ahead at 3 m/s closing speed leaves 0.3 s)."""
    adjacent_band: float = 3.5  # [m] beyond the lane corridor within which a vehicle is in a neighbouring lane
    execution_noise: float = 0.0
    """Standard deviation of Gaussian noise added to both components of each executed action (then clipped to
    [-1, 1]), drawn per episode from (agent seed, episode seed); the clean action is returned as the label that
    demonstrations record (DART, Laskey et al. 2017: the clone sees the states it drifts into, labelled)."""


@dataclass
class _Plan:
    path: np.ndarray  # (P, 2) polyline [m]
    s: np.ndarray  # (P,) arc length [m]
    junctions: list[tuple[float, np.ndarray]] = field(default_factory=list)  # (s at entry, centre [m])
    turn_s: list[tuple[float, float]] = field(default_factory=list)  # (s in, s out) of turns
    waited: float = 0.0


@dataclass
class _Pose:
    """The ego's state as the telemetry reports it [m, rad, m/s]."""

    position: np.ndarray
    heading: float
    speed: float
    speed_limit: float


def astar_path(graph: nx.DiGraph, start: str, goal: str) -> list[str]:
    """A* over node positions with the straight-line distance as (admissible) heuristic."""
    pos = nx.get_node_attributes(graph, "pos")
    h = lambda a, b: float(np.hypot(pos[a][0] - pos[b][0], pos[a][1] - pos[b][1]))  # noqa: E731
    return nx.astar_path(graph, start, goal, heuristic=h, weight="length")


@register_agent("astar")
class AStarAgent(Agent):
    config_class = AStarConfig
    summary = "A* route planning on the road graph, pure-pursuit following, TTC braking and junction gap acceptance"

    def __init__(self, observation_space, action_space, config: AStarConfig, seed: int = 0) -> None:
        super().__init__(observation_space, action_space, config, seed)
        # Field positions come from the schema once, here: nothing below indexes an observation by position.
        tel = schema.telemetry_layout_for(observation_space["telemetry"].shape[0])
        self._tel = dict(zip(tel.names, range(tel.size), strict=True))
        node = schema.node_layout().check_size(observation_space["graph"]["nodes"].shape[-1])
        self._node = dict(zip(node.names, range(node.size), strict=True))
        self.telemetry_flag = schema.validity_index("telemetry")
        self._info: dict[int, dict] = {}
        self._plans: dict[int, _Plan] = {}
        self._last: dict[int, _Pose] = {}
        self._noise: dict[int, np.random.Generator] = {}  # slot -> this episode's execution noise

    def on_episode_start(self, slot: int, info: dict) -> None:
        self._info[slot] = info
        self._noise[slot] = np.random.default_rng((self.seed, info.get("episode_seed", 0)))
        self._plans.pop(slot, None)
        self._last.pop(slot, None)

    def act(self, observations: dict, deterministic: bool = True) -> ActResult:
        tel = observations["telemetry"]
        nodes, mask = observations["graph"]["nodes"], observations["graph"]["mask"]
        valid = observations.get("valid")
        actions = np.zeros((len(tel), 2), dtype=np.float32)
        for slot in range(len(tel)):
            pose = self.current_pose(slot, tel[slot], valid is None or valid[slot, self.telemetry_flag] > 0)
            if pose is None:  # no reset info or no reading yet: brake, keep straight
                actions[slot] = (-1.0, 0.0)
                continue
            actions[slot] = self._control(slot, pose, nodes[slot][mask[slot] > 0])
        noise = self.config.execution_noise
        if noise <= 0:
            return ActResult(actions)
        executed = actions.copy()
        for slot, rng in self._noise.items():
            if slot < len(executed):
                executed[slot] = np.clip(actions[slot] + rng.normal(0.0, noise, actions.shape[1]), -1.0, 1.0)
        return ActResult(executed, {LABEL_ACTION: actions})

    def current_pose(self, slot: int, telemetry: np.ndarray, telemetry_valid: bool) -> _Pose | None:
        """The ego's pose from ``telemetry`` (dead-reckoned from the last one while it is blanked), remembered
        for the next step; None before the slot's reset info or its first reading."""
        pose = self._pose(telemetry) if telemetry_valid else self._dead_reckoning(slot)
        if slot not in self._info or pose is None:
            return None
        self._last[slot] = pose
        return pose

    def plan_for(self, slot: int, pose: _Pose) -> _Plan:
        """The slot's A* plan of its route (made on the first call of an episode)."""
        return self._plans.get(slot) or self._plan(slot, pose.position, pose.heading)

    def steering_towards(self, slot: int, pose: _Pose, target: np.ndarray) -> float:
        """Pure pursuit: the steering angle [rad] whose arc from ``pose`` passes through ``target``."""
        c, s = np.cos(pose.heading), np.sin(pose.heading)
        dx, dy = target - pose.position
        curvature = 2.0 * (-s * dx + c * dy) / max(dx * dx + dy * dy, 1e-6)
        # highway-env's kinematic bicycle turns about the rear axle with the vehicle length as wheelbase.
        return float(np.arctan(self._info[slot]["ego_size"]["length"] * curvature))

    def episode_info(self, slot: int) -> dict:
        """The reset info of the slot's episode (road graph, route, ego size, policy step, action scale)."""
        return self._info[slot]

    def junction_wait(
        self, slot: int, plan: _Plan, here: float, nodes: np.ndarray, pose: _Pose, gap: float, lead_speed: float
    ) -> tuple[float, float]:
        """The IDM gap [m] and lead speed [m/s] after the yield rule: stop before a junction other vehicles
        occupy, for at most ``max_wait`` s."""
        gap_to_stop = self._yield_gap(plan, here, nodes, pose.position, pose.heading)
        if gap_to_stop is not None:
            plan.waited += self._info[slot]["policy_dt"]
            if plan.waited < self.config.max_wait and gap_to_stop < gap:
                gap, lead_speed = gap_to_stop, 0.0
        else:
            plan.waited = 0.0
        return gap, lead_speed

    def rest_at_goal(self, plan: _Plan, here: float, gap: float, lead_speed: float) -> tuple[float, float]:
        """The IDM gap [m] and lead speed [m/s] that bring the car to rest near the goal, not past it."""
        remaining = plan.s[-1] - here
        if remaining < gap:
            gap, lead_speed = remaining + self.config.min_gap, 0.0
        return gap, lead_speed

    def lead(self, nodes: np.ndarray, slot: int) -> tuple[float, float]:
        """Gap [m] to the vehicle ahead in the ego's lane and its speed [m/s] (inf, 0 when there is none)."""
        return self._lead(nodes, self._info[slot]["ego_size"])

    def _pose(self, tel: np.ndarray) -> _Pose:
        i = self._tel
        heading = float(headings(np.array([tel[i["heading_cos"]], tel[i["heading_sin"]]])))
        position = np.array([tel[i["x"]], tel[i["y"]]], dtype=np.float64)
        return _Pose(position, heading, float(tel[i["speed"]]), float(tel[i["speed_limit"]]))

    def _dead_reckoning(self, slot: int) -> _Pose | None:
        """The last valid pose carried one policy step ahead at constant speed and heading."""
        last = self._last.get(slot)
        if last is None or slot not in self._info:
            return None
        step = last.speed * self._info[slot]["policy_dt"]
        ahead = last.position + step * np.array([np.cos(last.heading), np.sin(last.heading)])
        return _Pose(ahead, last.heading, last.speed, last.speed_limit)

    def _control(self, slot: int, pose: _Pose, nodes: np.ndarray) -> np.ndarray:
        cfg, info = self.config, self._info[slot]
        speed, heading, position, limit = pose.speed, pose.heading, pose.position, pose.speed_limit
        plan = self.plan_for(slot, pose)
        d2 = np.sum((plan.path - position) ** 2, axis=1)
        here = float(plan.s[int(np.argmin(d2))])
        lookahead = max(cfg.lookahead_min, cfg.lookahead_time * speed)
        target = np.array([np.interp(here + lookahead, plan.s, plan.path[:, i]) for i in range(2)])
        steering = self.steering_towards(slot, pose, target)

        desired = min(cfg.cruise_speed, limit)
        if any(a - 10.0 <= here <= b for a, b in plan.turn_s):
            desired = min(desired, cfg.turn_speed)
        gap, lead_speed = self._lead(nodes, info["ego_size"])
        emergency = False
        if cfg.reactive:
            conflict = self._conflict(plan, here, nodes, position, heading, speed, info["ego_size"])
            if conflict is not None and conflict[0] < cfg.ttc_brake:
                ttc, distance, along = conflict
                emergency = ttc < cfg.ttc_emergency
                if distance < gap:
                    gap, lead_speed = distance, along
        gap, lead_speed = self.junction_wait(slot, plan, here, nodes, pose, gap, lead_speed)
        gap, lead_speed = self.rest_at_goal(plan, here, gap, lead_speed)
        acc = self.idm(speed, desired, gap, lead_speed)
        if cfg.reactive:
            side_gap, side_speed = self._lead(nodes, info["ego_size"], adjacent=True)
            acc = min(acc, self.idm(speed, desired, side_gap, side_speed, cfg.adjacent_headway))
        scale = info["action_scale"]
        if emergency:
            acc = -scale["acceleration"]
        return np.clip([acc / scale["acceleration"], steering / scale["steering"]], -1.0, 1.0)

    def idm(self, speed: float, desired: float, gap: float, lead_speed: float, headway: float | None = None) -> float:
        """The IDM acceleration [m/s^2] towards ``desired`` speed behind a lead ``gap`` metres ahead."""
        cfg = self.config
        a, b = cfg.max_acceleration, cfg.comfortable_deceleration
        free = 1.0 - (speed / max(desired, 0.1)) ** 4
        if not np.isfinite(gap):
            return a * free
        headway = cfg.time_headway if headway is None else headway
        wanted = cfg.min_gap + speed * headway + speed * (speed - lead_speed) / (2 * np.sqrt(a * b))
        return a * (free - (max(wanted, 0.0) / max(gap, 0.5)) ** 2)

    def _lead(self, nodes: np.ndarray, ego_size: dict[str, float], adjacent: bool = False) -> tuple[float, float]:
        """Bumper gap [m] and speed [m/s] of the nearest vehicle whose footprint overlaps our lane corridor ahead
        (``adjacent``: of the nearest one in a neighbouring lane, heading our way, ahead of our rear bumper)."""
        f = self._node
        vehicles = nodes[nodes[:, f["is_vehicle"]] > 0]
        x, y, width = vehicles[:, f["x"]], vehicles[:, f["y"]], vehicles[:, f["width"]]
        corridor = 0.5 * (ego_size["width"] + width) + self.config.lateral_margin
        if adjacent:
            band = (np.abs(y) >= corridor) & (np.abs(y) < corridor + self.config.adjacent_band)
            ahead = vehicles[(x > 0) & band & (vehicles[:, f["cos_h"]] > 0.9)]
        else:
            ahead = vehicles[(x > 0) & (np.abs(y) < corridor)]
        if len(ahead) == 0:
            return np.inf, 0.0
        lead = ahead[int(np.argmin(ahead[:, f["x"]]))]
        gap = lead[f["x"]] - 0.5 * (ego_size["length"] + lead[f["length"]])
        return float(gap), float(lead[f["vx"]])

    def _conflict(
        self,
        plan: _Plan,
        here: float,
        nodes: np.ndarray,
        position: np.ndarray,
        heading: float,
        speed: float,
        ego_size: dict[str, float],
    ) -> tuple[float, float, float] | None:
        """(time to collision [s], path distance to the conflict [m], the other's speed along our heading there
        [m/s]) of the first predicted footprint overlap ahead of the ego within ``ttc_horizon``, or None."""
        cfg, f = self.config, self._node
        vehicles = nodes[nodes[:, f["is_vehicle"]] > 0]
        if len(vehicles) == 0:
            return None
        t = np.arange(1, int(round(cfg.ttc_horizon / cfg.ttc_step)) + 1) * cfg.ttc_step  # (K,)
        s = np.minimum(here + speed * t, plan.s[-1])
        c, sn = np.cos(heading), np.sin(heading)
        to_ego = lambda xy: np.stack(  # noqa: E731  (world -> the ego frame at time 0)
            [c * (xy[..., 0] - position[0]) + sn * (xy[..., 1] - position[1]),
             -sn * (xy[..., 0] - position[0]) + c * (xy[..., 1] - position[1])], axis=-1
        )  # fmt: skip
        along_path = lambda d: np.stack([np.interp(d, plan.s, plan.path[:, i]) for i in range(2)], -1)  # noqa: E731
        ego = to_ego(along_path(s))  # (K, 2)
        tangent = to_ego(along_path(s + 0.5)) - to_ego(along_path(s - 0.5))
        theta = headings(tangent)  # (K,) ego heading in the frame at time 0
        x, y, vx, vy = (vehicles[:, f[k], None] for k in ("x", "y", "vx", "vy"))
        dx, dy = x + vx * t - ego[:, 0], y + vy * t - ego[:, 1]  # (V, K)
        ct, st = np.cos(theta), np.sin(theta)
        d_long, d_lat = ct * dx + st * dy, -st * dx + ct * dy
        phi = np.arctan2(vehicles[:, f["sin_h"], None], vehicles[:, f["cos_h"], None]) - theta
        half_l, half_w = 0.5 * vehicles[:, f["length"], None], 0.5 * vehicles[:, f["width"], None]
        ext_long = np.abs(np.cos(phi)) * half_l + np.abs(np.sin(phi)) * half_w
        ext_lat = np.abs(np.sin(phi)) * half_l + np.abs(np.cos(phi)) * half_w
        long_margin, lat_margin = cfg.conflict_margin
        hit = (
            (d_long > 0)
            & (d_long < 0.5 * ego_size["length"] + ext_long + long_margin)
            & (np.abs(d_lat) < 0.5 * ego_size["width"] + ext_lat + lat_margin)
        )
        if not hit.any():
            return None
        v, k = np.unravel_index(np.argmax(np.where(hit, -t, -np.inf)), hit.shape)  # the earliest overlap
        along = max(0.0, float(vx[v, 0] * ct[k] + vy[v, 0] * st[k]))
        return float(t[k]), float(s[k] - here), along

    def _yield_gap(
        self, plan: _Plan, here: float, nodes: np.ndarray, position: np.ndarray, heading: float
    ) -> float | None:
        """Distance to the next junction entry if other vehicles occupy that junction (or, with ``reactive``, would
        reach it within ``gap_time``: the gap is not accepted), else None."""
        for s_in, centre in plan.junctions:  # noqa: B007 (centre is used after the break)
            if 0.0 < s_in - here <= self.config.yield_distance:
                break
        else:
            return None
        c, s = np.cos(heading), np.sin(heading)
        rel = centre - position
        centre_ego = np.array([c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1]])
        f, cfg = self._node, self.config
        vehicles = nodes[nodes[:, f["is_vehicle"]] > 0]
        if len(vehicles) == 0:
            return None
        away = vehicles[:, [f["x"], f["y"]]] - centre_ego  # from the centre to each vehicle
        distance = np.linalg.norm(away, axis=1)
        occupied = distance < cfg.yield_radius
        if cfg.reactive:
            closing = -np.sum(vehicles[:, [f["vx"], f["vy"]]] * away, axis=1) / np.maximum(distance, 1e-6)
            arriving = (closing > 1.0) & ((distance - cfg.yield_radius) / np.maximum(closing, 1.0) < cfg.gap_time)
            # Vehicles in our own lane heading our way (a lead, a follower) are IDM's business, not a gap to accept.
            ours = (vehicles[:, f["cos_h"]] > 0.9) & (np.abs(vehicles[:, f["y"]]) < 0.5 * vehicles[:, f["width"]] + 2.0)
            occupied |= arriving & ~ours
        return s_in - here if occupied.any() else None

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
            if edge["kind"] in JUNCTION_LANE_KINDS:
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
