import numpy as np
import pytest
from highway_env.vehicle.kinematics import Vehicle

from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.envs.config import CameraConfig
from urbanexp.envs.sensors.camera import (
    EGO_COLOUR,
    VEHICLE_COLOUR,
    _inside_any,
    camera_frame,
    pixel_grid,
    route_mask,
    world_raster,
)


def whole_grid_mask(grid: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Every pixel against every box, without culling: what the camera's box test must equal."""
    d = grid[None, ...] - boxes[:, None, None, :2]
    c, s = np.cos(boxes[:, 2])[:, None, None], np.sin(boxes[:, 2])[:, None, None]
    along = d[..., 0] * c + d[..., 1] * s
    across = -d[..., 0] * s + d[..., 1] * c
    inside = (np.abs(along) <= boxes[:, 3, None, None] / 2) & (np.abs(across) <= boxes[:, 4, None, None] / 2)
    return inside.any(axis=0)


def test_the_culled_box_test_marks_the_pixels_the_whole_grid_test_marks():
    grid = pixel_grid(CameraConfig())
    rng = np.random.default_rng(0)
    lo, hi = grid.reshape(-1, 2).min(axis=0) - 6.0, grid.reshape(-1, 2).max(axis=0) + 6.0
    marked = 0
    for _ in range(300):  # inside, across the edges and outside the view, at any heading and size
        count = rng.integers(1, 6)
        boxes = np.column_stack(
            [
                rng.uniform(lo[0], hi[0], count),
                rng.uniform(lo[1], hi[1], count),
                rng.uniform(-np.pi, np.pi, count),
                rng.uniform(0.5, 12.0, count),
                rng.uniform(0.5, 3.0, count),
            ]
        )
        expected = whole_grid_mask(grid, boxes)
        np.testing.assert_array_equal(_inside_any(grid, boxes), expected)
        marked += int(expected.sum())
    assert marked > 10_000  # the boxes did cover pixels


def test_boxes_whose_edges_pass_through_pixel_centres_keep_those_pixels():
    grid = pixel_grid(CameraConfig())
    centre = grid[20, 30]
    pitch = abs(grid[1, 0, 0] - grid[0, 0, 0])
    # Axis-aligned, its half sizes exactly whole pixels: the pixels on its border count as inside.
    boxes = np.array([[centre[0], centre[1], 0.0, 4 * pitch, 2 * pitch]])
    mask = _inside_any(grid, boxes)
    np.testing.assert_array_equal(mask, whole_grid_mask(grid, boxes))
    assert mask.sum() == 5 * 3


@pytest.fixture
def straight_env():
    env = make_env(ScenarioSpec("straight-road", {"initial_heading_noise": 0.0})).unwrapped
    env.reset(seed=0)
    env.vehicle.position = np.array([50.0, 2.0])
    env.vehicle.heading = 0.0
    return env


def test_the_ego_and_a_car_ahead_show_in_their_colours(straight_env):
    env = straight_env
    env.road.vehicles = [env.vehicle, Vehicle(env.road, np.array([65.0, 2.0]), heading=0.0, speed=0.0)]
    env._scene = None
    scene = env.scene()
    config = CameraConfig()
    grid = pixel_grid(config)
    raster = world_raster(scene.town.spec)
    image = camera_frame(scene, config, raster, route_mask(raster, scene.route), grid)

    def pixel_at(ahead: float, lateral: float) -> np.ndarray:
        distance = np.linalg.norm(grid - np.array([ahead, lateral]), axis=-1)
        return image[np.unravel_index(np.argmin(distance), distance.shape)]

    np.testing.assert_array_equal(pixel_at(0.0, 0.0), EGO_COLOUR)
    np.testing.assert_array_equal(pixel_at(15.0, 0.0), VEHICLE_COLOUR)  # the car 15 m ahead
    assert not np.array_equal(pixel_at(25.0, 0.0), VEHICLE_COLOUR)  # and nothing 10 m past it
