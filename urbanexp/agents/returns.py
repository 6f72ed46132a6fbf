"""PPO's returns: the running return scale, the timeout bootstrap and GAE, over time-major (T, N) arrays."""

from __future__ import annotations

import numpy as np


class ReturnScaler:
    """Running variance of each env slot's discounted return; rewards are divided by its standard deviation."""

    def __init__(self, gamma: float) -> None:
        self.gamma = gamma
        self.count, self.mean, self.var = 1e-4, 0.0, 1.0
        self.returns: np.ndarray | None = None  # (N,) the running discounted return per env slot

    def scale(self, rewards: np.ndarray, dones: np.ndarray) -> np.ndarray:
        """Time-major (T, N) rewards over the current standard deviation, after updating it with this rollout."""
        if self.returns is None or self.returns.shape != rewards.shape[1:]:
            self.returns = np.zeros(rewards.shape[1])
        seen = np.empty_like(rewards)
        for t in range(len(rewards)):
            self.returns = self.returns * self.gamma + rewards[t]
            seen[t] = self.returns
            self.returns = self.returns * (1.0 - dones[t])
        self._update(seen.ravel())
        return rewards / np.sqrt(self.var + 1e-8)

    def _update(self, x: np.ndarray) -> None:  # parallel Welford (Chan et al.)
        n, mean, var = len(x), float(x.mean()), float(x.var())
        total = self.count + n
        delta = mean - self.mean
        self.mean += delta * n / total
        self.var = (self.var * self.count + var * n + delta**2 * self.count * n / total) / total
        self.count = total

    def state(self) -> dict:
        return {"count": self.count, "mean": self.mean, "var": self.var}

    def load_state(self, state: dict) -> None:
        self.count, self.mean, self.var = state["count"], state["mean"], state["var"]


def bootstrap_timeouts(rewards: np.ndarray, final_values: dict[tuple[int, int], float], gamma: float) -> np.ndarray:
    """Rewards (T, N) with ``gamma * V(final observation)`` added where an episode was truncated at (t, n).

    GAE treats every done as terminal; adding the discounted value of the observation the time limit
    cut off makes a truncation bootstrap instead, as if the episode had gone on.
    """
    out = rewards.astype(np.float64).copy()
    for (t, n), value in final_values.items():
        out[t, n] += gamma * value
    return out


def gae(
    rewards: np.ndarray, values: np.ndarray, dones: np.ndarray, last_values: np.ndarray, gamma: float, lam: float
) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimates and returns over time-major (T, N) arrays."""
    advantages = np.zeros_like(rewards)
    next_adv = np.zeros(rewards.shape[1])
    next_value = last_values
    for t in reversed(range(len(rewards))):
        alive = 1.0 - dones[t]
        delta = rewards[t] + gamma * next_value * alive - values[t]
        next_adv = delta + gamma * lam * alive * next_adv
        advantages[t] = next_adv
        next_value = values[t]
    return advantages, advantages + values
