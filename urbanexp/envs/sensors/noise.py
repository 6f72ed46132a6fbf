"""Sensor noise (the paper's Eq. 11: o + ε, ε ~ N(0, σ²)), dropout and failures, per modality.

Applied after the sensors, so training can augment and evaluation can stress with separate configs
(a suite's evaluation job may set its own ``noise``). A blank modality is all zeros, and the ``valid``
observation this wrapper adds (the schema's VALIDITY_FLAGS, 1.0 or 0.0 per modality) says so: zeros
alone would read as "every ray hits at 0 m".
"""

from __future__ import annotations

import zlib

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from urbanexp.envs.config import NoiseConfig
from urbanexp.platform import observations as schema
from urbanexp.platform.geometry import headings

LIDAR_SIGMA = 0.15  # [m] of range per noise level
CAMERA_SIGMA = 6.0  # [0-255 intensity] per noise level; telemetry's σ per field is the schema's Field.sigma
MODALITIES = schema.VALIDITY_FLAGS  # the modalities that take noise, dropout and failures


class NoisyObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Adds ``valid`` (one flag per VALIDITY_FLAGS) and reads the episode's noise config (``scenario.noise``)
    at every reset."""

    def __init__(self, env: gym.Env, policy_dt: float) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, policy_dt=policy_dt)
        gym.ObservationWrapper.__init__(self, env)
        self.config: NoiseConfig = env.unwrapped.scenario.noise
        self.policy_dt = policy_dt
        self._telemetry_sigma = schema.telemetry_layout_for(env.observation_space["telemetry"].shape[0]).sigmas
        flags = len(schema.VALIDITY_FLAGS)
        self.observation_space = spaces.Dict(
            {**env.observation_space.spaces, "valid": spaces.Box(0.0, 1.0, (flags,), dtype=np.float32)}
        )
        self._lidar = schema.lidar_layout().check_size(env.observation_space["lidar"].shape[-1])
        self._lidar_range = float(env.observation_space["lidar"].high[0, self._lidar.index("x")])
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
        valid = np.ones(len(MODALITIES), dtype=np.float32)
        out = {**obs, "valid": valid}
        if not self.config.active:
            return out
        for i, m in enumerate(MODALITIES):
            if self._blank(m):
                out[m] = np.zeros_like(obs[m])
                valid[i] = 0.0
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
        xy = self._lidar.indices(("x", "y"))
        r = np.linalg.norm(scan[:, xy], axis=1)
        angles = headings(scan[:, xy])
        noisy = np.clip(r + self.rng.normal(0.0, LIDAR_SIGMA * level, len(r)), 0.0, self._lidar_range)
        out = scan.copy()
        out[:, xy] = np.column_stack([noisy * np.cos(angles), noisy * np.sin(angles)])
        return out

    def _noisy_camera(self, image: np.ndarray, level: float) -> np.ndarray:
        noisy = image + self.rng.normal(0.0, CAMERA_SIGMA * level, image.shape)
        return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)

    def _noisy_telemetry(self, telemetry: np.ndarray, level: float) -> np.ndarray:
        return (telemetry + self.rng.normal(0.0, 1.0, telemetry.shape) * self._telemetry_sigma * level).astype(
            np.float32
        )
