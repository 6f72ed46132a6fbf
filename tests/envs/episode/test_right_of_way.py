"""The right of way: the rule (platform/right_of_way.py), the town's conflicts, and yield violations on scripted
drives through town-grid's junction J00 (east-west has priority 3, north-south 1) with one priority vehicle."""

import numpy as np
import pytest

from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.envs.episode.metrics import EpisodeMetrics
from urbanexp.envs.episode.right_of_way import (
    CONFLICT_TIME_CAP,
    JUNCTION_HORIZON,
    JunctionAhead,
    JunctionEntries,
    JunctionStep,
    arrivals,
    conflict_map,
    junction_ahead,
    route_lanes,
)
from urbanexp.envs.sim.fast_road import TownRoad
from urbanexp.envs.sim.vehicles import EgoVehicle, traffic_classes
from urbanexp.envs.towns.layouts import build_town
from urbanexp.envs.towns.route import Route, _polyline
from urbanexp.platform import observations as schema
from urbanexp.platform.right_of_way import PASSED_MARGIN, YIELD_GAP_TIME, arrival_time, must_give_way

SCENARIO = ScenarioSpec("town-grid").resolve()
TOWN = build_town(SCENARIO.town)
CONFLICTS = conflict_map(TOWN)
MINOR_IN, MAJOR_IN = ("J01:N:out", "J00:S:in", 0), ("J10:W:out", "J00:E:in", 0)  # 126 m approaches to J00
MINOR_ROUTE = ["J01:N:out", "J00:S:in", "J00:N:out"]  # straight on, north
MAJOR_ROUTE = ["J10:W:out", "J00:E:in", "J00:W:out"]  # straight on, west
SUBSTEPS, DT = 3, 1 / 15  # the scenario's 15 Hz simulation under its 5 Hz policy


def test_the_rule_gives_way_only_to_higher_priority_within_the_gap():
    assert must_give_way(1, [(3, YIELD_GAP_TIME)]) and must_give_way(1, [(2, 0.0)])
    assert not must_give_way(1, [(3, YIELD_GAP_TIME + 0.1)])  # far enough away
    assert not must_give_way(3, [(3, 0.0), (1, 0.0)])  # equal or lower priority
    assert not must_give_way(1, [])
    assert arrival_time(20.0, 10.0) == 2.0 and arrival_time(-0.5, 10.0) == 0.0  # on the point
    assert arrival_time(-PASSED_MARGIN - 0.1, 10.0) == np.inf  # cleared it
    assert arrival_time(1.0, 0.0) == 2.0  # a standing vehicle creeps at CREEP_SPEED


def test_the_minor_road_gives_way_to_the_major_one_and_the_major_to_no_one():
    minor_priority, minor = CONFLICTS[("J00:S:in", "J00:N:out")]
    major_priority, major = CONFLICTS[("J00:E:in", "J00:W:out")]
    assert (minor_priority, major_priority) == (1, 3) and major == ()
    crossing = {c.edge: c for c in minor}
    assert {("J00:E:in", "J00:W:out"), ("J00:W:in", "J00:E:out")} <= set(crossing)
    # the crossing lies about in the box's middle, 12 m mouth to centre, a lane (4 m) off it
    assert 6.0 < crossing[("J00:E:in", "J00:W:out")].at < 18.0
    assert all(c.edge[0] != "J00:S:in" for c in minor)  # the ego's own approach is following, not a conflict
    # a long turn off the major road gives way to the oncoming major straight
    assert ("J00:W:in", "J00:E:out") in {c.edge for c in CONFLICTS[("J00:E:in", "J00:S:out")][1]}


