"""A 2-D LiDAR: rays around the ego return hit points in the ego frame and what they hit."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from urbanexp.envs import kernels
from urbanexp.envs.config import LidarConfig
from urbanexp.envs.episode.scene import Scene, box_corners
from urbanexp.envs.sensors import weather as weather_effects
from urbanexp.envs.sensors.base import AddObservationKey
from urbanexp.platform import observations as schema

NOTHING, VEHICLE, OBSTACLE, ROAD_EDGE = (
    schema.lidar_hit_kind(k) for k in ("nothing", "vehicle", "obstacle", "road_edge")
)  # codes of the schema's LIDAR_HIT_KINDS
HIT_CODES = np.array([ROAD_EDGE, VEHICLE, OBSTACLE], dtype=float)  # of curbs, vehicles, obstacles (their order)


def lidar_scan(scene: Scene, config: LidarConfig) -> np.ndarray:
    """(rays, 3) float32 in the schema's lidar layout: hit x, y [m] in the ego frame and the hit kind
    (a code of LIDAR_HIT_KINDS: 0 nothing, 1 vehicle, 2 obstacle, 3 road edge).

    Ray i points at angle 2πi/rays from the ego heading; a ray that hits nothing reports its end point.
    """
    angles = scene.ego_heading + 2.0 * np.pi * np.arange(config.rays) / config.rays
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (R, 2)
    t = np.full(config.rays, config.range)
    kind = np.zeros(config.rays)
    if kernels.runs("lidar_cast"):  # the same segments and hits in one compiled loop
        ego = np.asarray(scene.ego_position, dtype=float)
        vehicles, obstacles = _vehicle_boxes(scene).reshape(-1, 4, 2), _obstacle_boxes(scene).reshape(-1, 4, 2)
        reach = float(config.range)
        t, kind = kernels.lidar_cast(d, ego, scene.town.curbs, vehicles, obstacles, reach, HIT_CODES, float(NOTHING))
        return _pack(t, kind, config)
    segments, kinds = _segments_near(scene, config.range)
    if len(segments):
        a = segments[:, :2] - scene.ego_position  # (M, 2)
        e = segments[:, 2:] - segments[:, :2]
        denom = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]  # cross(d, e): (R, M)
        with np.errstate(divide="ignore", invalid="ignore"):
            tt = (a[None, :, 0] * e[None, :, 1] - a[None, :, 1] * e[None, :, 0]) / denom
            ss = (a[None, :, 0] * d[:, None, 1] - a[None, :, 1] * d[:, None, 0]) / denom
        valid = (np.abs(denom) > 1e-9) & (tt > 0) & (ss >= 0) & (ss <= 1) & (tt < config.range)
        tt = np.where(valid, tt, np.inf)
        nearest = np.argmin(tt, axis=1)
        best = tt[np.arange(config.rays), nearest]
        hit = np.isfinite(best)
        t = np.where(hit, best, config.range)
        kind = np.where(hit, kinds[nearest], NOTHING)
    return _pack(t, kind, config)


def _pack(t: np.ndarray, kind: np.ndarray, config: LidarConfig) -> np.ndarray:
    rel = 2.0 * np.pi * np.arange(config.rays) / config.rays
    return schema.lidar_layout().pack({"x": t * np.cos(rel), "y": t * np.sin(rel), "kind": kind})


def _segments_near(scene: Scene, reach: float) -> tuple[np.ndarray, np.ndarray]:
    parts, kinds = [], []
    curbs = scene.town.curbs
    mid = 0.5 * (curbs[:, :2] + curbs[:, 2:])
    half = 0.5 * np.linalg.norm(curbs[:, 2:] - curbs[:, :2], axis=1)
    near = np.linalg.norm(mid - scene.ego_position, axis=1) - half < reach
    parts.append(curbs[near])
    kinds.append(np.full(int(near.sum()), ROAD_EDGE))
    for boxes, kind in ((_vehicle_boxes(scene), VEHICLE), (_obstacle_boxes(scene), OBSTACLE)):
        if len(boxes):
            centre = boxes.mean(axis=1)
            keep = np.linalg.norm(centre - scene.ego_position, axis=1) < reach + 5.0
            corners = boxes[keep]
            edges = np.concatenate([corners, np.roll(corners, -1, axis=1)], axis=2).reshape(-1, 4)
            parts.append(edges)
            kinds.append(np.full(len(edges), kind))
    return np.concatenate(parts), np.concatenate(kinds)


def _vehicle_boxes(scene: Scene) -> np.ndarray:
    v = scene.vehicles
    return box_corners(v[:, 0], v[:, 1], v[:, 2], v[:, 6], scene.vehicle_widths)


def _obstacle_boxes(scene: Scene) -> np.ndarray:
    o = scene.obstacles
    return box_corners(o[:, 0], o[:, 1], o[:, 2], o[:, 3], o[:, 4])


class LidarObservation(AddObservationKey):
    """Adds ``lidar``: (rays, 3) hit points x, y [m] in the ego frame and hit kind (the schema's lidar layout)."""

    key = "lidar"

    def __init__(self, env: gym.Env, config: LidarConfig = LidarConfig()) -> None:
        r, layout = config.range, schema.lidar_layout()
        low = layout.pack({"x": -r, "y": -r, "kind": 0.0})
        high = layout.pack({"x": r, "y": r, "kind": len(schema.LIDAR_HIT_KINDS) - 1.0})
        low, high = np.tile(low, (config.rays, 1)), np.tile(high, (config.rays, 1))
        super().__init__(env, spaces.Box(low, high, dtype=np.float32), config=config)
        self.config = config

    def measure(self, scene: Scene) -> np.ndarray:
        # Fog shortens the range the LiDAR sees (the observation keeps its nominal bounds); rain drops rays.
        scan_config = LidarConfig(
            self.config.rays, self.config.range * weather_effects.lidar_range_factor(scene.weather)
        )
        scan = lidar_scan(scene, scan_config)
        dropout = weather_effects.lidar_dropout(scene.weather)
        if dropout > 0:  # dropped rays return nothing at the end of their range
            lost = self.rng.random(len(scan)) < dropout
            angles = 2.0 * np.pi * np.flatnonzero(lost) / len(scan)
            reach = scan_config.range
            scan[lost] = schema.lidar_layout().pack(
                {"x": reach * np.cos(angles), "y": reach * np.sin(angles), "kind": NOTHING}
            )
        return scan
