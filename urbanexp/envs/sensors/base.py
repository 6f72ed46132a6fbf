"""The shared shape of a sensor wrapper: add one key to the Dict observation."""

from __future__ import annotations

import zlib

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from urbanexp.envs.episode.scene import Scene


class AddObservationKey(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Adds ``key`` with ``space``; subclasses implement ``measure(scene)``."""

    key: str

    def __init__(self, env: gym.Env, space: spaces.Space, **recorded) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, **recorded)
        gym.ObservationWrapper.__init__(self, env)
        if not isinstance(env.observation_space, spaces.Dict):
            raise TypeError(f"{type(self).__name__} needs a Dict observation space, got {env.observation_space}")
        self.observation_space = spaces.Dict({**env.observation_space.spaces, self.key: space})
        self.rng = np.random.default_rng()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        # A stream of its own per sensor, from the episode seed: sensor noise never shifts the traffic's RNG.
        if seed is not None:
            self.rng = np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(self.key.encode())]))
        return super().reset(seed=seed, options=options)

    def observation(self, observation: dict) -> dict:
        return {**observation, self.key: self.measure(self.env.unwrapped.scene())}

    def measure(self, scene: Scene):
        raise NotImplementedError
