"""The shared shape of a sensor wrapper: add one key to the Dict observation."""

from __future__ import annotations

import gymnasium as gym
from gymnasium import spaces

from urbanexp.envs.scene import Scene


class AddObservationKey(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Adds ``key`` with ``space``; subclasses implement ``measure(scene)``."""

    key: str

    def __init__(self, env: gym.Env, space: spaces.Space, **recorded) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, **recorded)
        gym.ObservationWrapper.__init__(self, env)
        if not isinstance(env.observation_space, spaces.Dict):
            raise TypeError(f"{type(self).__name__} needs a Dict observation space, got {env.observation_space}")
        self.observation_space = spaces.Dict({**env.observation_space.spaces, self.key: space})

    def observation(self, observation: dict) -> dict:
        return {**observation, self.key: self.measure(self.env.unwrapped.scene())}

    def measure(self, scene: Scene):
        raise NotImplementedError
