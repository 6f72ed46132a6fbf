"""Cross-town fine-tuning (the paper's Eq. 12): a prioritized replay buffer and the PPO loss over its samples.

``theta <- theta - alpha * grad E_{(s, a, r, s') ~ B_replay}[L_total(theta)]``: B_replay holds transitions
collected in the new town, each with what ppo-gnn's loss needs (the raw action and its log-probability
under the collecting policy, the GAE advantage and lambda-return, the auxiliary labels when the agent has
auxiliary heads). Transitions are drawn in proportion to ``priority^alpha`` (Schaul et al., 2016,
proportional prioritization) and weighted in the loss by the importance weight
``(N * P(i))^-beta / max_j (N * P(j))^-beta``, which undoes the bias of the non-uniform draw.

The paper keeps "samples from difficult learning or erroneous prediction situations": a transition's
priority is its TD(lambda) error |return - V(s)| (the critic's erroneous prediction; at collection, the
absolute GAE advantage) plus ``epsilon``, times ``failure_weight`` when its episode ended in a failure
(a collision, leaving the road or the route). Sampled transitions get their priority refreshed with the
critic's new value after each update.

Any agent built on ppo-gnn's learner (ppo-gnn, sota-drl, plugins subclassing it) can be fine-tuned.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from urbanexp.agents.base import Agent, Rollout, index_observations
from urbanexp.agents.networks import to_tensors
from urbanexp.agents.ppo_gnn import PPOGNNAgent
from urbanexp.platform.config import require
from urbanexp.platform.errors import ConfigError


@dataclass(frozen=True)
class AdaptConfig:
    """How a policy is monitored and fine-tuned in a new town (steps are env steps over all workers)."""

    window: int = 10  # episodes of the sliding window over which success is monitored
    threshold: float = 0.7  # window success share below which fine-tuning runs
    budget: int = 20_000  # new-town env steps (monitoring and collection), in whole rounds: the last may overshoot
    rollout_steps: int = 128  # steps per env slot per round of collection
    updates: int = 32  # minibatch updates from the buffer per round, once triggered
    minibatch_size: int = 64
    capacity: int = 8192  # transitions the buffer holds, the oldest go first (about 15 kB each with the camera)
    alpha: float = 0.6  # priority exponent (0: uniform draws)
    beta: float = 0.4  # importance-weight exponent (1: fully corrects the draw's bias)
    epsilon: float = 1e-3  # priority floor, so that no transition is never drawn
    failure_weight: float = 2.0  # priority multiplier for transitions of failed episodes

    def validate(self, where: str) -> None:
        require(self.window >= 1 and 0.0 < self.threshold <= 1.0, where, "window must be >= 1, threshold in (0, 1]")
        require(
            min(self.budget, self.rollout_steps, self.updates, self.minibatch_size, self.capacity) >= 1,
            where,
            "budget, rollout_steps, updates, minibatch_size and capacity must be >= 1",
        )
        require(self.alpha >= 0 and 0 <= self.beta <= 1, where, "alpha must be >= 0 and beta in [0, 1]")
        require(self.epsilon > 0 and self.failure_weight >= 1, where, "epsilon must be > 0, failure_weight >= 1")


class PrioritizedReplay:
    """A ring buffer of transitions (nested dicts of arrays, one row each) drawn by priority."""

    def __init__(self, capacity: int, alpha: float) -> None:
        self.capacity, self.alpha = capacity, alpha
        self.data: dict[str, Any] | None = None
        self.priorities = np.zeros(capacity)
        self.size = 0
        self._next = 0

    def __len__(self) -> int:
        return self.size

    def add(self, items: dict[str, Any], priorities: np.ndarray) -> None:
        """Append ``len(priorities)`` transitions (each leaf of ``items`` an (n, ...) array)."""
        n = len(priorities)
        if self.data is None:
            self.data = _map(items, lambda a: np.zeros((self.capacity, *a.shape[1:]), dtype=a.dtype))
        slots = (self._next + np.arange(n)) % self.capacity
        _assign(self.data, items, slots)
        self.priorities[slots] = priorities
        self._next = int((self._next + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def probabilities(self) -> np.ndarray:
        """P(i) = p_i^alpha / sum_j p_j^alpha over the transitions held."""
        p = self.priorities[: self.size] ** self.alpha
        return p / p.sum()

    def sample(self, count: int, rng: np.random.Generator, beta: float) -> tuple[np.ndarray, np.ndarray]:
        """``count`` indices drawn with replacement by P(i), and their importance weights (max 1)."""
        probabilities = self.probabilities()
        index = rng.choice(self.size, size=count, p=probabilities)
        weights = (self.size * probabilities[index]) ** -beta
        return index, weights / (self.size * probabilities.min()) ** -beta

    def items(self, index: np.ndarray) -> dict[str, Any]:
        return index_observations(self.data, index)

    def update(self, index: np.ndarray, priorities: np.ndarray) -> None:
        self.priorities[index] = priorities


def fine_tunable(cls: type[Agent]) -> bool:
    """Whether agents of ``cls`` learn with ppo-gnn's learner, whose loss ``fine_tune`` applies."""
    return issubclass(cls, PPOGNNAgent)


