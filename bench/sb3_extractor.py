"""ppo-gnn's network inside Stable-Baselines3, so the training bench times the same network on both sides.

SB3 takes no nested ``Dict`` observations and hands uint8 images channel-first; urbanexp's public
``FlattenGraph`` wrapper (urbanexp/envs/wrappers.py) lifts the nested spaces (the scene graph) to
``graph/nodes``-style top-level keys, and ``UrbanexpExtractor`` undoes both before calling urbanexp's
``MultimodalEncoder``. ``sb3_policy_kwargs`` sizes SB3's heads like
ppo-gnn's (the same hidden sizes, ReLU, initial log-std, shared encoder).
"""

from __future__ import annotations

import os
import tempfile

import gymnasium as gym
import torch
from stable_baselines3.common.preprocessing import is_image_space, is_image_space_channels_first
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from urbanexp.agents.networks import MultimodalEncoder
from urbanexp.agents.ppo_gnn import PPOConfig
from urbanexp.platform.observations import nest_leaves

# SB3 makes a new empty tempdir/SB3-<date and time> folder for every learn() without a log folder: one shared one.
os.environ.setdefault("SB3_LOGDIR", os.path.join(tempfile.gettempdir(), "urbanexp-sb3-logs"))


def _transposed_images(space: gym.spaces.Dict) -> set[str]:
    """The keys SB3's VecTransposeImage turned channel-first (uint8 images in [0, 255])."""
    return {k for k, s in space.spaces.items() if is_image_space(s) and is_image_space_channels_first(s)}


def _channels_last(space: gym.spaces.Box) -> gym.spaces.Box:
    return gym.spaces.Box(
        space.low.transpose(1, 2, 0), space.high.transpose(1, 2, 0), dtype=space.dtype
    )  # (C, H, W) → (H, W, C)


class UrbanexpExtractor(BaseFeaturesExtractor):
    """urbanexp's ``MultimodalEncoder`` (camera CNN, LiDAR circular conv, telemetry MLP, scene-graph GNN)."""

    def __init__(self, observation_space: gym.spaces.Dict, use_graph: bool = True) -> None:
        self.images = _transposed_images(observation_space)
        spaces = {k: _channels_last(s) if k in self.images else s for k, s in observation_space.spaces.items()}
        nested = nest_leaves(spaces)
        nested = gym.spaces.Dict({k: gym.spaces.Dict(v) if isinstance(v, dict) else v for k, v in nested.items()})
        encoder = MultimodalEncoder(nested, use_graph=use_graph)
        super().__init__(observation_space, encoder.out_features)
        self.encoder = encoder

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        obs = {k: v.permute(0, 2, 3, 1) if k in self.images else v for k, v in observations.items()}
        return self.encoder(nest_leaves(obs))


def sb3_policy_kwargs(config: PPOConfig) -> dict:
    """``policy_kwargs`` for SB3's ``MultiInputPolicy`` that build ppo-gnn's actor-critic."""
    heads = list(config.head_sizes)
    return {
        "features_extractor_class": UrbanexpExtractor,
        "features_extractor_kwargs": {"use_graph": config.use_graph},
        "share_features_extractor": True,  # ppo-gnn's actor and critic read one encoder
        "net_arch": {"pi": heads, "vf": heads},
        "activation_fn": nn.ReLU,
        "log_std_init": config.init_log_std,
        "normalize_images": False,  # the camera encoder divides by 255 itself
        "ortho_init": False,  # keep the encoder's torch-default initialisation, as in ppo-gnn
    }


def sb3_ppo_kwargs(config: PPOConfig) -> dict:
    """SB3 ``PPO`` hyperparameters equal to ppo-gnn's."""
    return {
        "batch_size": config.minibatch_size,
        "n_epochs": config.epochs,
        # SB3 calls a schedule with the share of training left, counted after each rollout (see DIFFERENCES)
        "learning_rate": (lambda left: config.learning_rate * left)
        if config.learning_rate_schedule == "linear"
        else config.learning_rate,
        "gamma": config.gamma,
        "gae_lambda": config.gae_lambda,
        "clip_range": config.clip_range,
        "vf_coef": config.value_coef,
        "ent_coef": config.entropy_coef,
        "max_grad_norm": config.max_grad_norm,
        "target_kl": config.target_kl,
    }


# What still differs between the two PPO runs of the bench, printed with its result. The update itself does not:
# tests/agents/test_ppo_vs_sb3.py gives both the same weights and rollout and gets the same parameters back.
DIFFERENCES = (
    "a linear learning_rate_schedule: SB3 counts the rollout just collected as learned, so its rate is one "
    "rollout lower than ppo-gnn's at every update",
    "return normalization and the auxiliary heads: ppo-gnn's defaults, not in SB3",
    "the critic's loss: ppo-gnn value_coef x 1/2 MSE (CleanRL's form), SB3 vf_coef x MSE, with the same coefficient",
    "rollout and buffer code: ppo-gnn's RolloutLoop, SB3's DummyVecEnv and DictRolloutBuffer "
    "(which also transposes the camera to channel-first and back)",
    "initialisation of the actor's output layer (ppo-gnn: PPOConfig.actor_output_gain; SB3 here: torch default)",
)