def drive(ego_lane, ego_route, other_lane, other_route, ego_start, other_start, policy, ego_lateral=0.0):
    """Steps a road with the ego (``ego_lateral`` m left of its lane's centre) and one traffic vehicle;
    ``policy(ego, other) -> acceleration``. Returns the metrics' junction counts and every JunctionStep with an
    entry."""
    road = TownRoad(network=TOWN.network, np_random=np.random.default_rng(0))
    lane = TOWN.network.get_lane(ego_lane)
    ego = EgoVehicle(road, lane.position(ego_start, ego_lateral), heading=lane.heading_at(ego_start), speed=8.0)
    other = traffic_classes(road)[0].make_on_lane(road, other_lane, longitudinal=other_start, speed=10.0)
    other.target_speed = 10.0
    other.plan_route_to(other_route[-1])
    road.vehicles += [ego, other]
    entries, metrics = JunctionEntries(CONFLICTS), EpisodeMetrics(SCENARIO.vehicle, SCENARIO.near_miss_ttc)
    entered = []
    for _ in range(60):  # 12 s
        ego.act({"acceleration": policy(ego, other), "steering": 0.0})
        for _ in range(SUBSTEPS):
            road.act()
            road.step(DT)
        junction = entries.step(ego, road.vehicles, ego_route)
        metrics.update(
            dt=0.2, distance=0.0, v0=ego.speed, v1=ego.speed, acceleration=0.0, jerk=0.0, yaw_rate=0.0,
            min_ttc=np.inf, crashed=False, speeding=False, off_road=False, wrong_way=False, junction=junction,
        )  # fmt: skip
        if junction.entered:
            entered.append(junction)
    return metrics, entered


def forces_its_way(ego, other):
    return 0.0  # keeps its 8 m/s


def waits_for_the_gap(ego, other):
    """Stops before the mouth until the priority vehicle has cleared the box (it is past x = -12 m, the west
    mouth), then goes."""
    to_mouth = 12.0 - ego.position[1]  # the ego heads north (-y) towards the south mouth at y = 12
    if other.position[0] > -12.0 and to_mouth < 10.0:
        return -8.0 if ego.speed > 0.05 else 0.0
    return 2.0


def test_forcing_its_way_off_the_minor_road_is_a_violation():
    # the ego reaches the mouth in 2.5 s; so does the priority vehicle, 10 m before the crossing
    metrics, entered = drive(MINOR_IN, MINOR_ROUTE, MAJOR_IN, MAJOR_ROUTE, 106.0, 101.0, forces_its_way)
    assert entered == [JunctionStep(entered=True, violation=True, in_violated=True)]
    assert (metrics.junction_entries, metrics.yield_violations) == (1, 1)
    assert metrics.kpis()["kpi_policy_compliance"] == 0.0  # its one junction entry broke the rule


def test_waiting_for_the_gap_is_none():
    metrics, entered = drive(MINOR_IN, MINOR_ROUTE, MAJOR_IN, MAJOR_ROUTE, 106.0, 101.0, waits_for_the_gap)
    assert [j.violation for j in entered] == [False]
    assert (metrics.junction_entries, metrics.yield_violations) == (1, 0)
    assert metrics.kpis()["kpi_policy_compliance"] == 1.0


def test_the_priority_road_needs_not_yield():
    # the ego on the major road, the other vehicle on the minor one, both reaching the box together
    metrics, entered = drive(
        MAJOR_IN, MAJOR_ROUTE, MINOR_IN, MINOR_ROUTE, 106.0, 101.0, lambda ego, other: 0.0
    )  # fmt: skip
    assert (metrics.junction_entries, metrics.yield_violations) == (1, 0)


def test_a_crossing_off_the_centre_line_is_one_entry_whatever_lane_the_lookup_gives():
    # Half a metre off the centre line, the closest-lane lookup gives the connectors of the other mouths near the
    # box's exit (they all join J00:W:out), and a minor road's connector, judged as the ego's lane, would have the
    # priority vehicle following the ego on its own lane to give way to: one crossing, no violation.
    metrics, entered = drive(MAJOR_IN, MAJOR_ROUTE, MAJOR_IN, MAJOR_ROUTE, 106.0, 88.0, forces_its_way, 0.5)
    assert (metrics.junction_entries, metrics.yield_violations) == (1, 0)
    assert entered == [JunctionStep(entered=True)]


def test_a_vehicle_is_timed_on_the_lane_it_follows_not_the_one_the_lookup_gives():
    road = TownRoad(network=TOWN.network, np_random=np.random.default_rng(0))
    straight = ("J00:E:in", "J00:W:out", 0)
    lane = TOWN.network.get_lane(straight)
    other = traffic_classes(road)[0](road, lane.position(2.0, 0.4), heading=lane.heading_at(2.0), speed=10.0)
    other.target_lane_index = straight
    assert other.lane_index[:2] != straight[:2]  # 2 m into the box, the lookup gives the mouth's left turn
    crossing = {c.edge: c for c in CONFLICTS[("J00:S:in", "J00:N:out")][1]}[straight[:2]]
    found = arrivals(CONFLICTS[("J00:S:in", "J00:N:out")][1], [other], ego=None)
    assert found == [(3, pytest.approx((crossing.at - 2.0) / 10.0))]


