"""Placing static obstacles (parked cars, road works) and spawning scripted hazards (a hard-braking lead, a cut-in)."""

from __future__ import annotations

import numpy as np

from urbanexp.envs.sim.vehicles import HAZARD_GAP, HazardVehicle, ParkedCar, RoadWorks, traffic_classes
from urbanexp.envs.towns.builder import Town, lane_kilometres
from urbanexp.envs.towns.route import Route
from urbanexp.platform.geometry import heading

PARKED_CAR_SHARE = 0.7  # of the placed obstacles that are parked cars; the rest are road works


def place_obstacles(town: Town, road, density: float, rng: np.random.Generator, keep_clear: np.ndarray) -> int:
    """Places ``density`` obstacles per km of lane on road segments (not in junctions), none near ``keep_clear``;
    returns how many it placed, which falls short of the target when the tries run out.

    PARKED_CAR_SHARE (70%) are parked cars, offset 0.8 m towards the curb in the outer lane; 30% road works centred in a
    random lane. Obstacles stay 15 m clear of segment ends and 10 m from each other.
    """
    edges = [e for e in town.road_edges if town.graph.edges[e]["length"] > 40.0]
    target = int(round(density * lane_kilometres(town)))
    placed: list[np.ndarray] = []
    for _ in range(target * 20):
        if len(placed) >= target or not edges:
            break
        a, b = edges[rng.integers(len(edges))]
        length, lanes = town.graph.edges[a, b]["length"], town.graph.edges[a, b]["lanes"]
        parked = rng.random() < PARKED_CAR_SHARE
        lane_id = lanes - 1 if parked else int(rng.integers(lanes))
        lane = town.network.get_lane((a, b, lane_id))
        s = float(rng.uniform(15.0, length - 15.0))
        position = lane.position(s, 0.8 if parked else 0.0)
        if np.linalg.norm(position - keep_clear) < 30.0 or any(np.linalg.norm(position - p) < 10.0 for p in placed):
            continue
        cls = ParkedCar if parked else RoadWorks
        road.objects.append(cls(road, position, heading=lane.heading_at(s)))
        placed.append(position)
    return len(placed)


def spawn_hazard(kind: str, trigger_time: float, road, town: Town, route: Route, ego) -> HazardVehicle | None:
    """The scripted hazard vehicle of ``kind`` (lead_brake or cut_in) ahead of the ego on its route, or None
    where it does not fit (a cut-in needs a second lane beside the ego's)."""
    s = route.start_s + HAZARD_GAP
    position = route.position_at(s)
    ahead = route.position_at(s + 1.0)
    direction = heading(ahead - position)
    lane_index = road.network.get_closest_lane_index(position, direction)
    if kind == "cut_in":
        lanes = town.graph.edges[lane_index[:2]]["lanes"]
        if lanes < 2:
            return None
        ego_lane = lane_index
        lane_index = (*lane_index[:2], 1 - lane_index[2] if lanes == 2 else (lane_index[2] + 1) % lanes)
    lane = road.network.get_lane(lane_index)
    longitudinal = float(lane.local_coordinates(position)[0]) - (15.0 if kind == "cut_in" else 0.0)
    vehicle = traffic_classes(road)[1].make_on_lane(road, lane_index, longitudinal=longitudinal, speed=ego.speed + 1.0)
    vehicle.hazard, vehicle.trigger_time = kind, trigger_time
    vehicle.target_speed = ego.speed + 1.0
    vehicle.plan_route_to(route.nodes[-1])
    if kind == "cut_in":
        vehicle.cut_into = ego_lane
        vehicle.enable_lane_change = False
    road.vehicles.append(vehicle)
    return vehicle
