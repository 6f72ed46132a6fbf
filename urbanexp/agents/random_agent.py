"""``random``: uniform actions in [-1, 1]; the floor every learner must clear."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from urbanexp.agents.base import ActResult, Agent
from urbanexp.agents.registry import register_agent


@dataclass(frozen=True)
class RandomConfig:
    pass


@register_agent("random")
class RandomAgent(Agent):
    config_class = RandomConfig
    summary = "Uniform random actions: the floor every agent must beat"

    def __init__(self, observation_space, action_space, config: RandomConfig, seed: int = 0) -> None:
        super().__init__(observation_space, action_space, config, seed)
        self._rng = np.random.default_rng(seed)

    def act(self, observations: dict, deterministic: bool = False) -> ActResult:
        n = len(observations["telemetry"])
        return ActResult(self._rng.uniform(-1.0, 1.0, (n, *self.action_space.shape)).astype(np.float32))
