"""The fast road layer against highway-env's stock one: same seeds, same actions, bit-for-bit the same traffic."""

import numpy as np
import pytest
from highway_env.envs.intersection_env import ContinuousIntersectionEnv
from highway_env.envs.roundabout_env import RoundaboutEnv

from urbanexp.envs import ScenarioSpec
from urbanexp.envs.config import TownSpec
from urbanexp.envs.episode.town_env import TownEnv
from urbanexp.envs.sim.equivalence import FastIntersectionEnv, FastRoundaboutEnv, compare, indexed
from urbanexp.envs.sim.lane_index import as_stock
from urbanexp.envs.towns.layouts import build_town


def town(core, **params):
    return lambda: TownEnv(
        ScenarioSpec("town-grid", {"simulation_core": core, "traffic_density": 3.0, **params}).resolve()
    )


def test_town_grid_traffic_is_identical_on_both_cores():
    report = compare(town("stock"), town("fast"), seed=0, steps=60)
    assert report.identical, report
    assert report.steps == 60 and report.yield_events > 0  # regulation was exercised, not just skipped


def test_the_roundabout_town_is_identical_on_both_cores():
    def make(core: str):
        spec = ScenarioSpec("roundabout-town", {"simulation_core": core, "traffic_density": 4.0})
        return lambda: TownEnv(spec.resolve())

    report = compare(make("stock"), make("fast"), seed=0, steps=40)
    assert report.identical, report


def test_obstacles_and_hazards_are_identical_on_both_cores():
    extra = {"obstacle_density": 2.0, "hazard": "cut_in"}
    report = compare(town("stock", **extra), town("fast", **extra), seed=0, steps=40)
    assert report.identical, report


@pytest.mark.parametrize(
    "stock, fast", [(ContinuousIntersectionEnv, FastIntersectionEnv), (RoundaboutEnv, FastRoundaboutEnv)]
)
def test_stock_highway_env_networks_are_identical_on_both_cores(stock, fast):
    report = compare(stock, fast, seed=1, steps=12)
    assert report.identical, report
    assert report.vehicles_compared > 0


class _OneUlpOff(FastIntersectionEnv):
    """The fast intersection with one vehicle's speed moved by one ulp after each step."""

    def step(self, action):
        out = super().step(action)
        vehicle = self.road.vehicles[-1]
        vehicle.speed = np.nextafter(vehicle.speed, np.inf)
        return out


def test_the_harness_sees_a_one_ulp_difference():
    report = compare(ContinuousIntersectionEnv, _OneUlpOff, seed=1, steps=3)
    assert not report.identical
    assert report.state_mismatches > 0 and 0.0 < report.max_speed_error < 1e-12


@pytest.mark.parametrize("network", ["grid", "skewed", "five-way", "bridge", "roundabout-town", "roundabout"])
def test_indexed_lane_lookup_returns_the_full_scan_answer(network):
    if network != "roundabout":  # urbanexp towns; "roundabout" is highway-env's own roundabout-v0 network
        net = build_town(TownSpec(layout=network.replace("-town", ""))).network
    else:
        env = RoundaboutEnv()
        net = indexed(env.road.network)  # has SineLane entries, whose chords are not their extent
    stock = as_stock(net)
    rng = np.random.default_rng(0)
    points = rng.uniform(-120, 260, (1500, 2))
    headings = rng.uniform(-np.pi, np.pi, 1500)
    for p, h in zip(points, headings, strict=False):
        assert net.get_closest_lane_index(p) == stock.get_closest_lane_index(p)
        assert net.get_closest_lane_index(p, h) == stock.get_closest_lane_index(p, h)


@pytest.mark.parametrize(
    "scenario, connected", [("town-grid", False), ("town-grid", True), ("roundabout-town", False), ("bridge", True)]
)
def test_neighbour_search_with_held_positions_matches_the_stock_scan(scenario, connected):
    """For every vehicle and every lane of the town, the pre-filtered search finds the stock leader and follower."""
    from highway_env.road.road import Road

    env = TownEnv(ScenarioSpec(scenario, {"traffic_density": 4.0, "obstacle_density": 1.0}).resolve())
    env.reset(seed=2)
    for _ in range(8):
        env.step(env.action_space.sample())
    road = env.road
    road.neighbour_vehicles_connected_lanes = connected
    lanes = [(a, b, i) for a, ends in road.network.graph.items() for b, ls in ends.items() for i in range(len(ls))]
    found = 0
    with road.positions_held():
        for vehicle in road.vehicles:
            for lane_index in lanes:
                expected = Road.neighbour_vehicles(road, vehicle, lane_index)
                assert road.neighbour_vehicles(vehicle, lane_index) == expected
                found += sum(v is not None for v in expected)
    assert len(road.vehicles) > 3 and found > len(road.vehicles)  # the scan met vehicles, not only empty lanes
