"""The low-level controllers of ``hrl``: one per option, each driving from the observations and the reset info.

They reuse the ``astar`` agent's machinery (agents/astar.py): the A* plan of the route over the road
graph, the telemetry pose (dead-reckoned while blanked), IDM for speed and the lead vehicle read from the
graph nodes. Steering is pure pursuit towards a point on the plan shifted sideways into the option's lane.

Options (``OPTIONS``; a config chooses a subset, in its order):

- ``follow``: keep the lane along the route at ``cruise_speed`` (capped by the lane's limit), keeping an
  IDM gap to the vehicle ahead; it does not slow for curves or wait at junctions.
- ``follow-slow``: the same at ``slow_speed``.
- ``lane-left`` / ``lane-right``: move one lane to the left / right (counter-clockwise / clockwise of
  the heading; clamped to the road's lanes) and follow it at ``cruise_speed``.
- ``stop``: yield: brake at ``comfortable_deceleration`` to a standstill in the lane and hold it.
- ``turn``: take the next turn of the route: follow it slowing to ``turn_speed`` through curves and
  waiting before a junction other vehicles occupy (the astar agent's rules).

Lanes are counted from the plan's line (lane 0 of each road, the one beside the centre line); lane k lies
``k * lane_width`` to its left, as the town builder lays them out (envs/towns/builder.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from urbanexp.agents.astar import AStarAgent, AStarConfig

OPTIONS = ("follow", "follow-slow", "lane-left", "lane-right", "stop", "turn")


@dataclass(frozen=True)
class OptionSettings:
    """How the options drive; speeds in m/s, distances in m."""

    slow_speed: float = 5.0  # [m/s] of ``follow-slow``
    lane_width: float = 4.0  # [m] the towns' lane width (a map prior: the road graph does not carry it)
    planner: AStarConfig = field(default_factory=AStarConfig)  # cruise/turn speeds, IDM, yielding


@dataclass
class _Lane:
    index: int = -1  # lanes left of the plan's line; -1 until the first pose is read
    count: int = 1  # the road's lanes per direction
    pending: int = 0  # lane changes asked for before the first pose


class OptionController:
    """Actions in [-1, 1] for one env slot and one option; holds each slot's plan and lane."""

    def __init__(self, observation_space, action_space, settings: OptionSettings) -> None:
        self.settings = settings
        self.planner = AStarAgent(observation_space, action_space, settings.planner)
        self._lanes: dict[int, _Lane] = {}

    def on_episode_start(self, slot: int, info: dict) -> None:
        self.planner.on_episode_start(slot, info)
        lanes = [d["lanes"] for _, _, d in info["road_graph"].edges(data=True) if d["kind"] == "road"]
        self._lanes[slot] = _Lane(count=max(lanes, default=1))

    def start_option(self, slot: int, option: str) -> None:
        """Called once when ``option`` begins in ``slot``: a lane change picks its target lane here."""
        lane = self._lanes.get(slot)
        if lane is None:
            return
        lane.pending += {"lane-left": 1, "lane-right": -1}.get(option, 0)
        if lane.index >= 0:
            self._shift(lane)

    @staticmethod
    def _shift(lane: _Lane) -> None:
        lane.index, lane.pending = int(np.clip(lane.index + lane.pending, 0, lane.count - 1)), 0

    def lane(self, slot: int) -> int:
        return self._lanes[slot].index

    def act(self, slot: int, option: str, observation: dict) -> np.ndarray:
        """(2,) action of ``option`` for one slot's observation (unbatched arrays)."""
        planner, cfg = self.planner, self.settings.planner
        valid = observation.get("valid")
        pose = planner.current_pose(slot, observation["telemetry"], valid is None or valid[planner.telemetry_flag] > 0)
        if pose is None:
            return np.array([-1.0, 0.0], dtype=np.float32)
        info = planner.episode_info(slot)
        g = observation["graph"]
        nodes = g["nodes"][g["mask"] > 0]
        plan = planner.plan_for(slot, pose)
        here, offset = self._where(plan, pose.position)
        lane = self._lanes[slot]
        if lane.index < 0:  # the first reading: the lane the ego is in
            lane.index = int(np.clip(round(offset / self.settings.lane_width), 0, lane.count - 1))
            self._shift(lane)

        lookahead = max(cfg.lookahead_min, cfg.lookahead_time * pose.speed)
        target = _offset_point(plan, here + lookahead, lane.index * self.settings.lane_width)
        steering = planner.steering_towards(slot, pose, target)

        scale = info["action_scale"]
        if option == "stop":  # brake to rest and hold it (a negative acceleration at rest would reverse)
            acc = -min(cfg.comfortable_deceleration, pose.speed / info["policy_dt"])
            return np.clip([acc / scale["acceleration"], steering / scale["steering"]], -1.0, 1.0)
        desired = min(self.settings.slow_speed if option == "follow-slow" else cfg.cruise_speed, pose.speed_limit)
        gap, lead_speed = planner.lead(nodes, slot)
        if option == "turn":  # the astar agent's rules: slow through curves, wait before an occupied junction
            if any(a - 10.0 <= here <= b for a, b in plan.turn_s):
                desired = min(desired, cfg.turn_speed)
            gap, lead_speed = planner.junction_wait(slot, plan, here, nodes, pose, gap, lead_speed)
        gap, lead_speed = planner.rest_at_goal(plan, here, gap, lead_speed)
        acc = planner.idm(pose.speed, desired, gap, lead_speed)
        return np.clip([acc / scale["acceleration"], steering / scale["steering"]], -1.0, 1.0)

    @staticmethod
    def _where(plan, position: np.ndarray) -> tuple[float, float]:
        """Arc length [m] of the plan point nearest ``position`` and the signed offset [m] to its left."""
        i = int(np.argmin(np.sum((plan.path - position) ** 2, axis=1)))
        j = min(i + 1, len(plan.path) - 1)
        tangent = plan.path[j] - plan.path[max(j - 1, 0)]
        tangent = tangent / max(np.linalg.norm(tangent), 1e-9)
        rel = position - plan.path[i]
        return float(plan.s[i]), float(tangent[0] * rel[1] - tangent[1] * rel[0])


def _offset_point(plan, s: float, offset: float) -> np.ndarray:
    """The point ``offset`` metres left of the plan at arc length ``s`` [m]."""
    s = float(np.clip(s, plan.s[0], plan.s[-1]))
    point = np.array([np.interp(s, plan.s, plan.path[:, k]) for k in range(2)])
    ahead = np.array([np.interp(min(s + 1.0, plan.s[-1]), plan.s, plan.path[:, k]) for k in range(2)])
    behind = np.array([np.interp(max(s - 1.0, plan.s[0]), plan.s, plan.path[:, k]) for k in range(2)])
    tangent = ahead - behind
    tangent = tangent / max(np.linalg.norm(tangent), 1e-9)
    return point + offset * np.array([-tangent[1], tangent[0]])
