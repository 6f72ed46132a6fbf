"""A bird's-eye RGB camera: an ego-centred, heading-aligned raster of the road ahead.

Static layers (road surface, lane markings) are rasterized once per town into a world grid; each
step samples that grid under the camera's pixels, shows the route's cells (a mask per route) as one more layer, and
paints the vehicles on top.
"""

from __future__ import annotations

from functools import lru_cache

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from matplotlib.path import Path as MplPath

from urbanexp.envs import kernels
from urbanexp.envs.config import CameraConfig, TownSpec
from urbanexp.envs.episode.scene import Scene
from urbanexp.envs.sensors.base import AddObservationKey
from urbanexp.envs.sensors.weather import apply_camera_weather
from urbanexp.envs.towns.layouts import build_town
from urbanexp.envs.towns.route import Route
from urbanexp.platform import observations as schema

WORLD_RESOLUTION = 0.5  # [m] per cell of the static world raster
OFF_ROAD, ROAD, MARKING = 0, 1, 2
# Colours below are (red, green, blue), the schema's CAMERA_CHANNELS.
PALETTE = np.array([[34, 60, 34], [90, 90, 90], [235, 235, 235]], dtype=np.uint8)
ROUTE_COLOUR = np.array([70, 110, 220], dtype=np.uint8)
VEHICLE_COLOUR = np.array([220, 50, 50], dtype=np.uint8)
EGO_COLOUR = np.array([50, 220, 50], dtype=np.uint8)
ROUTE_LAYER = 3  # a road cell on the route, after OFF_ROAD, ROAD, MARKING
LAYER_COLOURS = np.vstack([PALETTE, ROUTE_COLOUR])  # each layer's colour, indexed by layer
CULL_SLACK = 1e-6  # [m] beyond a box's reach, so that rounding never leaves out a pixel inside it


