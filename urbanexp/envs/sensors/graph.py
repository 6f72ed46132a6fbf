"""The scene graph G_t of the paper's Eq. 2: ego, nearest vehicles, obstacles and route waypoints."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from urbanexp.envs.config import GraphConfig
from urbanexp.envs.episode.scene import Scene
from urbanexp.envs.sensors.base import AddObservationKey

NODE_TYPES = ("ego", "vehicle", "obstacle", "waypoint")
# Node features: x, y [m] and vx, vy [m/s] in the ego frame, cos/sin of heading relative to the ego, type one-hot.
NODE_FEATURES = ("x", "y", "vx", "vy", "cos_h", "sin_h") + tuple(f"is_{t}" for t in NODE_TYPES)


def scene_graph(scene: Scene, config: GraphConfig, spacing: float) -> dict[str, np.ndarray]:
    """Padded graph: ``nodes`` (N, F) float32, ``adjacency`` (N, N) float32 in {0, 1}, ``mask`` (N,) float32."""
    n_max = 1 + config.vehicles + config.obstacles + config.waypoints
    nodes = np.zeros((n_max, len(NODE_FEATURES)), dtype=np.float32)
    mask = np.zeros(n_max, dtype=np.float32)
    rot = scene.rotation
    ego_v = scene.ego_speed * np.array([np.cos(scene.ego_heading), np.sin(scene.ego_heading)])

    rows = [np.array([[0.0, 0.0, *(rot @ ego_v), 1.0, 0.0]])]
    types = [0]
    v = scene.vehicles
    if len(v):
        rel = scene.to_ego(v[:, :2])
        dist = np.linalg.norm(rel, axis=1)
        order = [i for i in np.argsort(dist) if dist[i] < config.radius][: config.vehicles]
        dh = v[order, 2] - scene.ego_heading
        rows.append(np.column_stack([rel[order], v[order, 4:6] @ rot.T, np.cos(dh), np.sin(dh)]))
        types += [1] * len(order)
    o = scene.obstacles
    if len(o):
        rel = scene.to_ego(o[:, :2])
        dist = np.linalg.norm(rel, axis=1)
        order = [i for i in np.argsort(dist) if dist[i] < config.radius][: config.obstacles]
        dh = o[order, 2] - scene.ego_heading
        rows.append(np.column_stack([rel[order], np.zeros((len(order), 2)), np.cos(dh), np.sin(dh)]))
        types += [2] * len(order)
    wp = scene.to_ego(scene.waypoints(config.waypoints, spacing))
    rows.append(np.column_stack([wp, np.zeros((len(wp), 2)), np.ones(len(wp)), np.zeros(len(wp))]))
    types += [3] * len(wp)

    feats = np.concatenate(rows)
    count = len(feats)
    nodes[:count, :6] = feats
    nodes[np.arange(count), 6 + np.asarray(types)] = 1.0
    mask[:count] = 1.0
    xy = nodes[:, :2]
    close = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1) < config.edge_radius
    adjacency = (close & (mask[:, None] > 0) & (mask[None, :] > 0)).astype(np.float32)
    np.fill_diagonal(adjacency, 0.0)
    return {"nodes": nodes, "adjacency": adjacency, "mask": mask}


class GraphObservation(AddObservationKey):
    """Adds ``graph``: a Dict of ``nodes`` (N, F), ``adjacency`` (N, N) and ``mask`` (N,), padded to N nodes."""

    key = "graph"

    def __init__(self, env: gym.Env, config: GraphConfig = GraphConfig(), spacing: float = 8.0) -> None:
        n = 1 + config.vehicles + config.obstacles + config.waypoints
        space = spaces.Dict(
            {
                "nodes": spaces.Box(-np.inf, np.inf, (n, len(NODE_FEATURES)), dtype=np.float32),
                "adjacency": spaces.Box(0.0, 1.0, (n, n), dtype=np.float32),
                "mask": spaces.Box(0.0, 1.0, (n,), dtype=np.float32),
            }
        )
        super().__init__(env, space, config=config, spacing=spacing)
        self.config = config
        self.spacing = spacing

    def measure(self, scene: Scene) -> dict[str, np.ndarray]:
        return scene_graph(scene, self.config, self.spacing)
