"""The fast road layer: highway-env's Road and RegulatedRoad with the same behaviour and less work.

- Collisions: one vectorized broad phase over all pairs (the stock spherical pre-check, as a matrix)
  before ``handle_collisions``, which only far pairs skip, and for them it has no effect.
- Regulation: each vehicle's 3 s trajectory is predicted once per regulation step, not once per
  pair; for the ego (a plain kinematic vehicle) by integrating the bicycle model directly instead of
  stepping a deepcopy of it, which copied the whole road each time. Pairs whose predicted paths
  stay farther apart than the stock threshold (boxes around each path) are skipped at once.
- Lane lookups go through ``IndexedRoadNetwork`` (exact, see lane_index.py).
"""

from __future__ import annotations

import numpy as np
from highway_env import utils
from highway_env.road.regulation import RegulatedRoad
from highway_env.road.road import Road
from highway_env.vehicle.controller import ControlledVehicle
from highway_env.vehicle.kinematics import Vehicle

HORIZON, STEP = 3, 0.25  # [s] the stock is_conflict_possible defaults
TIMES = np.arange(STEP, HORIZON, STEP)
DTS = np.diff(np.concatenate(([0.0], TIMES)))


def _close_pairs(road: Road, dt: float) -> np.ndarray:
    """Mask (i, j), i < j, of vehicle pairs that pass the stock spherical collision pre-check."""
    vs = road.vehicles
    pos = np.array([v.position for v in vs])
    diag = np.array([v.diagonal for v in vs])
    speed = np.array([v.speed for v in vs])
    dist = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
    reach = (diag[:, None] + diag[None, :]) / 2 + speed[:, None] * dt
    return np.triu(dist <= reach, 1)


def _close_to_objects(road: Road, dt: float) -> np.ndarray:
    """Mask (vehicle, object) of pairs that pass the stock spherical collision pre-check."""
    vs, objs = road.vehicles, road.objects
    pv = np.array([v.position for v in vs]).reshape(-1, 2)
    po = np.array([o.position for o in objs]).reshape(-1, 2)
    dist = np.linalg.norm(pv[:, None, :] - po[None, :, :], axis=-1)
    reach = (
        np.array([v.diagonal for v in vs])[:, None] + np.array([o.diagonal for o in objs])[None, :]
    ) / 2 + np.array([v.speed for v in vs])[:, None] * dt
    return dist <= reach


class FastRoad(Road):
    """Road.step with a vectorized collision broad phase; same order of handle_collisions calls."""

    def step(self, dt: float) -> None:
        for vehicle in self.vehicles:
            vehicle.step(dt)
        if len(self.vehicles) > 1:
            close = _close_pairs(self, dt)
            for i, j in zip(*np.nonzero(close), strict=False):  # row-major: the stock (i, j) order
                self.vehicles[i].handle_collisions(self.vehicles[j], dt)
        if self.objects:
            close = _close_to_objects(self, dt)
            for i, j in zip(*np.nonzero(close), strict=False):  # row-major: the stock (vehicle, object) order
                self.vehicles[i].handle_collisions(self.objects[j], dt)


def predict_trajectory(v: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Positions (T, 2) and headings (T,) at TIMES, as the stock ``predict_trajectory_constant_speed``.

    Controlled vehicles (IDM traffic) follow their route at constant speed: the stock method, which
    copies nothing. A plain kinematic vehicle (the ego) is integrated here exactly as the stock code's
    deep copy would step: zero acceleration, constant (or zero) steering, crash and speed clamping.
    """
    if isinstance(v, ControlledVehicle) or type(v).step is not Vehicle.step:
        positions, headings = v.predict_trajectory_constant_speed(TIMES)
        return np.asarray(positions, dtype=float), np.asarray(headings, dtype=float)
    steering = 0.0 if v.prediction_type == "zero_steering" else float(v.action["steering"])
    acceleration = 0.0
    position, heading, speed = v.position.copy(), v.heading, v.speed
    impact, crashed = v.impact, v.crashed
    positions, headings = np.empty((len(DTS), 2)), np.empty(len(DTS))
    for k, dt in enumerate(DTS):
        if crashed:
            steering, acceleration = 0.0, -1.0 * speed
        if speed > v.MAX_SPEED:
            acceleration = min(acceleration, 1.0 * (v.MAX_SPEED - speed))
        elif speed < v.MIN_SPEED:
            acceleration = max(acceleration, 1.0 * (v.MIN_SPEED - speed))
        beta = np.arctan(1 / 2 * np.tan(steering))
        position = position + speed * np.array([np.cos(heading + beta), np.sin(heading + beta)]) * dt
        if impact is not None:
            position = position + impact
            crashed, impact = True, None
        heading = heading + speed * np.sin(beta) / (v.LENGTH / 2) * dt
        speed = speed + acceleration * dt
        positions[k], headings[k] = position, heading
    return positions, headings


class TownRoad(RegulatedRoad, FastRoad):
    """RegulatedRoad (junction priorities from lane ``priority``) on the fast layer.

    The method order is TownRoad, RegulatedRoad, FastRoad, Road: regulation runs first in ``step``,
    then FastRoad's vehicle and collision step.
    """

    def enforce_road_rules(self) -> None:
        # Predictions depend on position, speed, steering and route, which regulation never changes:
        # compute each once, with the box around each predicted path for the pairwise pre-filter.
        self._predictions = {id(v): predict_trajectory(v) for v in self.vehicles}
        self._boxes = {key: (p.min(axis=0), p.max(axis=0)) for key, (p, _) in self._predictions.items()}
        super().enforce_road_rules()

    def is_conflict_possible(self, v1, v2, horizon: int = HORIZON, step: float = STEP) -> bool:  # noqa: D102
        (lo1, hi1), (lo2, hi2) = self._boxes[id(v1)], self._boxes[id(v2)]
        gap = np.maximum(np.maximum(lo2 - hi1, lo1 - hi2), 0.0)
        if gap @ gap > v1.LENGTH * v1.LENGTH:  # no two predicted positions come within the stock v1.LENGTH
            return False
        p1, h1 = self._predictions[id(v1)]
        p2, h2 = self._predictions[id(v2)]
        close = np.linalg.norm(p2 - p1, axis=1) <= v1.LENGTH
        for k in np.flatnonzero(close):
            if utils.rotated_rectangles_intersect(
                (p1[k], 1.5 * v1.LENGTH, 0.9 * v1.WIDTH, h1[k]), (p2[k], 1.5 * v2.LENGTH, 0.9 * v2.WIDTH, h2[k])
            ):
                return True
        return False
