"""Two learners as a third party would write them: one standalone, one subclassing the built-in ppo-gnn."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from urbanexp.agents import ActResult, Agent, Rollout
from urbanexp.agents.ppo_gnn import PPOConfig, PPOGNNAgent


@dataclass(frozen=True)
class MeanConfig:
    learning_rate: float = 0.1
    noise: float = 0.3  # std of the exploration noise on the [-1, 1] actions


class MeanLearner(Agent):
    """One action for every observation, nudged towards the actions that were followed by high rewards."""

    config_class = MeanConfig
    trainable = True

    def __init__(self, observation_space, action_space, config: MeanConfig, seed: int = 0) -> None:
        super().__init__(observation_space, action_space, config, seed)
        self.mean = np.zeros(action_space.shape, dtype=np.float32)
        self.updates = 0  # how many rollouts it learned from, kept in its checkpoint
        self._rng = np.random.default_rng(seed)

    def act(self, observations: dict, deterministic: bool = False) -> ActResult:
        rows = len(_first_array(observations))
        actions = np.repeat(self.mean[None], rows, axis=0)
        if not deterministic:
            actions = actions + self._rng.normal(0.0, self.config.noise, actions.shape)
        return ActResult(np.clip(actions, -1.0, 1.0).astype(np.float32))

    def learn(self, rollout: Rollout) -> dict[str, float]:
        centred = rollout.rewards - rollout.rewards.mean()
        objective = (centred[..., None] * (rollout.actions - self.mean)).mean(axis=(0, 1))
        self.mean = np.clip(self.mean + self.config.learning_rate * objective, -1.0, 1.0).astype(np.float32)
        self.updates += 1
        return {
            "losses/loss_objective": float(-objective.sum()),
            "losses/loss_critic": float(np.var(rollout.rewards)),
            "losses/kl_approx": 0.0,
        }

    def get_weights(self) -> dict:
        return {"mean": self.mean.copy()}

    def set_weights(self, weights: dict) -> None:
        self.mean = np.asarray(weights["mean"], dtype=np.float32).copy()

    def state(self) -> dict:
        # A checkpoint holds tensors and plain data only (read with weights_only=True): the array as a list.
        return {"mean": self.mean.tolist(), "updates": self.updates}

    def load_state(self, state: dict) -> None:
        self.set_weights(state)
        self.updates = state["updates"]


@dataclass(frozen=True)
class CappedPPOConfig(PPOConfig):
    action_cap: float = 0.5  # |action| <= action_cap, so this is not ppo-gnn under another name


class CappedPPO(PPOGNNAgent):
    """ppo-gnn whose actions are capped at ``action_cap``; its config has a key ppo-gnn's lacks."""

    config_class = CappedPPOConfig

    def act(self, observations: dict, deterministic: bool = False) -> ActResult:
        result = super().act(observations, deterministic)
        result.actions = np.clip(result.actions, -self.config.action_cap, self.config.action_cap)
        return result


def _first_array(observations: dict):
    value = next(iter(observations.values()))
    return _first_array(value) if isinstance(value, dict) else value
