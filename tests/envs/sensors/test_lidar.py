import numpy as np
import pytest
from highway_env.vehicle.kinematics import Vehicle

from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.envs.config import LidarConfig
from urbanexp.envs.sensors.lidar import NOTHING, ROAD_EDGE, VEHICLE, lidar_scan


@pytest.fixture
def straight_scene():
    """Ego at (50, 2) heading east on lane 0 of the straight road (curbs at y = +8 and y = -8)."""
    env = make_env(ScenarioSpec("straight-road", {"initial_heading_noise": 0.0})).unwrapped
    env.reset(seed=0)
    ego = env.vehicle
    ego.position = np.array([50.0, 2.0])
    ego.heading = 0.0

    def place(*vehicles):
        for x, y, heading in vehicles:
            env.road.vehicles.append(Vehicle(env.road, np.array([x, y]), heading=heading, speed=0.0))
        env._scene = None
        return env.scene()

    return place


def test_rays_hit_a_vehicle_ahead_curbs_beside_and_nothing_behind(straight_scene):
    scan = lidar_scan(straight_scene((70.0, 2.0, 0.0)), LidarConfig(rays=64, range=50.0))
    ahead, left, behind, right = scan[0], scan[16], scan[32], scan[48]
    assert ahead[2] == VEHICLE and ahead[:2] == pytest.approx([17.5, 0.0], abs=1e-4)  # rear bumper at 70 - 2.5
    assert left[2] == ROAD_EDGE and left[:2] == pytest.approx([0.0, 6.0], abs=1e-4)  # curb at y = +8
    assert right[2] == ROAD_EDGE and right[:2] == pytest.approx([0.0, -10.0], abs=1e-4)  # curb at y = -8
    assert behind[2] == NOTHING and behind[:2] == pytest.approx([-50.0, 0.0], abs=1e-4)  # open road end


def test_the_nearest_hit_wins_and_rotated_boxes_are_exact(straight_scene):
    # A car crossing the ego's lane at 90°, 10 m ahead: its side (width 2) faces the ray.
    scene = straight_scene((60.0, 2.0, np.pi / 2), (80.0, 2.0, 0.0))
    scan = lidar_scan(scene, LidarConfig(rays=64, range=50.0))
    assert scan[0, 2] == VEHICLE and scan[0, 0] == pytest.approx(9.0, abs=1e-4)  # 60 - width/2
    # the 45° ray meets the curb (y = 8) before the car beyond it
    diag = lidar_scan(straight_scene((60.0, 12.0, 0.0)), LidarConfig(rays=64, range=50.0))[8]
    assert diag[2] == ROAD_EDGE and np.linalg.norm(diag[:2]) == pytest.approx(6.0 * np.sqrt(2), abs=1e-4)


def test_range_limits_hits(straight_scene):
    scan = lidar_scan(straight_scene((70.0, 2.0, 0.0)), LidarConfig(rays=8, range=10.0))
    assert scan[0, 2] == NOTHING and scan[0, 0] == pytest.approx(10.0)
