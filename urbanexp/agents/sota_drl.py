"""``sota-drl``: PPO with ego-attention over the surrounding road users (Leurent & Mercat, 2019).

The paper's "latest DRL planner" baseline. We take the social-attention agent of Leurent & Mercat,
"Social Attention for Autonomous Decision-Making in Dense Traffic" (NeurIPS ML4AD workshop, 2019):
it is the learning-based planner that highway-env (our simulator's base) ships and benchmarks, it is
published and widely reproduced, and it is built for exactly what separates urban driving from open
road: a variable number of interacting vehicles, of which only a few matter at any moment. The LOKI
challenge planner the paper names has no public implementation we could follow.

What we keep from the original: every entity (the ego and each other road user) is embedded by an MLP
(the ego by its own), the ego's embedding forms the query of a multi-head attention whose keys and values
come from all entities, absent entities are masked out of the softmax, and the attention output is
averaged with the ego embedding and decoded by an MLP. Entities are the graph observation's nodes of the
types ``attend_to`` names (vehicles and obstacles by default; ego-frame position, velocity, heading and
size, each scaled as the observation schema says), read by name through platform/observations.py; padded
or absent nodes (``mask`` 0) never receive weight, and the result does not depend on the order of the nodes.

What we change: the original is DQN over highway-env's discrete meta-actions on a highway; ours keeps the
paper's continuous action box and trains with ppo-gnn's PPO (same rollouts, losses and hyper-parameters,
agents/ppo_gnn.py), and it also reads the telemetry (speed, goal and route waypoints, which an urban route
needs and a highway does not). Camera, LiDAR and the GNN are off by default (``use_camera``, ``use_lidar``,
``use_graph`` add them back through the multimodal encoder), as are the paper's auxiliary heads.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from urbanexp.agents.networks import MultimodalEncoder, mlp, to_tensors
from urbanexp.agents.ppo_gnn import ActorCritic, PPOConfig, PPOGNNAgent
from urbanexp.agents.registry import register_agent
from urbanexp.platform import observations as schema
from urbanexp.platform.config import require


@dataclass(frozen=True)
class SotaDRLConfig(PPOConfig):
    use_graph: bool = False  # the GNN pathway of ppo-gnn: the attention replaces it
    use_camera: bool = False  # the original reads object lists, not images
    use_lidar: bool = False
    use_aux: bool = False  # the auxiliary heads are the paper's own contribution, not the baseline's
    attend_to: tuple[str, ...] = ("vehicle", "obstacle")  # graph node types the ego attends to
    embedding_sizes: tuple[int, ...] = (64, 64)  # the entity MLP (Leurent & Mercat: two layers of 64)
    heads: int = 2  # attention heads (the original's 2)
    decoder_sizes: tuple[int, ...] = (64, 64)  # the MLP after the attention

    def validate(self, where: str) -> None:
        super().validate(where)
        others = [t for t in schema.NODE_TYPES if t != "ego"]
        require(
            len(self.attend_to) > 0 and all(t in others for t in self.attend_to),
            where,
            f"attend_to must name node types among {', '.join(others)}, got {list(self.attend_to)}",
        )
        require(self.heads >= 1 and len(self.embedding_sizes) >= 1, where, "heads and embedding_sizes must be >= 1")
        require(
            self.embedding_sizes[-1] % self.heads == 0,
            where,
            f"the last embedding size ({self.embedding_sizes[-1]}) must be a multiple of heads ({self.heads})",
        )


class EgoAttention(nn.Module):
    """Multi-head attention of the ego over the entities of the graph observation; ``out`` features."""

    def __init__(self, layout: schema.Layout, config: SotaDRLConfig) -> None:
        super().__init__()
        self.register_buffer("scale", torch.as_tensor(layout.scales))
        self.register_buffer("is_entity", torch.as_tensor([float(t in config.attend_to) for t in schema.NODE_TYPES]))
        self.types = layout.indices(f"is_{t}" for t in schema.NODE_TYPES)
        sizes = [layout.size, *config.embedding_sizes]
        width = sizes[-1]
        self.ego_embedding = mlp(sizes)
        self.others_embedding = mlp(sizes)
        self.heads = config.heads
        self.query = nn.Linear(width, width, bias=False)
        self.key = nn.Linear(width, width, bias=False)
        self.value = nn.Linear(width, width, bias=False)
        self.combine = nn.Linear(width, width, bias=False)
        self.decoder = mlp([width, *config.decoder_sizes])
        self.out = config.decoder_sizes[-1] if config.decoder_sizes else width

    def entity_mask(self, nodes: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """(B, M) bool: the ego node and every present node of an ``attend_to`` type."""
        entity = (nodes[..., self.types] * self.is_entity).sum(-1) > 0.5
        entity = entity & (mask > 0.5)
        entity[:, schema.EGO_NODE] = True
        return entity

    def attend(self, nodes: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(features (B, out), attention weights (B, heads, M)) over the (B, M, F) nodes and (B, M) mask."""
        x = nodes * self.scale
        ego = self.ego_embedding(x[:, schema.EGO_NODE])  # (B, W)
        is_ego = torch.arange(nodes.shape[1], device=nodes.device) == schema.EGO_NODE
        entities = torch.where(is_ego[None, :, None], ego[:, None], self.others_embedding(x))  # (B, M, W)
        valid = self.entity_mask(nodes, mask)
        b, m, w = entities.shape
        d = w // self.heads
        q = self.query(ego).view(b, self.heads, 1, d)
        k = self.key(entities).view(b, m, self.heads, d).transpose(1, 2)  # (B, H, M, d)
        v = self.value(entities).view(b, m, self.heads, d).transpose(1, 2)
        scores = (q @ k.transpose(-1, -2)).squeeze(2) / d**0.5  # (B, H, M)
        scores = scores.masked_fill(~valid[:, None, :], float("-inf"))
        weights = torch.softmax(scores, dim=-1)
        attended = (weights[..., None] * v).sum(2).reshape(b, w)  # (B, W)
        features = self.decoder((self.combine(attended) + ego) / 2.0)
        return features, weights

    def forward(self, nodes: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        return self.attend(nodes, mask)[0]


class AttentionEncoder(nn.Module):
    """Ego-attention features beside the multimodal encoder's (telemetry, and what the use_* switches keep)."""

    def __init__(self, observation_space, config: SotaDRLConfig) -> None:
        super().__init__()
        nodes = observation_space.spaces["graph"]["nodes"].shape[-1]
        self.attention = EgoAttention(schema.node_layout().check_size(nodes), config)
        self.base = MultimodalEncoder(
            observation_space, use_graph=config.use_graph, use_camera=config.use_camera, use_lidar=config.use_lidar
        )
        self.out_features = self.attention.out + self.base.out_features

    def forward(self, obs: dict) -> torch.Tensor:
        g = obs["graph"]
        return torch.cat([self.attention(g["nodes"], g["mask"]), self.base(obs)], dim=-1)


@register_agent("sota-drl")
class SotaDRLAgent(PPOGNNAgent):
    """ppo-gnn's PPO learner over an ego-attention encoder (see the module docstring)."""

    config_class = SotaDRLConfig
    summary = "PPO over ego-attention on surrounding vehicles (Leurent & Mercat 2019, highway-env's benchmark)"

    def build_model(self, observation_space, action_dim: int, config: SotaDRLConfig) -> ActorCritic:
        return ActorCritic(
            observation_space, action_dim, config, make_encoder=lambda: AttentionEncoder(observation_space, config)
        )

    @torch.inference_mode()
    def attention_weights(self, observations: dict) -> torch.Tensor:
        """(B, heads, M) attention of the ego over the graph's node slots (0 on nodes it may not attend to)."""
        g = to_tensors(observations, self.device)["graph"]
        return self.model.encoder.attention.attend(g["nodes"], g["mask"])[1].cpu()