class WorldRaster:
    """A label grid over the town with its origin (x0, y0) [m] and resolution."""

    def __init__(self, labels: np.ndarray, origin: tuple[float, float]) -> None:
        self.labels = labels
        self.origin = np.asarray(origin)

    def cells(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        idx = np.floor((points - self.origin) / WORLD_RESOLUTION).astype(np.int64)
        inside = (
            (idx[..., 0] >= 0)
            & (idx[..., 0] < self.labels.shape[0])
            & (idx[..., 1] >= 0)
            & (idx[..., 1] < self.labels.shape[1])
        )
        return (
            np.clip(idx[..., 0], 0, self.labels.shape[0] - 1),
            np.clip(idx[..., 1], 0, self.labels.shape[1] - 1),
            inside,
        )

    def paint(self, points: np.ndarray, value: int) -> None:
        ix, iy, inside = self.cells(points)
        self.labels[ix[inside], iy[inside]] = value


def _lane_samples(lane, step: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    longs = np.arange(0.0, lane.length + step, step)
    centre = np.array([lane.position(s, 0.0) for s in longs])
    heading = np.array([lane.heading_at(s) for s in longs])
    normal = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    return longs, centre, normal


@lru_cache(maxsize=16)
def world_raster(spec: TownSpec) -> WorldRaster:
    """The static road/marking raster of a town, built once per town spec."""
    town = build_town(spec)
    x0, y0, x1, y1 = town.bounds
    margin = 40.0
    shape = (int((x1 - x0 + 2 * margin) / WORLD_RESOLUTION) + 1, int((y1 - y0 + 2 * margin) / WORLD_RESOLUTION) + 1)
    raster = WorldRaster(np.zeros(shape, dtype=np.uint8), (x0 - margin, y0 - margin))
    w = spec.lane_width
    lateral = np.arange(-w / 2, w / 2 + 0.01, 0.25)
    for a, b, lanes in town.graph.edges(data="lanes"):
        for k in range(lanes):
            lane = town.network.get_lane((a, b, k))
            _, centre, normal = _lane_samples(lane)
            raster.paint((centre[:, None, :] + lateral[None, :, None] * normal[:, None, :]).reshape(-1, 2), ROAD)
    for polygon in town.junction_areas:  # fill what the connector lanes leave out between the mouths
        lo, hi = polygon.min(axis=0), polygon.max(axis=0)
        xx, yy = np.meshgrid(np.arange(lo[0], hi[0] + 0.01, 0.25), np.arange(lo[1], hi[1] + 0.01, 0.25))
        points = np.stack([xx.ravel(), yy.ravel()], axis=1)
        raster.paint(points[MplPath(polygon).contains_points(points)], ROAD)
    for a, b in town.road_edges:  # centre line (solid) and lane dividers (dashed)
        lanes = town.graph.edges[a, b]["lanes"]
        for k in range(lanes):
            longs, centre, normal = _lane_samples(town.network.get_lane((a, b, k)), step=0.25)
            if k == 0:
                raster.paint(centre - 0.5 * w * normal, MARKING)
            if k < lanes - 1:
                dashed = (longs % 6.0) < 3.0
                raster.paint((centre + 0.5 * w * normal)[dashed], MARKING)
    return raster


def route_mask(raster: WorldRaster, route: Route, width: float = 1.2) -> np.ndarray:
    """Boolean grid of the cells within ``width``/2 of the route centre line."""
    mask = np.zeros(raster.labels.shape, dtype=bool)
    dense = route.position_at(np.arange(0.0, route.s[-1], 0.25))
    tangent = np.gradient(dense, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    offsets = np.linspace(-width / 2, width / 2, 5)
    samples = (dense[:, None, :] + offsets[None, :, None] * normal[:, None, :]).reshape(-1, 2)
    ix, iy, inside = raster.cells(samples)
    mask[ix[inside], iy[inside]] = True
    return mask


def camera_frame(
    scene: Scene, config: CameraConfig, raster: WorldRaster, route: np.ndarray, grid: np.ndarray
) -> np.ndarray:
    """(size, size, 3) uint8 image; row 0 is farthest ahead, columns grow along the ego's lateral axis."""
    rounding = kernels.matmul_rounding(grid.shape)
    if rounding is not None:  # the same arithmetic in one compiled loop
        return _camera_frame_compiled(scene, raster, route, grid, rounding)
    world = scene.ego_position + grid @ scene.rotation  # ego → world
    ix, iy, inside = raster.cells(world)
    labels = np.where(inside, raster.labels[ix, iy], OFF_ROAD)
    on_route = inside & route[ix, iy] & (labels == ROAD)
    image = LAYER_COLOURS[np.where(on_route, ROUTE_LAYER, labels)]
    for boxes, colour in (
        (_boxes_ego(scene), VEHICLE_COLOUR),
        (np.array([[0.0, 0.0, 0.0, scene.ego_length, scene.ego_width]]), EGO_COLOUR),
    ):
        if len(boxes):
            image[_inside_any(grid, boxes)] = colour
    return image


def _camera_frame_compiled(
    scene: Scene, raster: WorldRaster, route: np.ndarray, grid: np.ndarray, rounding: int
) -> np.ndarray:
    vehicles = _boxes_ego(scene)
    boxes = np.vstack([vehicles, [[0.0, 0.0, 0.0, scene.ego_length, scene.ego_width]]])
    colours = np.vstack([np.tile(VEHICLE_COLOUR, (len(vehicles), 1)), EGO_COLOUR[None]])
    return kernels.camera_image(
        grid, np.asarray(scene.ego_position, dtype=float), scene.rotation, raster.origin.astype(float),
        WORLD_RESOLUTION, raster.labels, route, LAYER_COLOURS, ROUTE_LAYER, ROAD, OFF_ROAD, boxes,
        np.cos(boxes[:, 2]), np.sin(boxes[:, 2]), colours, rounding,
    )  # fmt: skip


def _boxes_ego(scene: Scene) -> np.ndarray:
    """Other vehicles as (x, y, heading, length, width) in the ego frame, those near enough to show."""
    v = scene.vehicles
    if len(v) == 0:
        return np.zeros((0, 5))
    rel = scene.to_ego(v[:, :2])
    near = np.linalg.norm(rel, axis=1) < 80.0
    return np.column_stack([rel[near], v[near, 2] - scene.ego_heading, v[near, 6], scene.vehicle_widths[near]])


def _inside_any(grid: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Which pixels of ``grid`` (H, W, 2) lie in any of ``boxes`` (x, y, heading, length, width).

    Each box is tested on the rows and columns within half its length plus half its width of its centre, a
    bound no pixel inside it exceeds (the grid is regular: rows vary ahead, columns lateral); the pixels tested
    get the same arithmetic as a test of the whole grid would give them."""
    mask = np.zeros(grid.shape[:2], dtype=bool)
    ahead, lateral = grid[:, 0, 0], grid[0, :, 1]
    cos, sin = np.cos(boxes[:, 2]), np.sin(boxes[:, 2])
    for box, c, s in zip(boxes, cos, sin, strict=True):
        reach = (box[3] + box[4]) / 2 + CULL_SLACK
        rows = np.flatnonzero(np.abs(ahead - box[0]) <= reach)
        cols = np.flatnonzero(np.abs(lateral - box[1]) <= reach)
        if len(rows) == 0 or len(cols) == 0:
            continue
        block = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
        d = grid[block] - box[:2]
        along = d[..., 0] * c + d[..., 1] * s
        across = -d[..., 0] * s + d[..., 1] * c
        mask[block] |= (np.abs(along) <= box[3] / 2) & (np.abs(across) <= box[4] / 2)
    return mask


def pixel_grid(config: CameraConfig) -> np.ndarray:
    """Ego-frame centres (size, size, 2) of the camera pixels [m]."""
    n, m = config.size, config.metres_per_pixel
    ahead = n * m - config.behind - (np.arange(n) + 0.5) * m
    lateral = (np.arange(n) + 0.5) * m - n * m / 2
    xx, yy = np.meshgrid(ahead, lateral, indexing="ij")
    return np.stack([xx, yy], axis=-1)


class CameraObservation(AddObservationKey):
    """Adds ``camera``: (size, size, CAMERA_CHANNELS) uint8 bird's-eye RGB raster around and ahead of the ego."""

    key = "camera"

    def __init__(self, env: gym.Env, config: CameraConfig = CameraConfig()) -> None:
        shape = (config.size, config.size, len(schema.CAMERA_CHANNELS))
        super().__init__(env, spaces.Box(0, 255, shape, dtype=np.uint8), config=config)
        self.config = config
        self._grid = pixel_grid(config)
        self._route: Route | None = None
        self._route_mask: np.ndarray | None = None

    def measure(self, scene: Scene) -> np.ndarray:
        raster = world_raster(scene.town.spec)
        if self._route is not scene.route:
            self._route, self._route_mask = scene.route, route_mask(raster, scene.route)
        return apply_camera_weather(
            camera_frame(scene, self.config, raster, self._route_mask, self._grid), self._grid, scene.weather
        )
