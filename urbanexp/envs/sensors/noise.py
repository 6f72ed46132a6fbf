"""Sensor noise (the paper's Eq. 11: o + ε, ε ~ N(0, σ²)), dropout and failures, per modality.

Applied after the sensors, so training can augment and evaluation can stress with separate configs
(a suite's evaluation job may set its own ``noise``). A blank modality is all zeros.
"""

from __future__ import annotations

import zlib

import gymnasium as gym
import numpy as np

from urbanexp.envs.config import NoiseConfig
from urbanexp.envs.sensors.telemetry import TELEMETRY_FIELDS
from urbanexp.platform.geometry import headings

LIDAR_SIGMA = 0.15  # [m] of range per noise level
CAMERA_SIGMA = 6.0  # [0-255 intensity] per noise level
# σ per noise level of each telemetry field (TELEMETRY_FIELDS order), then of every waypoint coordinate.
TELEMETRY_SIGMA = {
    "speed": 0.1,
    "acceleration": 0.1,
    "heading": 0.01,
    "yaw_rate": 0.01,
    "steering": 0.005,
    "x": 0.5,
    "y": 0.5,
    "goal_x": 0.5,
    "goal_y": 0.5,
    "distance_to_goal": 0.5,
    "speed_limit": 0.0,
}
WAYPOINT_SIGMA = 0.2  # [m]
MODALITIES = ("lidar", "camera", "telemetry")


class NoisyObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Reads the noise config of the env's current episode (``scenario.noise``) at every reset."""

    def __init__(self, env: gym.Env, policy_dt: float) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, policy_dt=policy_dt)
        gym.ObservationWrapper.__init__(self, env)
        self.config: NoiseConfig = env.unwrapped.scenario.noise
        self.policy_dt = policy_dt
        size = env.observation_space["telemetry"].shape[0]
        fixed = [TELEMETRY_SIGMA[name] for name, _ in TELEMETRY_FIELDS]
        self._telemetry_sigma = np.array(fixed + [WAYPOINT_SIGMA] * (size - len(fixed)))
        self._lidar_range = float(env.observation_space["lidar"].high[0, 0])
        self.rng = np.random.default_rng()
        self._failed_until = dict.fromkeys(MODALITIES, -1.0)
        self._time = 0.0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.rng = np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(b"noise")]))
        self._failed_until = dict.fromkeys(MODALITIES, -1.0)
        self._time = 0.0
        obs, info = self.env.reset(seed=seed, options=options)
        self.config = self.env.unwrapped.scenario.noise  # the episode's, once the env has reset
        return self.observation(obs), info

    def step(self, action):
        self._time += self.policy_dt
        return super().step(action)

    def observation(self, obs: dict) -> dict:
        if not self.config.active:
            return obs
        out = dict(obs)
        for m in MODALITIES:
            if self._blank(m):
                out[m] = np.zeros_like(obs[m])
            elif getattr(self.config.level, m) > 0:
                out[m] = getattr(self, f"_noisy_{m}")(obs[m], getattr(self.config.level, m))
        return out

    def _blank(self, m: str) -> bool:
        rate = getattr(self.config.failure_rate, m)
        if rate > 0 and self._time >= self._failed_until[m] and self.rng.random() < rate * self.policy_dt:
            self._failed_until[m] = self._time + self.config.failure_duration
        failed = self._time < self._failed_until[m]
        dropout = getattr(self.config.dropout, m)
        return failed or (dropout > 0 and self.rng.random() < dropout)

    def _noisy_lidar(self, scan: np.ndarray, level: float) -> np.ndarray:
        r = np.linalg.norm(scan[:, :2], axis=1)
        angles = headings(scan[:, :2])
        noisy = np.clip(r + self.rng.normal(0.0, LIDAR_SIGMA * level, len(r)), 0.0, self._lidar_range)
        return np.column_stack([noisy * np.cos(angles), noisy * np.sin(angles), scan[:, 2]]).astype(np.float32)

    def _noisy_camera(self, image: np.ndarray, level: float) -> np.ndarray:
        noisy = image + self.rng.normal(0.0, CAMERA_SIGMA * level, image.shape)
        return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)

    def _noisy_telemetry(self, telemetry: np.ndarray, level: float) -> np.ndarray:
        return (telemetry + self.rng.normal(0.0, 1.0, telemetry.shape) * self._telemetry_sigma * level).astype(
            np.float32
        )
