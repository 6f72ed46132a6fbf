"""The vector core against the fast one: same seeds, same actions, bit-for-bit the same traffic and decisions."""

import numpy as np
import pytest
from highway_env.envs.roundabout_env import RoundaboutEnv
from highway_env.road.lane import StraightLane

from urbanexp.envs import ScenarioSpec
from urbanexp.envs.config import TownSpec
from urbanexp.envs.episode.town_env import TownEnv
from urbanexp.envs.sim.equivalence import (
    FastIntersectionEnv,
    FastRoundaboutEnv,
    VectorIntersectionEnv,
    VectorRoundaboutEnv,
    compare,
    indexed,
)
from urbanexp.envs.sim.lane_index import IndexedRoadNetwork, as_stock
from urbanexp.envs.sim.lane_table import LOOKUP_SLACK
from urbanexp.envs.sim.vector_road import VectorTownRoad
from urbanexp.envs.towns.layouts import build_town


def env(scenario: str, core: str, **params):
    return lambda: TownEnv(ScenarioSpec(scenario, {"simulation_core": core, **params}).resolve())


def test_array_and_scalar_arithmetic_give_the_same_bits():
    """The premises of the vector core (lane_table.py): numpy's array loops round as its scalar calls do on this
    build, and stacked 1x2 @ 2x1 matmuls as np.dot of two 2-vectors (which plain a0*b0 + a1*b1 matches on some CPUs
    only: np.dot fuses a multiply-add where its kernels do, as on the machine this was first written on, and not on
    the AMD EPYC one of the same day)."""
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-1, 1, 20_000), rng.uniform(-60, 60, 20_000)
    for f in (np.sin, np.cos, np.tan, np.arctan, np.arcsin, np.sqrt):
        v = np.abs(x) if f is np.sqrt else x
        assert np.array_equal(f(v), np.array([f(a) for a in v])), f.__name__
    for f in (np.arctan2, np.hypot, np.remainder):
        assert np.array_equal(f(x, y), np.array([f(a, b) for a, b in zip(x, y, strict=True)])), f.__name__
    delta = rng.uniform(3.5, 4.5, 20_000)
    assert np.array_equal(
        np.power(np.abs(y), delta), np.array([np.power(a, d) for a, d in zip(np.abs(y), delta, strict=True)])
    )
    assert np.array_equal(np.power(y, 2), np.array([np.power(a, 2) for a in y]))
    a, b = rng.uniform(-300, 300, (20_000, 2)), rng.uniform(-1, 1, (20_000, 2))
    dots = np.array([np.dot(p, q) for p, q in zip(a, b, strict=True)])
    assert np.array_equal(np.matmul(a[:, None, :], b[:, :, None])[:, 0, 0], dots)
    norms = np.array([np.linalg.norm(p) for p in a])
    assert np.array_equal(np.sqrt(np.matmul(a[:, None, :], a[:, :, None])[:, 0, 0]), norms)
    squares = np.array([p @ p for p in a])  # the regulation's box test writes gap @ gap
    assert np.array_equal(np.matmul(a[:, None, :], a[:, :, None])[:, 0, 0], squares)


@pytest.mark.parametrize("scenario", ["town-grid", "roundabout-town", "bridge"])
def test_lane_coordinates_headings_and_leaders_as_arrays_are_the_stock_ones(scenario):
    """Every vehicle and object on every lane of the town: local coordinates, headings and on_lane as one lane's own
    methods give them, and the leader the stock neighbour search finds."""
    from highway_env.road.road import Road

    from urbanexp.envs.sim.vector_control import _leaders, lanes_ended

    e = env(scenario, "vector", traffic_density=6.0, obstacle_density=1.0)().unwrapped
    e.reset(seed=2)
    for _ in range(8):
        e.step(e.action_space.sample())
    road, table = e.road, e.road.network.table
    entities = road.vehicles + road.objects
    positions = np.array([v.position for v in entities])
    rows = np.repeat(np.arange(len(table.lanes)), len(entities))
    tiled = np.tile(positions, (len(table.lanes), 1))
    s, r = table.local(rows, tiled)
    expected = np.array([table.lanes[k].local_coordinates(p) for k, p in zip(rows, tiled, strict=True)])
    assert np.array_equal(np.stack([s, r], axis=1), expected)
    headings = [table.lanes[k].heading_at(x) for k, x in zip(rows, s, strict=True)]
    assert np.array_equal(table.heading_at(rows, s), np.array(headings))
    centres = [table.lanes[k].position(x, 0) for k, x in zip(rows, s, strict=True)]
    assert np.array_equal(table.centre_at(rows, s), np.array(centres))
    on = [table.lanes[k].on_lane(p, a, b, margin=1) for k, p, a, b in zip(rows, tiled, s, r, strict=True)]
    assert np.array_equal(table.on_lane(rows, tiled, s, r, 1), np.array(on))
    who = np.tile(np.arange(len(road.vehicles)), len(table.lanes))
    lanes = np.repeat(np.arange(len(table.lanes)), len(road.vehicles))
    _, front = _leaders(table, entities, positions, lanes, who)
    stock = [
        Road.neighbour_vehicles(road, road.vehicles[i], table.indexes[k])[0] for i, k in zip(who, lanes, strict=True)
    ]
    assert [entities[j] if j >= 0 else None for j in front] == stock
    assert sum(f is not None for f in stock) > len(road.vehicles)  # leaders were found, not only empty lanes
    queries = [(road.vehicles[i], table.indexes[k]) for i, k in zip(who, lanes, strict=True)]
    stock_pairs = [Road.neighbour_vehicles(road, v, index) for v, index in queries]
    with road.positions_held():  # MOBIL's searches: the vehicle in front and the one behind, compiled
        compiled = [road.neighbour_vehicles(v, index) for v, index in queries]
    assert compiled == stock_pairs and sum(r is not None for _, r in stock_pairs) > len(road.vehicles)
    ends = 0
    for _ in range(30):  # follow_road's end-of-lane test, for all at once, at each policy step of a drive
        e.step(e.action_space.sample())
        with road.positions_held() as (_, held):
            ended = lanes_ended(road, table, held)
        assert len(ended) >= len(road.vehicles) - 2  # all but the ego and perhaps a hazard
        for j, v in enumerate(road.vehicles):
            if j in ended:
                assert ended[j] == road.network.get_lane(v.target_lane_index).after_end(v.position)
                ends += ended[j]
    assert ends > 0


