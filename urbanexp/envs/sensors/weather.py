"""Weather effects on the sensors, as numbers derived from (kind, severity 0-7).

Dynamics effects (rain's friction) act in the simulation (sim/weather.py); these sensor effects in the
LiDAR and camera wrappers. Each effect is linear in severity, so severity 0 of any kind is sunny.

- rain: tyre friction mu = 1 - 0.07 s scales every vehicle's acceleration and braking limits (simulation);
  each LiDAR ray drops out with p = 0.04 s; no camera effect.
- fog: LiDAR range x (1 - 0.1 s); camera colours fade to fog grey with distance, visibility
  120 m x (1 - 0.12 s).
- night: outside the headlight cone (+-30 deg, 35 m) camera brightness x (1 - 0.12 s); no LiDAR effect.
"""

from __future__ import annotations

import numpy as np

from urbanexp.envs.config import WeatherConfig
from urbanexp.platform.geometry import headings

FOG_GREY = np.array([170.0, 170.0, 175.0])
HEADLIGHT_HALF_ANGLE = np.radians(30.0)  # [rad]
HEADLIGHT_RANGE = 35.0  # [m]


def lidar_dropout(w: WeatherConfig) -> float:
    return 0.04 * w.severity if w.kind == "rain" else 0.0


def lidar_range_factor(w: WeatherConfig) -> float:
    return 1.0 - 0.1 * w.severity if w.kind == "fog" else 1.0


def fog_visibility(w: WeatherConfig) -> float:
    """Distance [m] over which camera colours fade to fog grey (e-folding); infinite without fog."""
    return 120.0 * (1.0 - 0.12 * w.severity) if w.kind == "fog" and w.severity > 0 else np.inf


def night_dimming(w: WeatherConfig) -> float:
    """Brightness factor outside the headlight cone."""
    return 1.0 - 0.12 * w.severity if w.kind == "night" else 1.0


def apply_camera_weather(image: np.ndarray, grid: np.ndarray, w: WeatherConfig) -> np.ndarray:
    """Fog and night on a camera frame; ``grid`` holds the ego-frame centre of each pixel [m]."""
    if w.severity == 0 or w.kind in ("sunny", "rain"):
        return image
    distance = np.linalg.norm(grid, axis=-1)
    out = image.astype(np.float64)
    if w.kind == "fog":
        keep = np.exp(-distance / fog_visibility(w))[..., None]
        out = keep * out + (1.0 - keep) * FOG_GREY
    else:
        angle = np.abs(headings(grid))
        lit = (angle <= HEADLIGHT_HALF_ANGLE) & (distance <= HEADLIGHT_RANGE)
        out = np.where(lit[..., None], out, out * night_dimming(w))
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)
