"""Static obstacles (parked cars, road works) and scripted hazards (a hard-braking lead, a cut-in)."""

from __future__ import annotations

import numpy as np
from highway_env.vehicle.objects import Obstacle

from urbanexp.envs.route import Route
from urbanexp.envs.town_builder import Town
from urbanexp.envs.traffic import TrafficVehicle, lane_kilometres

HAZARD_BRAKING = -7.0  # [m/s²] of the hard-braking lead vehicle
HAZARD_GAP = 25.0  # [m] ahead of the ego, along its route, where the hazard vehicle starts
HAZARD_HOLD = 2.0  # [s] the braking lead stands still before it drives on


class ParkedCar(Obstacle):
    """A car parked at the curb, half in the outer lane."""

    LENGTH = 4.5  # [m]
    WIDTH = 1.9  # [m]


class RoadWorks(Obstacle):
    """A fenced work site blocking one lane."""

    LENGTH = 4.0  # [m]
    WIDTH = 2.5  # [m]


def place_obstacles(town: Town, road, density: float, rng: np.random.Generator, keep_clear: np.ndarray) -> None:
    """``density`` obstacles per km of lane on road segments (not in junctions), none near ``keep_clear``.

    70% are parked cars, offset 0.8 m towards the curb in the outer lane; 30% road works centred in a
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
        parked = rng.random() < 0.7
        lane_id = lanes - 1 if parked else int(rng.integers(lanes))
        lane = town.network.get_lane((a, b, lane_id))
        s = float(rng.uniform(15.0, length - 15.0))
        position = lane.position(s, 0.8 if parked else 0.0)
        if np.linalg.norm(position - keep_clear) < 30.0 or any(np.linalg.norm(position - p) < 10.0 for p in placed):
            continue
        cls = ParkedCar if parked else RoadWorks
        road.objects.append(cls(road, position, heading=lane.heading_at(s)))
        placed.append(position)


class HazardVehicle(TrafficVehicle):
    """A traffic vehicle that, ``trigger_time`` seconds into the episode, brakes hard or cuts in.

    The braking lead decelerates at HAZARD_BRAKING to a standstill, waits HAZARD_HOLD seconds and then
    drives on under IDM; the cut-in vehicle steers into the ego's lane without checking the gap.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.hazard = "lead_brake"
        self.trigger_time = 3.0  # [s]
        self.cut_into: tuple | None = None  # lane index to cut into
        self.elapsed = 0.0  # [s]
        self.stopped_at: float | None = None  # [s] when the braking lead came to rest

    @property
    def triggered(self) -> bool:
        return self.elapsed >= self.trigger_time

    def act(self, action=None) -> None:
        if self.triggered and self.hazard == "cut_in" and self.cut_into is not None:
            self.enable_lane_change = False  # MOBIL must not undo the cut-in
            self.target_lane_index = self.cut_into
            self.cut_into = None
        super().act(action)
        if self.triggered and self.hazard == "lead_brake" and not self.crashed:
            if self.stopped_at is None and self.speed <= 0.0:
                self.stopped_at = self.elapsed
            if self.stopped_at is None:
                self.action["acceleration"] = HAZARD_BRAKING
            elif self.elapsed < self.stopped_at + HAZARD_HOLD:
                self.action["acceleration"] = 0.0

    def step(self, dt: float) -> None:
        self.elapsed += dt
        super().step(dt)
        self.speed = max(self.speed, 0.0)


def spawn_hazard(kind: str, trigger_time: float, road, town: Town, route: Route, ego) -> HazardVehicle | None:
    """The scripted hazard vehicle of ``kind`` (lead_brake or cut_in) ahead of the ego on its route."""
    s = route.start_s + HAZARD_GAP
    position = route.position_at(s)
    ahead = route.position_at(s + 1.0)
    heading = float(np.arctan2(*(ahead - position)[::-1]))
    lane_index = road.network.get_closest_lane_index(position, heading)
    if kind == "cut_in":
        lanes = town.graph.edges[lane_index[:2]]["lanes"]
        if lanes < 2:
            return None
        ego_lane = lane_index
        lane_index = (*lane_index[:2], 1 - lane_index[2] if lanes == 2 else (lane_index[2] + 1) % lanes)
    lane = road.network.get_lane(lane_index)
    longitudinal = float(lane.local_coordinates(position)[0]) - (15.0 if kind == "cut_in" else 0.0)
    vehicle = HazardVehicle.make_on_lane(road, lane_index, longitudinal=longitudinal, speed=ego.speed + 1.0)
    vehicle.hazard, vehicle.trigger_time = kind, trigger_time
    vehicle.target_speed = ego.speed + 1.0
    vehicle.plan_route_to(route.nodes[-1])
    if kind == "cut_in":
        vehicle.cut_into = ego_lane
        vehicle.enable_lane_change = False
    road.vehicles.append(vehicle)
    return vehicle
