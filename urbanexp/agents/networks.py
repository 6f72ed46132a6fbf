"""Network blocks of the paper's architecture (Eq. 1–3): CNN/point encoders, a two-layer GNN, MLP heads.

The GNN is plain torch over dense padded graphs (at most a few dozen nodes): a batched matmul with
the adjacency is faster than torch_geometric's scatter kernels at that size, and it keeps a heavy
optional dependency (without wheels for every torch build) out of the platform.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

# Fixed input scales per telemetry field (see envs/sensors/telemetry.py); absolute x, y get weight 0:
# a map-free policy should not key on where in one town it is, or it cannot transfer to another.
TELEMETRY_SCALE = (1 / 15, 1 / 4, 1 / np.pi, 1.0, 2.0, 0.0, 0.0, 1 / 100, 1 / 100, 1 / 200, 1 / 15)
POSITION_SCALE = 1 / 40.0  # [1/m] for waypoints and graph node positions
VELOCITY_SCALE = 1 / 15.0  # [s/m]
LIDAR_KINDS = 4


def mlp(sizes: Sequence[int], activate_last: bool = True) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=False)):
        layers.append(nn.Linear(a, b))
        if activate_last or i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class CameraEncoder(nn.Module):
    """Three conv blocks over the (H, W, 3) uint8 camera; sizes its projection with one dry forward pass."""

    def __init__(self, shape: tuple[int, int, int], out: int = 128) -> None:
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv2d(shape[2], 16, 5, stride=2, padding=2),
            nn.ReLU(),
            nn.Conv2d(16, 32, 3, stride=2, padding=1),
            nn.ReLU(),
            nn.Conv2d(32, 32, 3, stride=2, padding=1),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            n = self.conv(torch.zeros(1, shape[2], shape[0], shape[1])).shape[1]
        self.project = nn.Sequential(nn.Linear(n, out), nn.ReLU())

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        x = image.permute(0, 3, 1, 2).float() / 255.0
        return self.project(self.conv(x))


class LidarEncoder(nn.Module):
    """Circular 1-D convolutions over the rays (angular neighbours stay neighbours), then a projection."""

    def __init__(self, rays: int, max_range: float, out: int = 128) -> None:
        super().__init__()
        self.max_range = max_range
        channels = 3 + LIDAR_KINDS
        self.conv = nn.Sequential(
            nn.Conv1d(channels, 32, 5, stride=2, padding=2, padding_mode="circular"),
            nn.ReLU(),
            nn.Conv1d(32, 32, 5, stride=2, padding=2, padding_mode="circular"),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            n = self.conv(torch.zeros(1, channels, rays)).shape[1]
        self.project = nn.Sequential(nn.Linear(n, out), nn.ReLU())

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        xy = points[..., :2] / self.max_range
        rng = torch.linalg.norm(points[..., :2], dim=-1, keepdim=True) / self.max_range
        kind = nn.functional.one_hot(points[..., 2].long().clamp(0, LIDAR_KINDS - 1), LIDAR_KINDS).float()
        x = torch.cat([xy, rng, kind], dim=-1).transpose(1, 2)
        return self.project(self.conv(x))


class TelemetryEncoder(nn.Module):
    def __init__(self, size: int, out: int = 64) -> None:
        super().__init__()
        scale = list(TELEMETRY_SCALE) + [POSITION_SCALE] * (size - len(TELEMETRY_SCALE))
        self.register_buffer("scale", torch.tensor(scale[:size], dtype=torch.float32))
        self.net = mlp([size, 64, out])

    def forward(self, telemetry: torch.Tensor) -> torch.Tensor:
        return self.net(telemetry * self.scale)


class GraphEncoder(nn.Module):
    """Two GraphSAGE-mean layers over the padded scene graph; readout = ego node ‖ masked mean of nodes."""

    def __init__(self, features: int, hidden: int = 64, out: int = 128) -> None:
        super().__init__()
        scale = [POSITION_SCALE] * 2 + [VELOCITY_SCALE] * 2 + [1.0] * (features - 4)
        self.register_buffer("scale", torch.tensor(scale, dtype=torch.float32))
        self.embed = mlp([features, hidden])
        self.layers = nn.ModuleList([nn.Linear(2 * hidden, hidden) for _ in range(2)])
        self.readout = nn.Sequential(nn.Linear(2 * hidden, out), nn.ReLU())

    def forward(self, nodes: torch.Tensor, adjacency: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        h = self.embed(nodes * self.scale) * mask[..., None]
        degree = adjacency.sum(-1, keepdim=True).clamp(min=1.0)
        for layer in self.layers:
            neighbours = adjacency @ h / degree
            h = torch.relu(layer(torch.cat([h, neighbours], dim=-1))) * mask[..., None]
        pooled = h.sum(1) / mask.sum(1, keepdim=True).clamp(min=1.0)
        return self.readout(torch.cat([h[:, 0], pooled], dim=-1))


class MultimodalEncoder(nn.Module):
    """h_t (CNN features of camera, lidar, telemetry) and g_t (GNN features of the graph), concatenated."""

    def __init__(self, observation_space, use_graph: bool = True) -> None:
        super().__init__()
        spaces = observation_space.spaces
        self.camera = CameraEncoder(spaces["camera"].shape)
        lidar = spaces["lidar"]
        self.lidar = LidarEncoder(lidar.shape[0], float(lidar.high[0, 0]))
        self.telemetry = TelemetryEncoder(spaces["telemetry"].shape[0])
        self.graph = GraphEncoder(spaces["graph"]["nodes"].shape[1]) if use_graph else None
        self.out_features = 128 + 128 + 64 + (128 if use_graph else 0)

    def forward(self, obs: dict) -> torch.Tensor:
        parts = [self.camera(obs["camera"]), self.lidar(obs["lidar"]), self.telemetry(obs["telemetry"])]
        if self.graph is not None:
            g = obs["graph"]
            parts.append(self.graph(g["nodes"], g["adjacency"], g["mask"]))
        return torch.cat(parts, dim=-1)


def to_tensors(obs: dict, device: torch.device) -> dict:
    return {
        k: to_tensors(v, device) if isinstance(v, dict) else torch.as_tensor(v, device=device) for k, v in obs.items()
    }
