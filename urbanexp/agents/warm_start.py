"""A warm start of an actor-critic (``ppo-gnn`` and the agents built on it) from an expert's demonstrations.

Before online training, a train job that names demonstrations (``demos_from`` or ``demos_dir``) fits the
actor-critic to them for ``warm_start_epochs`` passes, each pass fitting the two parts below in turn:

1. **Actor**: the encoder and the actor head, by the mean squared error between the policy's mean action and
   the expert's action (both in the env's [-1, 1] box: the deterministic policy is the clipped mean), on the
   episodes that reached the goal without a collision (the ``success`` filter, as ``bc`` learns from).
2. **Critic**: the critic head (and the critic's own encoder, with ``separate_critic``) on the frozen actor
   features, by half the squared error to each step's discounted return in its demonstration episode, on
   every episode: the expert's values, a start for the critic that beats a random one while PPO takes over.

The action std (``log_std``) is not touched: PPO explores around the cloned mean with ``init_log_std``. The
Adam state of these fits is dropped; PPO's optimizer starts fresh. Behaviour cloning, so the warm-started
policy starts where the expert drives, then learns from its own driving as any ppo-gnn does. With
``demo_loss_coef`` the cloned samples stay on the agent (``agent.demos``) for a decaying behaviour-cloning term
in PPO's loss (DAPG); a resumed job reloads them without fitting again (``attach_demos``).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from torch import nn

from urbanexp.agents.imitation import batch_of, demo_batch, train_epoch
from urbanexp.agents.networks import adam
from urbanexp.platform.config import require
from urbanexp.platform.demos import open_demos, read_episodes, select_episodes
from urbanexp.platform.observations import leaf_spaces


def discounted_returns(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """G_t = r_t + γ G_{t+1} over one episode, with G_T = 0 (a time limit is not bootstrapped)."""
    out = np.zeros(len(rewards), dtype=np.float64)
    running = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        running = rewards[t] + gamma * running
        out[t] = running
    return out


def warm_start(
    agent,
    folder: str | Path,
    log: Callable[[dict[str, float], int], None] | None = None,
) -> dict[str, float]:
    """Fit ``agent.model`` (an ActorCritic) to the demonstrations at ``folder`` in the passes above, with the
    agent's ``warm_start_*`` settings; ``log(metrics, epoch)`` after each epoch. Returns what the run records."""
    cfg = agent.config
    kept, total = kept_demos(agent, folder)
    episodes = list(read_episodes(folder, list(range(total))))  # read once: the kept ones are among them
    actor_batch = batch_of(episodes[i] for i in kept)
    critic_batch = batch_of(episodes)
    returns = np.concatenate([discounted_returns(e.rewards, cfg.gamma) for e in episodes])
    model: nn.Module = agent.model
    generator = torch.Generator().manual_seed(agent.seed)
    size = cfg.warm_start_batch_size

    actor_params = [*model.encoder.parameters(), *model.actor.parameters()]
    actor_opt = adam(actor_params, cfg.warm_start_learning_rate)

    def actor_loss(obs: dict, mb: np.ndarray) -> torch.Tensor:
        target = torch.as_tensor(actor_batch.actions[mb], device=agent.device)
        return (model.actor(model.encoder(obs)) - target).pow(2).mean()

    critic_params = [*model.critic.parameters()]
    if model.critic_encoder is not None:
        critic_params += [*model.critic_encoder.parameters()]
    critic_opt = adam(critic_params, cfg.warm_start_learning_rate)
    targets = torch.as_tensor(returns, dtype=torch.float32, device=agent.device)

    def critic_loss(obs: dict, mb: np.ndarray) -> torch.Tensor:
        with torch.no_grad():
            features = model.encoder(obs)
        return 0.5 * (model.heads(features, obs)[1] - targets[mb]).pow(2).mean()

    model.train()
    losses = {}
    for epoch in range(cfg.warm_start_epochs):
        losses["warm_start/actor_mse"] = train_epoch(actor_batch, actor_loss, actor_opt, size, generator, agent.device)
        losses["warm_start/critic_loss"] = train_epoch(
            critic_batch, critic_loss, critic_opt, size, generator, agent.device
        )
        if log is not None:
            log(dict(losses), epoch)
    if cfg.demo_loss_coef > 0:
        agent.demos = actor_batch  # kept for the behaviour-cloning term during PPO (``demo_loss_coef``)
    return {
        "warm_start/episodes": total,
        "warm_start/episodes_kept": len(kept),
        "warm_start/actor_samples": len(actor_batch),
        "warm_start/critic_samples": len(critic_batch),
        **losses,
    }


def attach_demos(agent, folder: str | Path) -> None:
    """Keep the actor's demonstration samples at ``folder`` on ``agent.demos`` without fitting (a resumed job
    whose warm start is done), where its ``demo_loss_coef`` uses them."""
    if agent.config.demo_loss_coef > 0:
        kept, _ = kept_demos(agent, folder)
        agent.demos = demo_batch(folder, kept)


def kept_demos(agent, folder: str | Path) -> tuple[list[int], int]:
    """The indices of the demonstrations at ``folder`` that clone the actor (the ``success`` filter) and their
    count, after checking that they were recorded with this agent's observations and actions."""
    storage = open_demos(folder)
    recorded, expected = _shapes(storage.observation_space), _shapes(agent.observation_space)
    differ = sorted(k for k in recorded.keys() | expected.keys() if recorded.get(k) != expected.get(k))
    require(
        not differ and storage.action_space.shape == agent.action_space.shape,
        f"demos '{folder}'",
        f"recorded with other observations or actions than this job's scenario gives ({', '.join(differ) or 'action'} "
        "differ); collect them on the train job's scenario",
    )
    kept, total = select_episodes(folder, "success")
    require(kept, f"demos '{folder}'", "no episode reached the goal without a collision; collect more episodes")
    return kept, total


def _shapes(space) -> dict[str, tuple[int, ...]]:
    """Every array of a (nested) Dict space by its key (``leaf_spaces``), with its shape."""
    return {key: tuple(sub.shape) for key, sub in leaf_spaces(space).items()}
