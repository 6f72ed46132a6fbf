"""The scene graph G_t of the paper's Eq. 2: ego, nearest vehicles, obstacles and route waypoints.

Node features and types are the observation schema's (platform/observations.py ``node_layout``);
each block of nodes is written by feature name.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from urbanexp.envs.config import GraphConfig
from urbanexp.envs.episode.scene import Scene
from urbanexp.envs.sensors.base import AddObservationKey
from urbanexp.platform import observations as schema


def _nearest(rel: np.ndarray, radius: float, count: int) -> list[int]:
    dist = np.linalg.norm(rel, axis=1)
    order = np.argsort(dist)
    return order[dist[order] < radius][:count].tolist()


def scene_graph(
    scene: Scene, config: GraphConfig, spacing: float, layout: schema.Layout | None = None
) -> dict[str, np.ndarray]:
    """Padded graph: ``nodes`` (N, F) float32, ``adjacency`` (N, N) float32 in {0, 1}, ``mask`` (N,) float32."""
    layout = layout or schema.node_layout()
    n_max = 1 + config.vehicles + config.obstacles + config.waypoints
    rot = scene.rotation
    ego_v = rot @ (scene.ego_speed * np.array([np.cos(scene.ego_heading), np.sin(scene.ego_heading)]))
    pack = lambda kind, **columns: schema.pack_nodes(layout, kind, columns)  # noqa: E731
    blocks = [
        pack(
            "ego",
            x=0.0,
            y=0.0,
            vx=ego_v[0],
            vy=ego_v[1],
            cos_h=1.0,
            sin_h=0.0,
            length=scene.ego_length,
            width=scene.ego_width,
            priority=scene.ego_priority,
        )
    ]
    v = scene.vehicles
    if len(v):
        rel = scene.to_ego(v[:, :2])
        order = _nearest(rel, config.radius, config.vehicles)
        if order:
            dh = v[order, 2] - scene.ego_heading
            vel = v[order, 4:6] @ rot.T
            blocks.append(
                pack(
                    "vehicle",
                    x=rel[order, 0],
                    y=rel[order, 1],
                    vx=vel[:, 0],
                    vy=vel[:, 1],
                    cos_h=np.cos(dh),
                    sin_h=np.sin(dh),
                    length=v[order, 6],
                    width=scene.vehicle_widths[order],
                    priority=scene.vehicle_priorities[order],
                )
            )
    o = scene.obstacles
    if len(o):
        rel = scene.to_ego(o[:, :2])
        order = _nearest(rel, config.radius, config.obstacles)
        if order:
            dh = o[order, 2] - scene.ego_heading
            blocks.append(
                pack(
                    "obstacle",
                    x=rel[order, 0],
                    y=rel[order, 1],
                    vx=0.0,
                    vy=0.0,
                    cos_h=np.cos(dh),
                    sin_h=np.sin(dh),
                    length=o[order, 3],
                    width=o[order, 4],
                    priority=0.0,
                )
            )
    wp = scene.to_ego(scene.waypoints(config.waypoints, spacing))
    priority = scene.waypoint_priorities(config.waypoints, spacing)
    blocks.append(
        pack(
            "waypoint", x=wp[:, 0], y=wp[:, 1], vx=0.0, vy=0.0, cos_h=1.0, sin_h=0.0, length=0.0, width=0.0,
            priority=priority,
        )
    )  # fmt: skip

    feats = np.concatenate(blocks)
    count = len(feats)
    nodes = np.zeros((n_max, layout.size), dtype=np.float32)
    nodes[:count] = feats
    mask = np.zeros(n_max, dtype=np.float32)
    mask[:count] = 1.0
    xy = nodes[:, layout.indices(("x", "y"))]
    close = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1) < config.edge_radius
    adjacency = (close & (mask[:, None] > 0) & (mask[None, :] > 0)).astype(np.float32)
    np.fill_diagonal(adjacency, 0.0)
    return {"nodes": nodes, "adjacency": adjacency, "mask": mask}


class GraphObservation(AddObservationKey):
    """Adds ``graph``: a Dict of ``nodes`` (N, F), ``adjacency`` (N, N) and ``mask`` (N,), padded to N nodes."""

    key = "graph"

    def __init__(self, env: gym.Env, config: GraphConfig = GraphConfig(), spacing: float = 8.0) -> None:
        self.layout = schema.node_layout()
        n = 1 + config.vehicles + config.obstacles + config.waypoints
        space = spaces.Dict(
            {
                "nodes": spaces.Box(-np.inf, np.inf, (n, self.layout.size), dtype=np.float32),
                "adjacency": spaces.Box(0.0, 1.0, (n, n), dtype=np.float32),
                "mask": spaces.Box(0.0, 1.0, (n,), dtype=np.float32),
            }
        )
        super().__init__(env, space, config=config, spacing=spacing)
        self.config = config
        self.spacing = spacing

    def measure(self, scene: Scene) -> dict[str, np.ndarray]:
        return scene_graph(scene, self.config, self.spacing, self.layout)
