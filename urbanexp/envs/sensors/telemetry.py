"""GPS/IMU-like telemetry: the ego's motion, its pose, the goal and the next route waypoints.

The layout (names, units, order) is the observation schema's (platform/observations.py); this module
only says how each named field is measured from the ``Scene``.
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from urbanexp.envs.episode.scene import Scene
from urbanexp.envs.sensors.base import AddObservationKey
from urbanexp.platform import observations as schema

# How each fixed telemetry field of the schema is measured, by name (units as in the schema).
TELEMETRY_MEASURES: dict[str, Callable[[Scene], float]] = {
    "speed": lambda s: s.ego_speed,
    "acceleration": lambda s: s.acceleration,
    "heading_cos": lambda s: np.cos(s.ego_heading),
    "heading_sin": lambda s: np.sin(s.ego_heading),
    "yaw_rate": lambda s: s.yaw_rate,
    "steering": lambda s: s.steering,
    "x": lambda s: s.ego_position[0],
    "y": lambda s: s.ego_position[1],
    "goal_x": lambda s: s.goal_ego[0],
    "goal_y": lambda s: s.goal_ego[1],
    "distance_to_goal": lambda s: s.distance_to_goal,
    "speed_limit": lambda s: s.speed_limit,
    "junction_distance": lambda s: s.junction.distance,
    "give_way": lambda s: float(s.junction.give_way),
    "conflict_time": lambda s: s.junction.conflict_time,
}


def telemetry_vector(scene: Scene, waypoints: int, spacing: float, layout: schema.Layout | None = None) -> np.ndarray:
    """float32 telemetry of ``scene`` in ``layout`` (default: the schema's for ``waypoints``)."""
    layout = layout or schema.telemetry_layout(waypoints)
    points = [schema.waypoint_names(i) for i in range(waypoints)]
    point_names = {n for pair in points for n in pair}
    values = {n: TELEMETRY_MEASURES[n](scene) for n in layout.names if n not in point_names}
    for names, xy in zip(points, scene.to_ego(scene.waypoints(waypoints, spacing)), strict=True):
        values.update(zip(names, xy, strict=True))
    return layout.pack(values)


class TelemetryObservation(AddObservationKey):
    """Adds ``telemetry``: float32 vector in the schema's telemetry layout (fixed fields, then waypoints)."""

    key = "telemetry"

    def __init__(self, env: gym.Env, waypoints: int = 5, spacing: float = 8.0) -> None:
        self.layout = schema.telemetry_layout(waypoints)
        unmeasured = [f.name for f in schema.TELEMETRY_FIELDS if f.name not in TELEMETRY_MEASURES]
        if unmeasured:
            raise KeyError(f"telemetry fields {unmeasured} of the schema have no entry in TELEMETRY_MEASURES")
        space = spaces.Box(-np.inf, np.inf, (self.layout.size,), dtype=np.float32)
        super().__init__(env, space, waypoints=waypoints, spacing=spacing)
        self.waypoints = waypoints
        self.spacing = spacing

    def measure(self, scene: Scene) -> np.ndarray:
        return telemetry_vector(scene, self.waypoints, self.spacing, self.layout)