def require_fine_tunable(agent: Agent, where: str) -> PPOGNNAgent:
    if not fine_tunable(type(agent)):
        raise ConfigError(
            f"{where}: agent '{agent.name}' cannot be fine-tuned with the PPO loss; adapt a policy trained by "
            "ppo-gnn, sota-drl or another agent built on ppo-gnn's learner"
        )
    return agent


def failed_steps(dones: np.ndarray, failures: list[list[bool]]) -> np.ndarray:
    """(T, N) True on every step of an episode that ended in a failure within the rollout.

    ``failures[n]`` says, for each episode that ended in slot n during the rollout, in order, whether it failed.
    """
    out = np.zeros(dones.shape, dtype=bool)
    for n in range(dones.shape[1]):
        start = 0
        for t, failed in zip(np.flatnonzero(dones[:, n]), failures[n], strict=True):
            out[start : t + 1, n] = failed
            start = t + 1
    return out


def replay_items(
    agent: PPOGNNAgent, rollout: Rollout, failed: np.ndarray, config: AdaptConfig
) -> tuple[dict[str, Any], np.ndarray]:
    """The rollout's transitions as buffer rows (observations and loss inputs) and their priorities."""
    advantages, returns, _, dones = agent.advantages(rollout)
    total = rollout.steps
    flat = lambda a: a.reshape(total, *a.shape[2:])  # noqa: E731
    labels = agent._aux_labels(rollout, dones) if agent.model.aux is not None else {}
    arrays = {
        "raw": rollout.extras["raw_action"],
        "logp": rollout.extras["log_prob"],
        "adv": advantages,
        "ret": returns,
        "failed": failed.astype(np.float64),
        **labels,
    }
    items = {"obs": _map(rollout.observations, flat), **{k: flat(np.asarray(v)) for k, v in arrays.items()}}
    return items, priority(np.abs(items["adv"]), items["failed"], config)


def priority(error: np.ndarray, failed: np.ndarray, config: AdaptConfig) -> np.ndarray:
    return (error + config.epsilon) * np.where(failed > 0.5, config.failure_weight, 1.0)


def fine_tune(
    agent: PPOGNNAgent, buffer: PrioritizedReplay, config: AdaptConfig, rng: np.random.Generator
) -> dict[str, float]:
    """``config.updates`` PPO minibatch updates on transitions drawn by priority, importance-weighted."""
    stats: dict[str, list[float]] = {}
    for _ in range(config.updates):
        index, weights = buffer.sample(config.minibatch_size, rng, config.beta)
        rows = buffer.items(index)
        obs = to_tensors(rows.pop("obs"), agent.device)
        mb = {k: torch.as_tensor(v, dtype=torch.float32, device=agent.device) for k, v in rows.items()}
        mb["weight"] = torch.as_tensor(weights, dtype=torch.float32, device=agent.device)
        terms = agent._loss(obs, mb)
        agent.optimizer.zero_grad()
        terms["loss"].backward()
        nn.utils.clip_grad_norm_(agent.model.parameters(), agent.config.max_grad_norm)
        agent.optimizer.step()
        with torch.no_grad():
            value = agent.model(obs)[1].cpu().numpy()
        buffer.update(index, priority(np.abs(rows["ret"] - value), rows["failed"], config))
        for k, v in terms.items():
            stats.setdefault(k, []).append(float(v.detach()))
        stats.setdefault("importance_weight", []).append(float(weights.mean()))
    agent.weights_stepped()
    return {f"adapt/{k}": float(np.mean(v)) for k, v in stats.items()}


def _map(tree: dict, fn) -> dict:
    return {k: _map(v, fn) if isinstance(v, dict) else fn(v) for k, v in tree.items()}


def _assign(target: dict, source: dict, slots: np.ndarray) -> None:
    for k, v in source.items():
        if isinstance(v, dict):
            _assign(target[k], v, slots)
        else:
            target[k][slots] = v
