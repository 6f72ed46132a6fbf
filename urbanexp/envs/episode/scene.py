"""A per-step snapshot of what the sensors may see, as numpy arrays (the sensors' only input)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from urbanexp.envs.config import WeatherConfig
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

    @property
    def rotation(self) -> np.ndarray:
        """World→ego rotation matrix; ego frame: x ahead, y along the lateral axis (heading + 90°)."""
        c, s = np.cos(self.ego_heading), np.sin(self.ego_heading)
        return np.array([[c, s], [-s, c]])

    def to_ego(self, points: np.ndarray) -> np.ndarray:
        return (np.asarray(points) - self.ego_position) @ self.rotation.T

    def waypoints(self, count: int, spacing: float) -> np.ndarray:
        """The next ``count`` route points, ``spacing`` m apart, in the world frame (W, 2)."""
        s = self.progress + spacing * np.arange(1, count + 1)
        return self.route.position_at(np.minimum(s, self.route.goal_s))

    @property
    def distance_to_goal(self) -> float:
        return max(self.route.goal_s - self.progress, 0.0)


def box_corners(x: np.ndarray, y: np.ndarray, heading: np.ndarray, length: np.ndarray, width: np.ndarray) -> np.ndarray:
    """Corners (N, 4, 2) of oriented boxes, in order around the box."""
    c, s = np.cos(heading), np.sin(heading)
    dl = np.array([0.5, 0.5, -0.5, -0.5])[None, :] * length[:, None]
    dw = np.array([0.5, -0.5, -0.5, 0.5])[None, :] * width[:, None]
    cx = x[:, None] + dl * c[:, None] - dw * s[:, None]
    cy = y[:, None] + dl * s[:, None] + dw * c[:, None]
    return np.stack([cx, cy], axis=-1)
