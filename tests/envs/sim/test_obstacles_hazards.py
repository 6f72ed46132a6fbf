import numpy as np
import pytest

from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.envs.sensors.lidar import OBSTACLE
from urbanexp.envs.sim.vehicles import HazardVehicle, ParkedCar, RoadWorks
from urbanexp.envs.towns.builder import lane_kilometres
from urbanexp.platform import observations as schema


def test_obstacles_follow_the_density_and_keep_clear_of_the_start():
    env = make_env(ScenarioSpec("town-grid", {"obstacle_density": 2.0, "traffic_density": 0.0}))
    obs, _ = env.reset(seed=3)
    base = env.unwrapped
    objects = base.road.objects
    assert len(objects) == round(2.0 * lane_kilometres(base.town))
    assert {type(o) for o in objects} <= {ParkedCar, RoadWorks}
    start = base.route.position_at(base.route.start_s)
    assert min(np.linalg.norm(o.position - start) for o in objects) >= 30.0
    assert base.scene().obstacles.shape == (len(objects), 5)


def test_lidar_and_graph_see_an_obstacle_ahead():
    env = make_env(ScenarioSpec("straight-road", {"initial_heading_noise": 0.0}))
    env.reset(seed=0)
    base = env.unwrapped
    ego = base.vehicle
    ahead = ego.position + 12.0 * np.array([np.cos(ego.heading), np.sin(ego.heading)])
    base.road.objects.append(RoadWorks(base.road, ahead, heading=ego.heading))
    obs, *_ = env.step(np.zeros(2, dtype=np.float32))
    assert obs["lidar"][0, 2] == OBSTACLE
    nodes = obs["graph"]["nodes"][obs["graph"]["mask"] > 0]
    layout = schema.node_layout()
    (obstacle,) = nodes[nodes[:, layout.index("is_obstacle")] == 1]  # one obstacle node, with its size
    assert (obstacle[layout.index("length")], obstacle[layout.index("width")]) == (RoadWorks.LENGTH, RoadWorks.WIDTH)


def hazard_env(kind):
    env = make_env(ScenarioSpec("town-grid", {"hazard": kind, "hazard_time": 2.0, "traffic_density": 0.0}))
    env.reset(seed=1)
    return env, next(v for v in env.unwrapped.road.vehicles if isinstance(v, HazardVehicle))


def trace_of(env, hazard, steps):
    trace = []
    for _ in range(steps):
        env.step(np.array([-0.3, 0.0], dtype=np.float32))  # the ego slows down, keeping out of the way
        trace.append((hazard.elapsed, hazard.speed, hazard.lane_index))
    return trace


def test_the_lead_vehicle_brakes_hard_then_drives_on():
    env, hazard = hazard_env("lead_brake")
    trace = trace_of(env, hazard, 40)
    speeds = np.array([s for t, s, _ in trace])
    times = np.array([t for t, _, _ in trace])
    before, after = speeds[times < 2.0], speeds[(times >= 2.0) & (times < 3.0)]
    assert before.min() > 2.0
    assert np.min(np.diff(after)) < -1.0  # ~7 m/s² of braking at a 5 Hz policy
    assert speeds.min() == pytest.approx(0.0, abs=1e-9)
    assert speeds[-1] > 0.5  # and it moved on after the hold


def test_the_cut_in_vehicle_moves_into_the_ego_lane():
    env, hazard = hazard_env("cut_in")
    target, start = hazard.cut_into, hazard.lane_index
    assert target[:2] == start[:2] and target[2] != start[2]  # side by side on the ego's road
    trace = trace_of(env, hazard, 25)
    assert all(lane == start for t, _, lane in trace if t < 2.0)
    assert any(lane == target for t, _, lane in trace if t > 2.0)


def test_density_levels_set_the_densities():
    config = ScenarioSpec("town-grid", {"traffic_level": 5, "obstacle_level": 4}).resolve()
    assert config.traffic_density == pytest.approx(3.0) and config.obstacle_density == pytest.approx(2.0)
    from urbanexp.platform.errors import ConfigError

    with pytest.raises(ConfigError, match="traffic_level must be 0-9, got 10"):
        ScenarioSpec("town-grid", {"traffic_level": 10}).resolve()


def test_a_hazard_that_does_not_fit_is_recorded_as_none():
    one_lane = {"town": {"lanes_per_direction": 1}, "traffic_density": 0.0}
    env = make_env(ScenarioSpec("town-grid", {**one_lane, "hazard": "cut_in"}))
    env.reset(seed=1)
    assert not any(isinstance(v, HazardVehicle) for v in env.unwrapped.road.vehicles)
    assert env.unwrapped.episode_context()["hazard"] == "none"
    env = make_env(ScenarioSpec("town-grid", {**one_lane, "hazard": "lead_brake"}))
    env.reset(seed=1)
    assert env.unwrapped.episode_context()["hazard"] == "lead_brake"


def test_the_records_carry_the_placed_counts_beside_the_targets():
    env = make_env(ScenarioSpec("town-grid", {"obstacle_density": 1.0, "traffic_density": 2.0}))
    env.reset(seed=0)
    base, context = env.unwrapped, env.unwrapped.episode_context()
    assert context["lane_km"] == pytest.approx(lane_kilometres(base.town))
    assert context["obstacles_placed"] == len(base.road.objects) == round(1.0 * context["lane_km"])
    assert context["traffic_vehicles"] == len(base.road.vehicles) - 1 == round(2.0 * context["lane_km"])
    # More than fits (obstacles stay 10 m apart, vehicles 12 m): the counts say what was placed.
    env = make_env(ScenarioSpec("straight-road", {"obstacle_density": 150.0, "traffic_density": 150.0}))
    env.reset(seed=0)
    base, context = env.unwrapped, env.unwrapped.episode_context()
    assert context["obstacles_placed"] == len(base.road.objects) < round(150.0 * context["lane_km"])
    assert context["traffic_vehicles"] == len(base.road.vehicles) - 1 < round(150.0 * context["lane_km"])
    assert context["obstacle_density"] == 150.0  # the target, beside them