@pytest.mark.parametrize("scenario", ["town-grid", "roundabout-town", "bridge"])
def test_predicted_paths_and_the_pair_test_as_arrays_are_the_fast_ones(scenario):
    """The regulation's inputs (vector_regulation.py) against fast_road.py's, for every vehicle and pair, each
    policy step of a seeded drive: paths that cross into the next route lane, circular lanes, the ego's own."""
    from urbanexp.envs.sim.fast_road import TownRoad, predict_trajectory
    from urbanexp.envs.sim.vector_regulation import pairs_apart, predicted_paths

    e = env(scenario, "vector", traffic_density=8.0)().unwrapped
    e.reset(seed=1)
    crossings = apart = 0
    for _ in range(40):
        e.step(np.array([0.2, 0.0]))
        road = e.road
        paths = predicted_paths(road.vehicles, road.network)
        for v in road.vehicles:
            positions, headings = predict_trajectory(v)
            assert np.array_equal(paths[id(v)][0], positions) and np.array_equal(paths[id(v)][1], headings)
            lane_of = [
                road.network.get_closest_lane_index(p, h)[:2]
                for p, h in ((positions[0], headings[0]), (positions[-1], headings[-1]))
            ]
            crossings += lane_of[0] != lane_of[1]
        road._boxes = {k: (p.min(axis=0), p.max(axis=0)) for k, (p, _) in paths.items()}  # TownRoad.predict's
        matrix = pairs_apart(road.vehicles, paths)
        expected = [[TownRoad.paths_apart(road, a, b) for b in road.vehicles] for a in road.vehicles]
        assert matrix.tolist() == expected
        apart += int(matrix.sum())
    assert crossings > 0 and 0 < apart < 40 * len(road.vehicles) ** 2  # paths did leave their road; pairs did meet


def test_predicted_paths_along_sine_lanes_are_the_fast_ones():
    """Routes over lanes that are neither straight nor circular (highway-env's roundabout enters and leaves by
    sine lanes): the array walk moves on to the next route lane at the same distance as the stock walk."""
    from highway_env.road.lane import SineLane

    from urbanexp.envs.sim.fast_road import predict_trajectory
    from urbanexp.envs.sim.vector_regulation import predicted_paths

    e = VectorRoundaboutEnv()
    e.reset(seed=1)
    over_sine = 0
    for _ in range(30):
        e.step(1)  # the stock env's discrete action: idle
        road = e.unwrapped.road
        paths = predicted_paths(road.vehicles, road.network)
        for v in road.vehicles:
            positions, headings = predict_trajectory(v)
            assert np.array_equal(paths[id(v)][0], positions) and np.array_equal(paths[id(v)][1], headings)
            route = v.route or [v.lane_index]
            lanes = [road.network.get_lane((*index[:2], index[2] or 0)) for index in route[:2]]
            over_sine += any(isinstance(lane, SineLane) for lane in lanes)
    assert over_sine > 0  # paths did run along sine lanes


def test_a_town_runs_on_the_vector_core():
    e = env("town-grid", "vector")()
    e.reset(seed=0)
    assert isinstance(e.unwrapped.road, VectorTownRoad)
    e.step(e.action_space.sample())


