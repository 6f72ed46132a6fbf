"""``bc``: rule-based behaviour cloning, the paper's imitation baseline.

The same multimodal encoder as ``ppo-gnn`` (agents/networks.py: camera CNN, LiDAR circular conv,
telemetry MLP and the scene-graph GNN) with an MLP head, trained supervised on an expert's
demonstrations (agents/imitation.py: MSE on the tanh-space action, validation on held-out episodes,
early stopping). It never learns from its own driving, so it inherits the expert's choices and none
of its recoveries from states the expert never visited (the covariate shift of imitation).
"""

from __future__ import annotations

from dataclasses import dataclass

from torch import nn

from urbanexp.agents.imitation import ImitationAgent, ImitationConfig
from urbanexp.agents.networks import MultimodalEncoder, mlp
from urbanexp.agents.registry import register_agent


@dataclass(frozen=True)
class BCConfig(ImitationConfig):
    head_sizes: tuple[int, ...] = (256, 128)  # hidden widths of the action head over the encoder's features
    use_graph: bool = True  # False drops the GNN pathway, as ppo-gnn's ablation
    use_camera: bool = True
    use_lidar: bool = True


class BCPolicy(nn.Module):
    def __init__(self, observation_space, action_dim: int, config: BCConfig) -> None:
        super().__init__()
        self.encoder = MultimodalEncoder(
            observation_space, use_graph=config.use_graph, use_camera=config.use_camera, use_lidar=config.use_lidar
        )
        sizes = [self.encoder.out_features, *config.head_sizes]
        self.head = nn.Sequential(mlp(sizes), nn.Linear(sizes[-1], action_dim))

    def forward(self, obs: dict):
        return self.head(self.encoder(obs))


@register_agent("bc")
class BCAgent(ImitationAgent):
    config_class = BCConfig
    summary = "Behaviour cloning: ppo-gnn's multimodal encoder, MSE on the tanh action of A* demonstrations"

    def build_model(self, observation_space, action_dim: int) -> nn.Module:
        return BCPolicy(observation_space, action_dim, self.config)
