"""Network blocks of the paper's architecture (Eq. 1–3): CNN/point encoders, a two-layer GNN, MLP heads.

The GNN is plain torch over dense padded graphs (at most a few dozen nodes): a batched matmul with
the adjacency is faster than torch_geometric's scatter kernels at that size, and it keeps a heavy
optional dependency (without wheels for every torch build) out of the platform.

Every input is read by name and scaled as the observation schema (platform/observations.py) says,
so the encoders size and scale themselves from the observation space at construction.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from urbanexp.platform import observations as schema


def torch_device(name: str) -> torch.device:
    """The device a config names: "cpu", "cuda", or "auto" (a GPU where one is visible, else the CPU)."""
    return torch.device("cuda" if name == "cuda" or (name == "auto" and torch.cuda.is_available()) else "cpu")


def adam(parameters, learning_rate: float, eps: float = 1e-8) -> torch.optim.Adam:
    """Adam with torch's fused kernel: one pass over all parameters per step instead of several per tensor.
    Measured on ppo-gnn's update (1,024 samples, 10 epochs of 64, one thread): about 13% less time than the
    per-tensor loop, the same arithmetic.

    Agents build it on first use, not with the model: torch's first optimizer in a process imports
    torch._dynamo (about 3 s here), and an agent that only acts (a rollout worker, an evaluation task)
    never needs one (bench/worker_start.py measures the difference)."""
    return torch.optim.Adam(parameters, lr=learning_rate, eps=eps, fused=True)


def load_adam_state(optimizer: torch.optim.Adam, state: dict) -> None:
    """Restore an Adam state, keeping the fused kernel (a checkpoint from before it carries ``fused: None``)."""
    optimizer.load_state_dict(state)
    for group in optimizer.param_groups:
        group["fused"] = True


def mlp(sizes: Sequence[int], activate_last: bool = True) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=False)):
        layers.append(nn.Linear(a, b))
        if activate_last or i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class CameraEncoder(nn.Module):
    """Three conv blocks over the (H, W, 3) uint8 camera; sizes its projection with one dry forward pass.

    The Nature-DQN layout (Mnih et al., 2015: an 8x8 stride-4 convolution first, then 4x4 stride 2 and 3x3
    stride 1), at half its channel widths. Measured (bench/train_speed.py, docs/learning.md): its forward and
    backward pass costs about a third of the 5x5 stride-2 stack it replaced, which was nine tenths of the
    whole encoder's update time.
    """

    def __init__(self, shape: tuple[int, int, int], out: int = 128) -> None:
        super().__init__()
        self.out = out  # width of the features it returns
        self.conv = nn.Sequential(
            nn.Conv2d(shape[2], 16, 8, stride=4, padding=2),
            nn.ReLU(),
            nn.Conv2d(16, 32, 4, stride=2, padding=1),
            nn.ReLU(),
            nn.Conv2d(32, 32, 3, stride=1, padding=1),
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
        self.out = out  # width of the features it returns
        self.max_range = max_range
        layout = schema.lidar_layout()
        self.xy = layout.indices(("x", "y"))
        self.kind = layout.index("kind")
        self.kinds = len(schema.LIDAR_HIT_KINDS)
        channels = 3 + self.kinds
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
        xy = points[..., self.xy] / self.max_range
        rng = torch.linalg.norm(xy, dim=-1, keepdim=True)
        kind = nn.functional.one_hot(points[..., self.kind].long().clamp(0, self.kinds - 1), self.kinds).float()
        x = torch.cat([xy, rng, kind], dim=-1).transpose(1, 2)
        return self.project(self.conv(x))


class TelemetryEncoder(nn.Module):
    """An MLP over the telemetry vector, each field multiplied by its schema scale."""

    def __init__(self, layout: schema.Layout, out: int = 64) -> None:
        super().__init__()
        self.out = out  # width of the features it returns
        self.register_buffer("scale", torch.as_tensor(layout.scales))
        self.net = mlp([layout.size, 64, out])

    def forward(self, telemetry: torch.Tensor) -> torch.Tensor:
        return self.net(telemetry * self.scale)


class GraphEncoder(nn.Module):
    """Two GraphSAGE-mean layers over the padded scene graph; readout = ego node ‖ masked mean of nodes."""

    def __init__(self, layout: schema.Layout, hidden: int = 64, out: int = 128) -> None:
        super().__init__()
        self.out = out  # width of the features it returns
        self.register_buffer("scale", torch.as_tensor(layout.scales))
        self.embed = mlp([layout.size, hidden])
        self.layers = nn.ModuleList([nn.Linear(2 * hidden, hidden) for _ in range(2)])
        self.readout = nn.Sequential(nn.Linear(2 * hidden, out), nn.ReLU())

    def forward(self, nodes: torch.Tensor, adjacency: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        h = self.embed(nodes * self.scale) * mask[..., None]
        degree = adjacency.sum(-1, keepdim=True).clamp(min=1.0)
        for layer in self.layers:
            neighbours = adjacency @ h / degree
            h = torch.relu(layer(torch.cat([h, neighbours], dim=-1))) * mask[..., None]
        pooled = h.sum(1) / mask.sum(1, keepdim=True).clamp(min=1.0)
        return self.readout(torch.cat([h[:, schema.EGO_NODE], pooled], dim=-1))


class MultimodalEncoder(nn.Module):
    """h_t (CNN features of camera, lidar, telemetry) and g_t (GNN features of the graph), concatenated.

    With a ``valid`` observation (the schema's VALIDITY_FLAGS) a blanked modality's features are zeroed
    and the flags are appended, so the heads can tell "no reading" from a reading of zeros. The ablation
    switches leave a pathway out altogether: ``use_camera``/``use_lidar`` False drop that encoder (both
    False is the paper's "no multimodal": telemetry only), ``use_graph`` False drops the GNN.
    """

    def __init__(
        self, observation_space, use_graph: bool = True, use_camera: bool = True, use_lidar: bool = True
    ) -> None:
        super().__init__()
        spaces = observation_space.spaces
        self.camera = CameraEncoder(spaces["camera"].shape) if use_camera else None
        lidar = spaces["lidar"]
        x = schema.lidar_layout().check_size(lidar.shape[-1]).index("x")
        self.lidar = LidarEncoder(lidar.shape[0], float(lidar.high[0, x])) if use_lidar else None
        self.telemetry = TelemetryEncoder(schema.telemetry_layout_for(spaces["telemetry"].shape[0]))
        nodes = spaces["graph"]["nodes"].shape[-1]
        self.graph = GraphEncoder(schema.node_layout().check_size(nodes)) if use_graph else None
        self.use_valid = "valid" in spaces
        self.modalities = tuple(m for m in ("camera", "lidar", "telemetry") if getattr(self, m) is not None)
        self.flags = [schema.validity_index(m) for m in self.modalities]
        flags = len(schema.VALIDITY_FLAGS) if self.use_valid else 0
        widths = [getattr(self, m).out for m in self.modalities] + ([self.graph.out] if use_graph else [])
        self.out_features = sum(widths) + flags

    def forward(self, obs: dict) -> torch.Tensor:
        parts = [getattr(self, m)(obs[m]) for m in self.modalities]
        if self.use_valid:
            valid = obs["valid"].float()
            parts = [p * valid[:, i, None] for p, i in zip(parts, self.flags, strict=True)]
        if self.graph is not None:
            g = obs["graph"]
            parts.append(self.graph(g["nodes"], g["adjacency"], g["mask"]))
        if self.use_valid:
            parts.append(valid)
        return torch.cat(parts, dim=-1)


def to_tensors(obs: dict, device: torch.device) -> dict:
    return {
        k: to_tensors(v, device) if isinstance(v, dict) else torch.as_tensor(v, device=device) for k, v in obs.items()
    }