@pytest.mark.parametrize("name", ["roundabout-town", "skewed-crossing", "five-way", "mixed-town"])
def test_every_junction_town_has_lanes_to_give_way_to(name):
    conflicts = conflict_map(build_town(ScenarioSpec(name).resolve().town))
    assert conflicts and any(c for _, c in conflicts.values())
    for priority, cs in conflicts.values():
        assert all(c.priority > priority for c in cs)


def ahead(ego_lane, ego_route, other_lane, other_route, ego_start, other_start):
    """JunctionAhead of the ego ``ego_start`` m along its first route lane, one traffic vehicle at 10 m/s."""
    road = TownRoad(network=TOWN.network, np_random=np.random.default_rng(0))
    lane = TOWN.network.get_lane(ego_lane)
    ego = EgoVehicle(road, lane.position(ego_start, 0.0), heading=lane.heading_at(ego_start), speed=8.0)
    other = traffic_classes(road)[0].make_on_lane(road, other_lane, longitudinal=other_start, speed=10.0)
    other.plan_route_to(other_route[-1])
    road.vehicles += [ego, other]
    points, s = _polyline(TOWN, ego_route, 0)
    lanes = route_lanes(TOWN, Route(ego_route, 0, points, s, ego_start, float(s[-1])))
    return junction_ahead(lanes, ego_start, CONFLICTS, road.vehicles, ego), lanes


def test_the_telemetry_says_how_far_the_junction_is_whether_to_give_way_and_when_the_priority_car_arrives():
    found, lanes = ahead(MINOR_IN, MINOR_ROUTE, MAJOR_IN, MAJOR_ROUTE, 106.0, 101.0)
    crossing = {c.edge: c for c in CONFLICTS[("J00:S:in", "J00:N:out")][1]}[("J00:E:in", "J00:W:out")]
    assert found.distance == pytest.approx(126.0 - 106.0)  # to the mouth
    assert found.give_way
    assert found.conflict_time == pytest.approx((126.0 - 101.0 + crossing.at) / 10.0)  # 25 m to its mouth, then in
    assert lanes.priority_at(np.array([100.0, 130.0])).tolist() == [1, 1]  # the minor road and its straight on
    # the ego on the priority road needs not give way, whoever comes
    found, lanes = ahead(MAJOR_IN, MAJOR_ROUTE, MINOR_IN, MINOR_ROUTE, 106.0, 101.0)
    assert found == JunctionAhead(distance=pytest.approx(20.0), give_way=False, conflict_time=CONFLICT_TIME_CAP)
    assert lanes.priority_at(np.array([100.0])).tolist() == [3]


def test_a_town_grid_episode_observes_the_right_of_way():
    # seed 3's route runs along the priority road (priority 3) into a junction 62 m ahead, through it, and on
    env = make_env(ScenarioSpec("town-grid"))
    obs, _ = env.reset(seed=3)
    layout = schema.telemetry_layout_for(obs["telemetry"].shape[0])
    distances, give_way = [], set()
    for _ in range(60):
        obs, *_ = env.step(np.array([0.3, 0.0], dtype=np.float32))
        tel = obs["telemetry"]
        distances.append(float(tel[layout.index("junction_distance")]))
        assert 0.0 <= tel[layout.index("conflict_time")] <= CONFLICT_TIME_CAP
        give_way.add(float(tel[layout.index("give_way")]))
    reached = distances.index(0.0)  # it gets there: 0 while in the junction
    assert 40.0 < distances[0] < 70.0 and np.all(np.diff(distances[: reached + 1]) <= 0.0)
    assert distances[-1] > distances[reached] and max(distances) <= JUNCTION_HORIZON  # beyond it, the next one
    assert give_way == {0.0}  # on the priority road it gives way to no one
    nodes = obs["graph"]["nodes"]
    priorities = nodes[obs["graph"]["mask"] > 0, schema.node_layout().index("priority")]
    assert 3.0 in priorities.tolist()  # the road nodes carry their lane's priority, unscaled
