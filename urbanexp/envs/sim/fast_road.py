"""The fast road layer: highway-env's Road and RegulatedRoad with the same behaviour and less work.

- Collisions: one vectorized broad phase over all pairs (the stock spherical pre-check, as a matrix)
  before ``handle_collisions``, which only far pairs skip, and for them it has no effect.
- Regulation: each vehicle's 3 s trajectory is predicted once per regulation step, not once per
  pair; for the ego (a plain kinematic vehicle) by integrating the bicycle model directly instead of
  stepping a deepcopy of it, which copied the whole road each time. Pairs whose predicted paths
  stay farther apart than the stock threshold (boxes around each path) are skipped at once.
  The rest go through the stock test's loop as one compiled call (kernels.paths_conflict, with the BLAS's
  rounding of highway-env's rectangle products probed: ``kernels.rectangle_rounding``).
- Neighbour search: while the vehicles act, every vehicle's and object's position is held in one array,
  tested once against every lane of the network (lane_table.py ``LaneTable.maybe_on``), and
  ``neighbour_vehicles`` first drops those that are farther from its searched lanes than their stock
  ``on_lane`` test allows (with a margin of EPS metres for rounding); the rest go through the stock loop,
  in the stock order, with the stock arithmetic.
- Lane lookups go through ``IndexedRoadNetwork`` (exact, see lane_index.py).
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np
from highway_env import utils
from highway_env.road.lane import AbstractLane
from highway_env.road.regulation import RegulatedRoad
from highway_env.road.road import Road
from highway_env.vehicle.controller import ControlledVehicle
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Landmark

from urbanexp.envs import kernels
from urbanexp.envs.sim.lane_index import IndexedRoadNetwork

HORIZON, STEP = 3, 0.25  # [s] the stock is_conflict_possible defaults
TIMES = np.arange(STEP, HORIZON, STEP)
DTS = np.diff(np.concatenate(([0.0], TIMES)))
EPS = 1e-6  # [m] slack of the neighbour pre-filter: rounding differences are about 1e-13 m at town scale
NEIGHBOUR_MARGIN = 1.0  # [m] the stock neighbour_vehicles' on_lane margin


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
    """Road.step with a vectorized collision broad phase; same order of handle_collisions calls.

    Road.act holds the positions of every vehicle and object for ``neighbour_vehicles``' pre-filter
    (nothing moves while the vehicles decide; outside ``act`` the stock search runs unchanged).
    """

    _entities: list | None = None  # self.vehicles + self.objects while act() runs, else None
    _positions: np.ndarray | None = None  # (N, 2) their positions
    _near: np.ndarray | None = None  # (lanes, N) lane_table.py LaneTable.maybe_on of _positions, once while held

    def act(self) -> None:
        with self.positions_held():
            super().act()

    @contextmanager
    def positions_held(self):
        """Hold every vehicle's and object's position for the neighbour pre-filter; nothing may move meanwhile.
        Yields (entities, positions): the vehicles then the objects, and their (N, 2) positions."""
        self._entities = self.vehicles + self.objects
        self._positions = np.array([v.position for v in self._entities], dtype=float).reshape(-1, 2)
        try:
            yield self._entities, self._positions
        finally:
            self._entities = self._positions = self._near = None

    def _search_lanes(self, lane_index) -> list[tuple[AbstractLane, float]]:
        """The stock neighbour_vehicles' (lane, longitudinal offset) list: the lane, then connected ones."""
        lane = self.network.get_lane(lane_index)
        lanes_offsets: list[tuple[AbstractLane, float]] = [(lane, 0)]
        if self.neighbour_vehicles_connected_lanes:
            _from, _to, _id = lane_index
            for next_lanes in self.network.graph.get(_to, {}).values():
                if _id < len(next_lanes):
                    lanes_offsets.append((next_lanes[_id], lane.length))
                elif next_lanes:
                    lanes_offsets.append((next_lanes[0], lane.length))
            for to_dict in self.network.graph.values():
                if _from in to_dict:
                    prev_lanes = to_dict[_from]
                    if _id < len(prev_lanes):
                        prev_lane = prev_lanes[_id]
                    elif prev_lanes:
                        prev_lane = prev_lanes[0]
                    else:
                        continue
                    lanes_offsets.append((prev_lane, -prev_lane.length))
        return lanes_offsets

    def neighbour_vehicles(self, vehicle, lane_index=None):  # noqa: D102
        entities = self._entities
        indexed = isinstance(self.network, IndexedRoadNetwork)
        if entities is None or not indexed or len(entities) != len(self.vehicles) + len(self.objects):
            return super().neighbour_vehicles(vehicle, lane_index)
        lane_index = lane_index or vehicle.lane_index
        if not lane_index:
            return None, None
        lanes_offsets = self._search_lanes(lane_index)
        lane = lanes_offsets[0][0]
        s = lane.local_coordinates(vehicle.position)[0]
        table = self.network.table
        if self._near is None:  # every lane against every held position at once, for all searches of this act
            self._near = table.maybe_on(self._positions, NEIGHBOUR_MARGIN, EPS)
        rows = [table.row.get(id(search_lane)) for search_lane, _ in lanes_offsets]
        if None in rows:  # a lane outside the network's table: no pre-filter
            keep = np.ones(len(entities), dtype=bool)
        else:
            keep = self._near[rows].any(axis=0)
        s_front = s_rear = None
        v_front = v_rear = None
        for k in np.flatnonzero(keep):  # the stock loop over the rest, in the stock order
            v = entities[k]
            if v is vehicle or isinstance(v, Landmark):
                continue
            for search_lane, offset in lanes_offsets:
                s_v, lat_v = search_lane.local_coordinates(v.position)
                if not search_lane.on_lane(v.position, s_v, lat_v, margin=NEIGHBOUR_MARGIN):
                    continue
                s_v += offset
                if s <= s_v and (s_front is None or s_v <= s_front):
                    s_front = s_v
                    v_front = v
                if s_v < s and (s_rear is None or s_v > s_rear):
                    s_rear = s_v
                    v_rear = v
                break  # matched on this lane, no need to check others
        return v_front, v_rear

    def step(self, dt: float) -> None:
        self.step_vehicles(dt)
        if kernels.runs("close_pairs"):
            self._handle_collisions_compiled(dt)
            return
        if len(self.vehicles) > 1:
            close = _close_pairs(self, dt)
            for i, j in zip(*np.nonzero(close), strict=False):  # row-major: the stock (i, j) order
                self.vehicles[i].handle_collisions(self.vehicles[j], dt)
        if self.objects:
            close = _close_to_objects(self, dt)
            for i, j in zip(*np.nonzero(close), strict=False):  # row-major: the stock (vehicle, object) order
                self.vehicles[i].handle_collisions(self.objects[j], dt)

    def _handle_collisions_compiled(self, dt: float) -> None:
        """The collision step of ``step`` with the pre-check in one compiled loop (kernels/traffic.py ``close_pairs``, a
        superset of the pairs that pass the stock pre-check, which handle_collisions makes again)."""
        vs, objs = self.vehicles, self.objects
        if not vs:
            return
        pos = np.array([v.position for v in vs], dtype=float).reshape(-1, 2)
        diag = np.array([v.diagonal for v in vs], dtype=float)
        speed = np.array([v.speed for v in vs], dtype=float)
        if len(vs) > 1:
            for i, j in zip(*kernels.close_pairs(pos, diag, speed, pos, diag, dt, EPS, True), strict=True):
                vs[i].handle_collisions(vs[j], dt)
        if objs:
            po = np.array([o.position for o in objs], dtype=float).reshape(-1, 2)
            do = np.array([o.diagonal for o in objs], dtype=float)
            for i, j in zip(*kernels.close_pairs(pos, diag, speed, po, do, dt, EPS, False), strict=True):
                vs[i].handle_collisions(objs[j], dt)

    def step_vehicles(self, dt: float) -> None:
        """Each vehicle's own step (kinematics, then its lane lookup), in the stock order."""
        for vehicle in self.vehicles:
            vehicle.step(dt)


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
    if kernels.runs("kinematic_path"):
        impact = (0.0, 0.0) if v.impact is None else v.impact
        return kernels.kinematic_path(
            float(v.position[0]), float(v.position[1]), float(v.heading), float(v.speed), steering, bool(v.crashed),
            float(impact[0]), float(impact[1]), v.impact is not None, float(v.MAX_SPEED), float(v.MIN_SPEED),
            v.LENGTH / 2, DTS,
        )  # fmt: skip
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
        self.predict()
        super().enforce_road_rules()

    def predict(self) -> None:
        """Each vehicle's predicted path and the box around it (the pairwise pre-filter's), once per regulation
        step: they depend on position, speed, steering and route, which regulation never changes."""
        self._predictions = self.predicted_paths()
        self._boxes = {key: (p.min(axis=0), p.max(axis=0)) for key, (p, _) in self._predictions.items()}

    def predicted_paths(self) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Each vehicle's ``predict_trajectory``, by ``id``."""
        return {id(v): predict_trajectory(v) for v in self.vehicles}

    def paths_apart(self, v1, v2) -> bool:
        """Whether the boxes around the two predicted paths are farther apart than the stock v1.LENGTH (then no two
        predicted positions come within it)."""
        (lo1, hi1), (lo2, hi2) = self._boxes[id(v1)], self._boxes[id(v2)]
        gap = np.maximum(np.maximum(lo2 - hi1, lo1 - hi2), 0.0)
        return gap @ gap > v1.LENGTH * v1.LENGTH

    def is_conflict_possible(self, v1, v2, horizon: int = HORIZON, step: float = STEP) -> bool:  # noqa: D102
        if self.paths_apart(v1, v2):
            return False
        p1, h1 = self._predictions[id(v1)]
        p2, h2 = self._predictions[id(v2)]
        rounding = kernels.rectangle_rounding()
        if rounding is not None:  # the loop below as one compiled call, bit for bit
            return kernels.paths_conflict(
                p1, h1, 1.5 * v1.LENGTH, 0.9 * v1.WIDTH, p2, h2, 1.5 * v2.LENGTH, 0.9 * v2.WIDTH, v1.LENGTH,
                kernels.DOT_ROUNDING, *rounding,
            )  # fmt: skip
        close = np.linalg.norm(p2 - p1, axis=1) <= v1.LENGTH
        for k in np.flatnonzero(close):
            if utils.rotated_rectangles_intersect(
                (p1[k], 1.5 * v1.LENGTH, 0.9 * v1.WIDTH, h1[k]), (p2[k], 1.5 * v2.LENGTH, 0.9 * v2.WIDTH, h2[k])
            ):
                return True
        return False
