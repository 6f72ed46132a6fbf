"""The paper's auxiliary objectives as extra heads on the shared encoder, with their labels from rollouts.

- **Collision within k steps**: a logit per step; the label is 1 where the ego crashes within the next
  ``horizon`` policy steps of the same episode (from the env's per-step ``info["crashed"]``). Binary
  cross-entropy.
- **The nearest vehicles' next positions**: for each node slot after the ego's, the (x, y) it holds at the
  next policy step, as the next observation's graph shows it (ego frame of that step, scaled as the schema
  scales positions). Only slots that hold a vehicle at both steps, within one episode, count. Slots are
  matched by position in the graph, which orders vehicles by distance, so a slot may hold another vehicle
  when two swap places: the label is then a little noisy. Mean squared error.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from urbanexp.agents.networks import mlp
from urbanexp.platform import observations as schema

INFO_KEYS = ("crashed",)  # what the rollout loop must record per step for the labels


class AuxiliaryHeads(nn.Module):
    def __init__(self, features: int, slots: int) -> None:
        """``slots``: the graph's node slots after the ego's."""
        super().__init__()
        self.slots = slots
        self.collision = nn.Sequential(mlp([features, 64]), nn.Linear(64, 1))
        self.motion = nn.Sequential(mlp([features, 128]), nn.Linear(128, 2 * slots))

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(collision logits (B,), next positions (B, slots, 2), scaled)."""
        return self.collision(features).squeeze(-1), self.motion(features).view(-1, self.slots, 2)


def collision_within(crashed: np.ndarray, dones: np.ndarray, horizon: int) -> np.ndarray:
    """(T, N) 1.0 where a crash happens at this step or within the next ``horizon - 1`` steps of the episode."""
    label = np.zeros(crashed.shape, dtype=np.float32)
    steps_to_crash = np.full(crashed.shape[1], np.inf)
    for t in reversed(range(len(crashed))):
        steps_to_crash = np.where(dones[t] > 0, np.inf, steps_to_crash + 1)  # an episode ends at t: reset
        steps_to_crash = np.where(crashed[t] > 0, 0.0, steps_to_crash)
        label[t] = steps_to_crash < horizon
    return label


def next_positions(nodes: np.ndarray, last_nodes: np.ndarray, dones: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Targets (T, N, M-1, 2) and mask (T, N, M-1) for the next-position head, over the slots after the ego.

    ``nodes`` is the rollout's (T, N, M, F) graph nodes, ``last_nodes`` the (N, M, F) nodes after its last
    step, ``dones`` (T, N). A slot counts where it holds a vehicle at t and at t+1 and the episode goes on.
    """
    layout = schema.node_layout()
    xy = layout.indices(("x", "y"))
    is_vehicle = layout.index("is_vehicle")
    others = [i for i in range(nodes.shape[2]) if i != schema.EGO_NODE]
    following = np.concatenate([nodes[1:], last_nodes[None]], axis=0)[:, :, others]
    nodes = nodes[:, :, others]
    scale = np.array([layout.scales[i] for i in xy], dtype=np.float32)
    targets = following[..., xy] * scale
    mask = (nodes[..., is_vehicle] > 0.5) & (following[..., is_vehicle] > 0.5) & (dones[..., None] < 0.5)
    return targets.astype(np.float32), mask.astype(np.float32)


def auxiliary_losses(
    heads: AuxiliaryHeads,
    features: torch.Tensor,
    collision_label: torch.Tensor,
    motion_target: torch.Tensor,
    motion_mask: torch.Tensor,
) -> dict[str, torch.Tensor]:
    """Named losses of both heads on a minibatch."""
    logits, motion = heads(features)
    collision = nn.functional.binary_cross_entropy_with_logits(logits, collision_label)
    error = ((motion - motion_target) ** 2).sum(-1) * motion_mask
    return {"loss_aux_collision": collision, "loss_aux_motion": error.sum() / motion_mask.sum().clamp(min=1)}
