"""GPS/IMU-like telemetry: the ego's motion, its pose, the goal and the next route waypoints."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from urbanexp.envs.episode.scene import Scene
from urbanexp.envs.sensors.base import AddObservationKey

# Index → (name, unit) of the fixed part; the waypoints follow as x0, y0, x1, y1, ... in the ego frame [m].
TELEMETRY_FIELDS = (
    ("speed", "m/s"),
    ("acceleration", "m/s^2"),
    ("heading", "rad"),
    ("yaw_rate", "rad/s"),
    ("steering", "rad"),
    ("x", "m"),
    ("y", "m"),
    ("goal_x", "m, ego frame"),
    ("goal_y", "m, ego frame"),
    ("distance_to_goal", "m, along the route"),
    ("speed_limit", "m/s"),
)


def telemetry_vector(scene: Scene, waypoints: int, spacing: float) -> np.ndarray:
    goal = scene.to_ego(scene.route.goal[None, :])[0]
    fixed = [
        scene.ego_speed,
        scene.acceleration,
        float(np.angle(np.exp(1j * scene.ego_heading))),
        scene.yaw_rate,
        scene.steering,
        scene.ego_position[0],
        scene.ego_position[1],
        goal[0],
        goal[1],
        scene.distance_to_goal,
        scene.speed_limit,
    ]
    points = scene.to_ego(scene.waypoints(waypoints, spacing))
    return np.concatenate([np.asarray(fixed), points.ravel()]).astype(np.float32)


class TelemetryObservation(AddObservationKey):
    """Adds ``telemetry``: float32 vector of TELEMETRY_FIELDS then ``waypoints`` (x, y) pairs in the ego frame."""

    key = "telemetry"

    def __init__(self, env: gym.Env, waypoints: int = 5, spacing: float = 8.0) -> None:
        size = len(TELEMETRY_FIELDS) + 2 * waypoints
        super().__init__(
            env, spaces.Box(-np.inf, np.inf, (size,), dtype=np.float32), waypoints=waypoints, spacing=spacing
        )
        self.waypoints = waypoints
        self.spacing = spacing

    def measure(self, scene: Scene) -> np.ndarray:
        return telemetry_vector(scene, self.waypoints, self.spacing)
