"""What the imitation baselines (``bc``, ``resnet-sl``) share: supervised training on demonstrations.

The loss is the mean squared error between tanh of the network's output and the expert's action, both
in the env's [-1, 1] box. MSE, not a Gaussian negative log-likelihood: the expert (A*) is deterministic,
so a learned variance could only shrink towards zero, which makes the likelihood unbounded below and
lets a few confidently fitted samples dominate the loss; the MSE minimiser is the conditional mean
action, which is what a deterministic ``act`` should return. The tanh keeps predictions inside the box
while the expert's saturated actions (full braking, full lock) stay reachable.

``fit`` splits the kept episodes (whole episodes, so validation never shares an episode with training)
into training and validation by the agent's seed, trains epoch by epoch, stops when the validation loss
has not improved for ``patience`` epochs, and restores the best epoch's weights (or keeps the last: ``keep``).
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import torch
from torch import nn

from urbanexp.agents.base import ActResult, Agent, Rollout, index_observations
from urbanexp.agents.networks import adam, load_adam_state, to_tensors, torch_device
from urbanexp.platform.config import require
from urbanexp.platform.demos import FILTERS, DemoEpisode, read_episodes, select_episodes

KEEP_WEIGHTS = ("best", "last")  # ImitationConfig.keep


@dataclass(frozen=True)
class ImitationConfig:
    learning_rate: float = 1e-3
    batch_size: int = 128  # samples per gradient step
    max_epochs: int = 30  # passes over the training episodes at most
    patience: int = 5  # epochs without a better validation loss before training stops
    keep: str = "best"
    """Which weights training ends with: ``best``, the epoch of the lowest validation loss (the default), or ``last``,
    the final epoch's (with ``patience`` >= ``max_epochs``: a fixed number of epochs, no early stopping). The
    validation loss need not track driving: resnet-sl's seeds 1 and 2 on baselines' demonstrations were best at
    epoch 1 and drove worst (docs/agents.md)."""
    validation_share: float = 0.2  # of the kept episodes, held out whole for the validation loss
    demo_filter: str = "success"
    """Which demonstrations train it: ``success`` (the default) keeps episodes that reached the goal without a
    collision, ``all`` keeps every one (platform/demos.py ``kept_by``)."""
    device: str = "auto"  # "auto" takes a GPU where one is visible, else the CPU

    def validate(self, where: str) -> None:
        require(self.learning_rate > 0, where, f"learning_rate must be positive, got {self.learning_rate}")
        require(self.batch_size >= 1 and self.max_epochs >= 1, where, "batch_size and max_epochs must be >= 1")
        require(self.patience >= 1, where, f"patience must be >= 1, got {self.patience}")
        require(0 <= self.validation_share < 1, where, "validation_share must be in [0, 1)")
        require(self.demo_filter in FILTERS, where, f"demo_filter must be one of {', '.join(FILTERS)}")
        require(self.keep in KEEP_WEIGHTS, where, f"keep must be one of {', '.join(KEEP_WEIGHTS)}, got {self.keep!r}")
        require(self.device in ("auto", "cpu", "cuda"), where, f"device must be auto, cpu or cuda, got {self.device!r}")


@dataclass
class DemoBatch:
    """Stacked (observation, expert action) pairs of some episodes."""

    observations: dict  # (N, ...) arrays
    actions: np.ndarray  # (N, A)

    def __len__(self) -> int:
        return len(self.actions)


def demo_batch(folder: str | Path, indices: list[int]) -> DemoBatch:
    """Every step of the episodes ``indices`` at ``folder`` (the observation each action was taken on)."""
    return batch_of(read_episodes(folder, indices))


def batch_of(episodes: Iterable[DemoEpisode]) -> DemoBatch:
    """Every step of ``episodes``, stacked (the observation each action was taken on)."""
    observations, actions = [], []
    for episode in episodes:
        steps = len(episode.actions)
        observations.append(index_observations(episode.observations, slice(0, steps)))
        actions.append(episode.actions)
    return DemoBatch(_concat(observations), np.concatenate(actions).astype(np.float32))


def _concat(parts: list[dict]) -> dict:
    first = parts[0]
    return {
        k: _concat([p[k] for p in parts]) if isinstance(first[k], dict) else np.concatenate([p[k] for p in parts])
        for k in first
    }


def train_epoch(
    batch: DemoBatch,
    loss_fn: Callable[[dict, np.ndarray], torch.Tensor],
    optimizer: torch.optim.Optimizer,
    batch_size: int,
    generator: torch.Generator,
    device,
) -> float:
    """One pass over ``batch`` in shuffled minibatches of ``batch_size``: ``loss_fn(observation tensors, indices)``,
    one optimizer step each; returns the mean loss per sample."""
    order = torch.randperm(len(batch), generator=generator).numpy()
    losses = []
    for start in range(0, len(batch), batch_size):
        mb = order[start : start + batch_size]
        loss = loss_fn(to_tensors(index_observations(batch.observations, mb), device), mb)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(float(loss.detach()) * len(mb))
    return float(np.sum(losses) / max(len(batch), 1))


class ImitationAgent(Agent):
    """A network from observations to an action, fitted to an expert's actions; subclasses give the network."""

    trainable = True
    learns_from_demos = True

    def __init__(self, observation_space, action_space, config: ImitationConfig, seed: int = 0) -> None:
        super().__init__(observation_space, action_space, config, seed)
        torch.manual_seed(seed)
        self.device = torch_device(config.device)
        self.model = self.build_model(observation_space, action_space.shape[0]).to(self.device)
        self._generator = torch.Generator().manual_seed(seed)

    @cached_property
    def optimizer(self) -> torch.optim.Adam:
        """Adam over the model's parameters, built on first use (see networks.adam)."""
        return adam(self.model.parameters(), self.config.learning_rate)

    @abc.abstractmethod
    def build_model(self, observation_space, action_dim: int) -> nn.Module:
        """A module from a dict of observation tensors to (B, action_dim) pre-tanh actions."""

    @torch.inference_mode()
    def act(self, observations: dict, deterministic: bool = True) -> ActResult:
        """The predicted expert action (always the mean: the policy has no noise of its own)."""
        self.model.eval()
        return ActResult(torch.tanh(self.model(to_tensors(observations, self.device))).cpu().numpy())

    def loss(self, observations: dict, actions: torch.Tensor) -> torch.Tensor:
        return (torch.tanh(self.model(observations)) - actions).pow(2).mean()

    def learn(self, rollout: Rollout) -> dict[str, float]:
        """One supervised pass over the rollout's actions as targets (an expert's rollout is a demonstration)."""
        observations = _map(rollout.observations, lambda a: a.reshape(rollout.steps, *a.shape[2:]))
        batch = DemoBatch(observations, rollout.actions.reshape(rollout.steps, -1).astype(np.float32))
        return {"losses/loss_imitation": self._train_epoch(batch)}

    def _train_epoch(self, batch: DemoBatch) -> float:
        self.model.train()

        def loss(obs: dict, mb: np.ndarray) -> torch.Tensor:
            return self.loss(obs, torch.as_tensor(batch.actions[mb], device=self.device))

        return train_epoch(batch, loss, self.optimizer, self.config.batch_size, self._generator, self.device)

    @torch.inference_mode()
    def evaluate_loss(self, batch: DemoBatch) -> float:
        """The mean loss over ``batch``, in evaluation mode (no weight change)."""
        self.model.eval()
        total = 0.0
        for start in range(0, len(batch), 4 * self.config.batch_size):
            mb = np.arange(start, min(start + 4 * self.config.batch_size, len(batch)))
            obs = to_tensors(index_observations(batch.observations, mb), self.device)
            total += float(self.loss(obs, torch.as_tensor(batch.actions[mb], device=self.device))) * len(mb)
        return total / max(len(batch), 1)

    def fit(self, folder: str | Path, log: Callable[[dict[str, float], int], None] | None = None) -> dict[str, float]:
        """Train on the demos at ``folder`` with early stopping; ``log(metrics, epoch)`` after each epoch.

        Returns what the run should record: episodes in all and kept by the filter, samples, best epoch and loss.
        """
        cfg = self.config
        kept, total = select_episodes(folder, cfg.demo_filter)
        require(kept, f"demos '{folder}'", f"no episode passes the demo filter {cfg.demo_filter!r}; collect more")
        order = np.random.default_rng(self.seed).permutation(kept).tolist()
        held = int(round(cfg.validation_share * len(order))) if len(order) > 1 else 0
        held = min(max(held, 1 if cfg.validation_share > 0 and len(order) > 1 else 0), len(order) - 1)
        train, validation = demo_batch(folder, sorted(order[held:])), None
        if held:
            validation = demo_batch(folder, sorted(order[:held]))
        best, best_epoch, best_state, stale = np.inf, -1, None, 0
        for epoch in range(cfg.max_epochs):
            train_loss = self._train_epoch(train)
            val_loss = self.evaluate_loss(validation) if validation is not None else train_loss
            if log is not None:
                log({"losses/loss_imitation": train_loss, "losses/validation_loss": val_loss}, epoch)
            if val_loss < best:
                best, best_epoch, stale = val_loss, epoch, 0
                best_state = {k: v.detach().clone() for k, v in self.model.state_dict().items()}
            else:
                stale += 1
                if stale >= cfg.patience:
                    break
        if best_state is not None and cfg.keep == "best":
            self.model.load_state_dict(best_state)
        return {
            "demos/episodes": total,
            "demos/episodes_kept": len(kept),
            "demos/train_samples": len(train),
            "demos/validation_samples": len(validation) if validation is not None else 0,
            "train/best_epoch": best_epoch,
            "train/epochs_run": epoch + 1,
            "train/best_validation_loss": float(best),
        }

    def get_weights(self) -> dict:
        return {k: v.detach().cpu() for k, v in self.model.state_dict().items()}

    def set_weights(self, weights: dict) -> None:
        self.model.load_state_dict(weights)

    def state(self) -> dict:
        return {"model": self.get_weights(), "optimizer": self.optimizer.state_dict()}

    def load_state(self, state: dict) -> None:
        self.set_weights(state["model"])
        load_adam_state(self.optimizer, state["optimizer"])


def _map(obs: dict, fn) -> dict:
    return {k: _map(v, fn) if isinstance(v, dict) else fn(v) for k, v in obs.items()}