def test_town_grid_traffic_with_yields_and_lane_changes_is_identical_on_both_cores():
    report = compare(
        env("town-grid", "fast", traffic_density=8.0), env("town-grid", "vector", traffic_density=8.0), 0, 60
    )
    assert report.identical, report
    assert report.yield_events > 0 and report.lane_change_events > 0  # both decisions were exercised


@pytest.mark.parametrize("scenario", ["roundabout-town", "bridge"])
def test_a_roundabout_and_a_lane_drop_are_identical_on_both_cores(scenario):
    report = compare(env(scenario, "fast", traffic_density=6.0), env(scenario, "vector", traffic_density=6.0), 0, 40)
    assert report.identical, report
    assert report.vehicles_compared > 0


class FullThrottle(TownEnv):
    """Straight ahead at full throttle, whatever the action; counts the crashes inside each step (the env clears
    the ego's flag and the traffic manager removes the vehicle it hit before the step ends)."""

    crashes = 0

    def step(self, action):
        return super().step(np.array([1.0, 0.0], dtype=np.float32))

    def _simulate(self, action=None) -> None:
        super()._simulate(action)
        self.crashes += sum(v.crashed for v in self.road.vehicles)


def test_a_braking_hazard_and_the_crash_into_it_are_identical_on_both_cores():
    """The lead_brake hazard (its own timers and speed clamp) stops ahead of an ego that never brakes."""
    made = []

    def make(core: str):
        def build():
            params = {"simulation_core": core, "hazard": "lead_brake", "hazard_time": 0.5, "obstacle_density": 1.0}
            made.append(FullThrottle(ScenarioSpec("town-grid", {**params, "collision_ends_episode": False}).resolve()))
            return made[-1]

        return build

    report = compare(make("fast"), make("vector"), seed=0, steps=20)
    assert report.identical, report
    assert made[0].crashes > 0 and made[0].crashes == made[1].crashes


@pytest.mark.parametrize(
    "fast, vector", [(FastIntersectionEnv, VectorIntersectionEnv), (FastRoundaboutEnv, VectorRoundaboutEnv)]
)
def test_stock_highway_env_networks_are_identical_on_both_cores(fast, vector):
    """highway-env's own intersection and roundabout (sine lanes: looked up by the stock method only)."""
    report = compare(fast, vector, seed=1, steps=12)
    assert report.identical, report
    assert report.vehicles_compared > 0


@pytest.mark.parametrize("network", ["grid", "five-way", "bridge", "roundabout-town", "roundabout"])
def test_many_lookups_at_once_return_the_one_by_one_answer(network):
    if network != "roundabout":
        net = build_town(TownSpec(layout=network.replace("-town", ""))).network
    else:
        net = indexed(RoundaboutEnv().road.network)  # has SineLane entries
    rng = np.random.default_rng(0)
    points = rng.uniform(-120, 260, (1500, 2))
    headings = rng.uniform(-np.pi, np.pi, 1500)
    # and points on lane ends, where connectors meet and distances tie
    lanes = [lane for ends in net.graph.values() for group in ends.values() for lane in group]
    ends = np.array([lane.position(s, 0.0) for lane in lanes for s in (0.0, lane.length)])
    ends_heading = np.array([lane.heading_at(s) for lane in lanes for s in (0.0, lane.length)])
    points, headings = np.concatenate([points, ends]), np.concatenate([headings, ends_heading])
    found = net.closest_lane_indices(points, headings)
    assert found == [net.get_closest_lane_index(p, h) for p, h in zip(points, headings, strict=True)]


def test_tied_lanes_go_back_to_the_stock_method_and_the_first_in_network_order_wins():
    """Two lanes on one centre line tie exactly; a third just beside them ties within the slack."""
    net = IndexedRoadNetwork()
    net.add_lane("c", "d", StraightLane([0.0, 0.0], [50.0, 0.0]))
    net.add_lane("a", "b", StraightLane([0.0, 0.0], [50.0, 0.0]))
    net.add_lane("e", "f", StraightLane([0.0, LOOKUP_SLACK / 4], [50.0, LOOKUP_SLACK / 4]))
    net.add_lane("g", "h", StraightLane([0.0, 8.0], [50.0, 8.0]))
    stock = as_stock(net)
    points = np.array([[10.0, 0.0], [10.0, LOOKUP_SLACK / 4], [10.0, 7.0], [60.0, 0.0]])
    headings = np.zeros(len(points))
    d = net.table.distances(points, headings)
    assert (d[:2, :3].max(axis=1) - d[:2, :3].min(axis=1) <= LOOKUP_SLACK).all()  # near-ties, evaluated again
    found = net.closest_lane_indices(points, headings)
    assert found == [stock.get_closest_lane_index(p, h) for p, h in zip(points, headings, strict=True)]
    assert found[0] == ("c", "d", 0) and found[2] == ("g", "h", 0)
