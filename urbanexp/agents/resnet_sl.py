"""``resnet-sl``: end-to-end supervised learning with a ResNet encoder, the paper's camera-first baseline.

A ResNet-18-style residual network over the camera (written here in torch: PyPI's torchvision does not
import beside our torch) plus an MLP over the telemetry, trained on the same demonstrations as ``bc``
(agents/imitation.py). It reads no graph and no LiDAR. ``width`` and ``blocks`` size it: the defaults,
64 channels doubled over four stages of two basic blocks, are ResNet-18's body (He et al., 2016); the
stem is one 3x3 stride-2 convolution without max pooling (ResNet-18's 7x7 stride-2 convolution and
pooling would leave a 64-pixel camera 16 pixels wide at the first stage): the first stage sees 32x32,
as the CIFAR ResNets' does. On 2 CPU cores the default trains at about 10 samples/s; suites that must
finish in minutes shrink ``width`` (docs/agents.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from urbanexp.agents.imitation import ImitationAgent, ImitationConfig
from urbanexp.agents.networks import TelemetryEncoder, mlp
from urbanexp.agents.registry import register_agent
from urbanexp.platform import observations as schema
from urbanexp.platform.config import require


@dataclass(frozen=True)
class ResNetSLConfig(ImitationConfig):
    width: int = 64  # channels of the first stage; each later stage doubles them
    blocks: tuple[int, ...] = (2, 2, 2, 2)  # basic blocks per stage (ResNet-18); stages after the first halve H, W
    head_sizes: tuple[int, ...] = (256,)  # hidden widths of the action head

    def validate(self, where: str) -> None:
        super().validate(where)
        require(self.width >= 1 and len(self.blocks) >= 1, where, "width must be >= 1 and blocks non-empty")
        require(all(b >= 1 for b in self.blocks), where, f"every stage needs at least one block, got {self.blocks}")


class BasicBlock(nn.Module):
    """Two 3x3 convolutions with batch norm and an identity (or 1x1 projected) shortcut."""

    def __init__(self, inputs: int, outputs: int, stride: int) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.Conv2d(inputs, outputs, 3, stride=stride, padding=1, bias=False),
            nn.BatchNorm2d(outputs),
            nn.ReLU(),
            nn.Conv2d(outputs, outputs, 3, padding=1, bias=False),
            nn.BatchNorm2d(outputs),
        )
        self.shortcut = nn.Identity()
        if stride != 1 or inputs != outputs:
            self.shortcut = nn.Sequential(
                nn.Conv2d(inputs, outputs, 1, stride=stride, bias=False), nn.BatchNorm2d(outputs)
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(self.body(x) + self.shortcut(x))


class ResNet(nn.Module):
    """Stem, stages of basic blocks, global average pooling: (B, H, W, 3) uint8 -> (B, out) features."""

    def __init__(self, channels: int, width: int, blocks: tuple[int, ...]) -> None:
        super().__init__()
        self.stem = nn.Sequential(
            nn.Conv2d(channels, width, 3, stride=2, padding=1, bias=False), nn.BatchNorm2d(width), nn.ReLU()
        )
        stages, inputs = [], width
        for i, count in enumerate(blocks):
            outputs = width * 2**i
            stage = [BasicBlock(inputs, outputs, 1 if i == 0 else 2)]
            stage += [BasicBlock(outputs, outputs, 1) for _ in range(count - 1)]
            stages.append(nn.Sequential(*stage))
            inputs = outputs
        self.stages = nn.Sequential(*stages)
        self.out = inputs  # width of the features it returns

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        # Contiguous: torch 2.13's CPU batch-norm backward crashes on the permuted (channels-last) view.
        x = image.permute(0, 3, 1, 2).contiguous().float() / 255.0
        return self.stages(self.stem(x)).mean(dim=(2, 3))


class ResNetPolicy(nn.Module):
    """ResNet features of the camera ‖ telemetry features (‖ the validity flags), then an MLP head."""

    def __init__(self, observation_space, action_dim: int, config: ResNetSLConfig) -> None:
        super().__init__()
        spaces = observation_space.spaces
        self.camera = ResNet(spaces["camera"].shape[2], config.width, config.blocks)
        self.telemetry = TelemetryEncoder(schema.telemetry_layout_for(spaces["telemetry"].shape[0]))
        self.use_valid = "valid" in spaces
        self.flags = [schema.validity_index(m) for m in ("camera", "telemetry")]
        width = self.camera.out + self.telemetry.out + (len(schema.VALIDITY_FLAGS) if self.use_valid else 0)
        sizes = [width, *config.head_sizes]
        self.head = nn.Sequential(mlp(sizes), nn.Linear(sizes[-1], action_dim))

    def forward(self, obs: dict) -> torch.Tensor:
        parts = [self.camera(obs["camera"]), self.telemetry(obs["telemetry"])]
        if self.use_valid:  # a blanked modality reads as zeros: its features are zeroed and the flags appended
            valid = obs["valid"].float()
            parts = [p * valid[:, i, None] for p, i in zip(parts, self.flags, strict=True)] + [valid]
        return self.head(torch.cat(parts, dim=-1))


@register_agent("resnet-sl")
class ResNetSLAgent(ImitationAgent):
    config_class = ResNetSLConfig
    summary = "End-to-end supervised: a ResNet-18-style camera net plus telemetry on A* demonstrations; no graph"

    def build_model(self, observation_space, action_dim: int) -> nn.Module:
        return ResNetPolicy(observation_space, action_dim, self.config)
