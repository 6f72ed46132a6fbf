"""The protocol details of the figures: safety KPIs, the complexity index, collisions that do not end episodes."""

import math

import numpy as np

from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.envs.config import VehicleModelConfig
from urbanexp.envs.episode.metrics import EpisodeMetrics, collision_kind, complexity_index

DT = 0.2


def step(m: EpisodeMetrics, ttc=math.inf, crashed=False, speeding=False):
    m.update(
        dt=DT,
        distance=1.0,
        v0=5.0,
        v1=5.0,
        acceleration=0.0,
        jerk=0.0,
        yaw_rate=0.0,
        min_ttc=ttc,
        crashed=crashed,
        speeding=speeding,
        off_road=False,
        wrong_way=False,
    )


def test_kpis_count_each_occasion_and_are_nan_without_one():
    quiet = EpisodeMetrics(VehicleModelConfig(), near_miss_ttc=1.5)
    for _ in range(5):
        step(quiet)
    k = quiet.kpis()
    assert k["kpi_policy_compliance"] == 1.0
    assert all(math.isnan(k[n]) for n in ("kpi_mitigation", "kpi_emergency_handling", "kpi_early_response"))

    m = EpisodeMetrics(VehicleModelConfig(), near_miss_ttc=1.5, hazard_time=0.5)
    step(m, ttc=2.5)  # a threat, answered before it became a near miss
    step(m)
    step(m, ttc=2.5)  # a second threat that escalates to a near miss and then a collision
    step(m, ttc=1.0)
    step(m, ttc=0.5, crashed=True)  # at 1.0 s: within the hazard's window and the near miss' window
    step(m, speeding=True)
    k = m.kpis()
    assert (m.threats, m.near_misses, m.collisions) == (2, 1, 1)
    assert k["kpi_early_response"] == 0.5 and k["kpi_mitigation"] == 0.0 and k["kpi_emergency_handling"] == 0.0
    assert np.isclose(k["kpi_policy_compliance"], 1 - DT / (6 * DT))


def test_a_near_miss_without_a_collision_in_the_window_was_mitigated():
    m = EpisodeMetrics(VehicleModelConfig(), near_miss_ttc=1.5, hazard_time=10.0)
    step(m, ttc=1.0)
    for _ in range(15):  # 3 s later: past the 2 s mitigation window
        step(m)
    step(m, crashed=True)
    k = m.kpis()
    assert k["kpi_mitigation"] == 1.0 and math.isnan(k["kpi_emergency_handling"])  # the hazard never struck


def test_the_complexity_index_grows_with_traffic_obstacles_and_junctions():
    base = complexity_index(5, 0, 2.0, 8)
    assert 0.0 <= base <= 1.0
    assert complexity_index(10, 0, 2.0, 8) > base and complexity_index(5, 3, 2.0, 8) > base
    assert complexity_index(5, 0, 2.0, 16) > base
    assert complexity_index(10**6, 10**6, 1.0, 10**6) == 1.0


def test_with_collisions_not_ending_the_episode_each_contact_counts_once():
    env = make_env(ScenarioSpec("town-grid", {"collision_ends_episode": False, "traffic_density": 0.0}))
    env.reset(seed=3)
    ego = env.unwrapped.vehicle
    crashes = []
    for contact in (True, True, False, True):  # one contact over two steps, then a second one
        ego.crashed = contact
        _, _, terminated, _, info = env.step(np.array([0.0, 0.0]))
        assert not terminated or info["termination"] != "collision"
        crashes.append(info["crashed"])
    assert crashes == [True, False, False, True]
    assert env.unwrapped.metrics.collisions == 2


def test_by_default_a_collision_ends_the_episode():
    env = make_env(ScenarioSpec("town-grid", {"traffic_density": 0.0}))
    env.reset(seed=3)
    env.unwrapped.vehicle.crashed = True
    _, _, terminated, _, info = env.step(np.array([0.0, 0.0]))
    assert terminated and info["termination"] == "collision" and info["episode_metrics"]["collisions"] == 1.0
    assert 0.0 <= info["episode_context"]["complexity_index"] <= 1.0


def test_a_collision_is_told_apart_by_the_other_partys_heading():
    ego, east = np.zeros(2), 0.0
    assert collision_kind(ego, east, np.array([5.0, 0.0]), 0.1, True) == "rear-end"
    assert collision_kind(ego, east, np.array([-5.0, 0.0]), -0.1, True) == "rear-ended"
    assert collision_kind(ego, east, np.array([5.0, 0.5]), np.pi - 0.1, True) == "head-on"
    assert collision_kind(ego, east, np.array([3.0, 3.0]), -np.pi / 2, True) == "crossing"
    assert collision_kind(ego, east, np.array([5.0, 0.0]), 0.0, False) == "obstacle"


def test_driving_into_a_stopped_car_is_recorded_as_a_rear_end_on_the_road():
    from highway_env.vehicle.kinematics import Vehicle

    env = make_env(ScenarioSpec("town-grid", {"traffic_density": 0.0}))
    env.reset(seed=3)
    base = env.unwrapped
    ego = base.vehicle
    long, _ = ego.lane.local_coordinates(ego.position)
    base.road.vehicles.append(Vehicle(base.road, ego.lane.position(long + 12.0, 0.0), ego.heading, speed=0.0))
    for _ in range(50):
        _, _, terminated, truncated, info = env.step(np.array([1.0, 0.0]))
        if terminated or truncated:
            break
    assert info["termination"] == "collision"
    assert info["episode_context"]["first_collision"] == "road rear-end"
    env.reset(seed=3)
    for _ in range(3):
        _, _, _, _, info = env.step(np.array([0.0, 0.0]))
    env.unwrapped.vehicle.crashed = True  # a contact with no other party: the kind is unknown
    _, _, _, _, info = env.step(np.array([0.0, 0.0]))
    assert info["episode_context"]["first_collision"].endswith(" unknown")
