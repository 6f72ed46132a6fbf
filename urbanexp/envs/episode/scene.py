"""A per-step snapshot of what the sensors may see, as numpy arrays (the sensors' only input)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from urbanexp.envs.config import WeatherConfig
from urbanexp.envs.episode.right_of_way import JunctionAhead, RouteLanes, followed_lane, junction_ahead
from urbanexp.envs.towns.builder import Town
from urbanexp.envs.towns.route import Route


@dataclass(frozen=True)
class Scene:
    """World-frame state [m, rad, m/s] at one policy step."""

    town: Town
    route: Route
    ego_position: np.ndarray  # (2,)
    ego_heading: float
    ego_speed: float
    ego_length: float
    ego_width: float
    acceleration: float  # [m/s²] over the last policy step
    yaw_rate: float  # [rad/s] over the last policy step
    steering: float  # [rad] applied front-wheel angle
    speed_limit: float  # [m/s] of the lane under the ego
    progress: float  # [m] along the route
    vehicles: np.ndarray  # (V, 7): x, y, heading, speed, vx, vy, length  (other vehicles only)
    vehicle_widths: np.ndarray  # (V,)
    obstacles: np.ndarray  # (O, 5): x, y, heading, length, width
    weather: WeatherConfig  # of this episode: the sensors apply its effects
    route_lanes: RouteLanes  # where each route edge begins and its lanes' priority
    junction: JunctionAhead  # the next junction lane on the route
    ego_priority: float  # priority of the lane under the ego
    vehicle_priorities: np.ndarray  # (V,) of the lane under each other vehicle

    @cached_property
    def rotation(self) -> np.ndarray:
        """World→ego rotation matrix; ego frame: x ahead, y along the lateral axis (heading + 90°). Computed once:
        every sensor of the step reads the same one (and does not write it)."""
        c, s = np.cos(self.ego_heading), np.sin(self.ego_heading)
        return np.array([[c, s], [-s, c]])

    @cached_property
    def goal_ego(self) -> np.ndarray:
        """The route's goal in the ego frame (2,)."""
        return self.to_ego(self.route.goal[None, :])[0]

    def to_ego(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points) - self.ego_position) @ self.rotation.T

    def waypoints(self, count: int, spacing: float) -> np.ndarray:
        """The next ``count`` route points, ``spacing`` m apart, in the world frame (W, 2); read-only, computed once
        per (count, spacing) for the step's sensors."""
        computed = self.__dict__.setdefault("_waypoints", {})  # the dataclass is frozen; its __dict__ is not
        if (count, spacing) not in computed:
            s = self.progress + spacing * np.arange(1, count + 1)
            points = self.route.position_at(np.minimum(s, self.route.goal_s))
            points.flags.writeable = False
            computed[count, spacing] = points
        return computed[count, spacing]

    def waypoint_priorities(self, count: int, spacing: float) -> np.ndarray:
        """The lane priority at each of the next ``count`` route points (W,)."""
        s = self.progress + spacing * np.arange(1, count + 1)
        return self.route_lanes.priority_at(np.minimum(s, self.route.goal_s)).astype(np.float64)

    @property
    def distance_to_goal(self) -> float:
        return max(self.route.goal_s - self.progress, 0.0)


def build_scene(env) -> Scene:
    """The sensors' view of a TownEnv's present step."""
    ego = env.vehicle
    others = [v for v in env.road.vehicles if v is not ego]
    if others:
        position = np.array([v.position for v in others], dtype=float).reshape(-1, 2)
        heading = np.array([v.heading for v in others], dtype=float)
        speed = np.array([v.speed for v in others], dtype=float)
        length = np.array([v.LENGTH for v in others], dtype=float)
        # velocity: highway-env's speed * (cos, sin) of the heading, for all at once
        vehicles = np.column_stack([position, heading, speed, speed * np.cos(heading), speed * np.sin(heading), length])
        widths = np.array([v.WIDTH for v in others])
        lanes = [followed_lane(v)[1] for v in others]  # the lookup mistakes connectors near their ends
        priorities = np.array([float(lane.priority) if lane is not None else 0.0 for lane in lanes])
    else:
        vehicles, widths, priorities = np.zeros((0, 7)), np.zeros(0), np.zeros(0)
    obstacles = np.array([[o.position[0], o.position[1], o.heading, o.LENGTH, o.WIDTH] for o in env.road.objects])
    lane = ego.lane
    return Scene(
        town=env.town,
        route=env.route,
        ego_position=ego.position.copy(),
        ego_heading=float(ego.heading),
        ego_speed=float(ego.speed),
        ego_length=ego.LENGTH,
        ego_width=ego.WIDTH,
        acceleration=env._acc,
        yaw_rate=env._yaw_rate,
        steering=float(ego.action["steering"]),
        speed_limit=float(lane.speed_limit or env.scenario.town.speed_limit),
        progress=env.progress,
        vehicles=vehicles,
        vehicle_widths=widths,
        obstacles=obstacles.reshape(-1, 5),
        weather=env.scenario.weather,
        route_lanes=env.route_lanes,
        junction=junction_ahead(env.route_lanes, env.progress, env.junction_entries.conflicts, env.road.vehicles, ego),
        ego_priority=float(lane.priority),
        vehicle_priorities=priorities,
    )


def box_corners(x: np.ndarray, y: np.ndarray, heading: np.ndarray, length: np.ndarray, width: np.ndarray) -> np.ndarray:
    """Corners (N, 4, 2) of oriented boxes, in order around the box."""
    c, s = np.cos(heading), np.sin(heading)
    dl = np.array([0.5, 0.5, -0.5, -0.5])[None, :] * length[:, None]
    dw = np.array([0.5, -0.5, -0.5, 0.5])[None, :] * width[:, None]
    cx = x[:, None] + dl * c[:, None] - dw * s[:, None]
    cy = y[:, None] + dl * s[:, None] + dw * c[:, None]
    return np.stack([cx, cy], axis=-1)
