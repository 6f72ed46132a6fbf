"""Background traffic: IDM/MOBIL vehicles on routes to the town's exits, kept at a set density."""

from __future__ import annotations

import numpy as np
from highway_env.vehicle.kinematics import Vehicle

from urbanexp.envs.sim.fast_road import TownRoad
from urbanexp.envs.sim.vehicles import traffic_classes
from urbanexp.envs.towns.builder import Town, lane_kilometres


class TrafficManager:
    """Spawns vehicles at a density of vehicles per km of lane and replaces those that leave the town."""

    def __init__(
        self,
        town: Town,
        density: float,
        rng: np.random.Generator,
        friction: float = 1.0,
        speed_quantiles: tuple[float, ...] = (),
    ) -> None:
        self.town = town
        # [m/s] desired speeds p0..p100 (evenly spaced) to draw each vehicle's from; () for 80-100% of the limit
        self.speed_quantiles = np.asarray(speed_quantiles, dtype=float)
        self.rng = rng
        self.friction = friction  # scales every vehicle's acceleration and braking limits (rain)
        self.target = int(round(density * lane_kilometres(town)))
        self.sinks = [n for n in town.graph.nodes if town.graph.out_degree(n) == 0]

    def populate(self, road: TownRoad, ego: Vehicle) -> int:
        """Spawns vehicles until ``target`` others are on the road or the tries run out; returns how many it spawned."""
        before = len(road.vehicles)
        edges = list(self.town.road_edges)
        lengths = np.array([self.town.graph.edges[e]["length"] for e in edges])
        for _ in range(self.target * 10):
            if len(road.vehicles) - 1 >= self.target:
                break
            a, b = edges[self.rng.choice(len(edges), p=lengths / lengths.sum())]
            self._try_spawn(
                road, ego, (a, b), float(self.rng.uniform(5.0, self.town.graph.edges[a, b]["length"] - 5.0))
            )
        return len(road.vehicles) - before

    def step(self, road: TownRoad, ego: Vehicle) -> None:
        """Remove crashed vehicles and those at a town exit, then refill at the entries."""
        road.vehicles = [v for v in road.vehicles if v is ego or not (v.crashed or self._leaving(v))]
        missing = self.target - (len(road.vehicles) - 1)
        for _ in range(max(missing, 0)):
            source = self.town.sources[self.rng.integers(len(self.town.sources))]
            self._try_spawn(road, ego, source, 2.0)

    def desired_speed(self) -> float:
        """A desired speed [m/s] drawn from the recorded distribution (inverse CDF between its quantiles)."""
        q = self.speed_quantiles
        return float(np.interp(self.rng.random(), np.linspace(0.0, 1.0, len(q)), q))

    def _leaving(self, v: Vehicle) -> bool:
        return v.lane_index[1] in self.sinks and v.lane.local_coordinates(v.position)[0] > v.lane.length - 6.0

    def _try_spawn(self, road: TownRoad, ego: Vehicle, edge: tuple[str, str], longitudinal: float) -> None:
        lanes = self.town.graph.edges[edge]["lanes"]
        lane_index = (edge[0], edge[1], int(self.rng.integers(lanes)))
        lane = self.town.network.get_lane(lane_index)
        position = lane.position(longitudinal, 0.0)
        if np.linalg.norm(position - ego.position) < 30.0:
            return
        if any(np.linalg.norm(position - v.position) < 12.0 for v in (*road.vehicles, *road.objects)):
            return
        if len(self.speed_quantiles):
            desired = min(self.desired_speed(), lane.speed_limit)  # recorded speeds, never above the lane's limit
            speed = float(self.rng.uniform(0.6, 0.9) * desired)
        else:
            speed = float(self.rng.uniform(0.6, 0.9) * lane.speed_limit)
        vehicle = traffic_classes(road)[0].make_on_lane(road, lane_index, longitudinal=longitudinal, speed=speed)
        if len(self.speed_quantiles):
            vehicle.target_speed = desired
        else:
            vehicle.target_speed = float(self.rng.uniform(0.8, 1.0) * lane.speed_limit)
        vehicle.plan_route_to(self.sinks[self.rng.integers(len(self.sinks))])
        vehicle.randomize_behavior()
        if self.friction < 1.0:
            vehicle.ACC_MAX = vehicle.ACC_MAX * self.friction
            vehicle.COMFORT_ACC_MAX = vehicle.COMFORT_ACC_MAX * self.friction
            vehicle.COMFORT_ACC_MIN = vehicle.COMFORT_ACC_MIN * self.friction
        road.vehicles.append(vehicle)
