"""The vector core: the fast road layer with the traffic's decisions, kinematic steps and lane lookups as arrays.

What is batched (per simulation sub-step, all vehicles of the road at once):
- the kinematic bicycle update of ``Vehicle.step`` (highway_env/vehicle/kinematics.py): the same operations in
  the same order on arrays; numpy's array and scalar sin, cos, tan and arctan give the same bits on this build
  (tests/envs/sim/test_vector_core.py checks it), so positions, headings and speeds are bit-identical to fast's;
- the closest-lane lookup after it, for all vehicles at once (lane_table.py ``LaneTable.closest``: the stock
  lane, re-checked by stock code among the near-ties);
- the decisions that read only positions, speeds and lanes: leaders, IDM, the steering controller and route
  following's end-of-lane test (vector_control.py);
- the junction regulation's predicted paths and pair pre-filter (vector_regulation.py): only the pairs whose
  paths' boxes touch are tested one by one.

What stays per vehicle: ``clip_actions`` where it changes a command (a crashed vehicle's, one outside its speed
range; elsewhere it only converts the values to float, which the arrays read as they are), the timers of
IDM and hazard vehicles, the decisions that read other vehicles' decisions or the road's RNG (route following's
next lane, MOBIL's lane changes, whose neighbour searches are compiled loops while the positions are held, a
hazard's cut-in), and the regulation's conflict tests and priorities of the pairs that may meet, which run through
the fast layer's code (its conflict test a compiled loop per pair). Vehicles of kinds whose ``step`` this module
does not know, and roads that record history, step one by one as on the fast layer.
"""

from __future__ import annotations

import numpy as np
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Landmark

from urbanexp.envs import kernels
from urbanexp.envs.sim.fast_road import FastRoad, TownRoad
from urbanexp.envs.sim.lane_index import IndexedRoadNetwork
from urbanexp.envs.sim.vector_control import NEIGHBOUR_MARGIN, act_all
from urbanexp.envs.sim.vector_regulation import Paths, pairs_apart, predicted_paths, release_yielding, resolve_conflict
from urbanexp.envs.sim.vehicles import HazardVehicle


# The step methods whose work this module does for many vehicles at once: the vehicle's own bookkeeping before
# and after the kinematic update of Vehicle.step (HazardVehicle's super() reaches IDMVehicle.step, then
# Vehicle.step).
def _before_idm(v: IDMVehicle, dt: float) -> None:
    v.timer += dt


def _before_hazard(v: HazardVehicle, dt: float) -> None:
    v.elapsed += dt
    v.timer += dt


def _after_hazard(v: HazardVehicle) -> None:
    v.speed = max(v.speed, 0.0)


BATCHED_STEPS = {
    Vehicle.step: (None, None),
    IDMVehicle.step: (_before_idm, None),
    HazardVehicle.step: (_before_hazard, _after_hazard),
}


def step_kinematics(vehicles: list, dt: float) -> None:
    """``Vehicle.step`` (clip, bicycle update, impact, lane lookup) of every vehicle, the arithmetic on arrays."""
    speed = np.array([v.speed for v in vehicles], dtype=float)
    clip = [
        v
        for v, s in zip(vehicles, speed.tolist(), strict=True)
        if not (v.MIN_SPEED <= s <= v.MAX_SPEED) or v.crashed or type(v).clip_actions is not Vehicle.clip_actions
    ]
    for v in clip:  # the stock clip_actions changes only these commands (elsewhere it converts them to float)
        v.clip_actions()
    steering = np.array([v.action["steering"] for v in vehicles], dtype=float)
    acceleration = np.array([v.action["acceleration"] for v in vehicles], dtype=float)
    heading = np.array([v.heading for v in vehicles], dtype=float)
    half_length = np.array([v.LENGTH / 2 for v in vehicles], dtype=float)
    if kernels.runs("bicycle"):
        velocity, heading, speed = kernels.bicycle(steering, acceleration, heading, speed, half_length, dt)
    else:
        beta = np.arctan(1 / 2 * np.tan(steering))
        course = heading + beta
        velocity = speed[:, None] * np.stack([np.cos(course), np.sin(course)], axis=1)
        heading = heading + speed * np.sin(beta) / half_length * dt
        speed = speed + acceleration * dt
    moved = velocity * dt
    for v, d, h, s in zip(vehicles, moved, heading, speed.tolist(), strict=True):
        v.position += d  # in place, as stock: whoever holds the array sees the move
        if v.impact is not None:
            v.position += v.impact
            v.crashed = True
            v.impact = None
        v.heading, v.speed = h, s  # the speed a Python float: the scalar code that reads it runs faster on one
    position = np.array([v.position for v in vehicles], dtype=float).reshape(-1, 2)
    network = vehicles[0].road.network
    if isinstance(network, IndexedRoadNetwork):
        table = network.table
        for v, k in zip(vehicles, table.closest(position, heading), strict=True):
            v.lane_index, v.lane = table.indexes[k], table.lanes[k]
        return
    for v in vehicles:
        v.lane_index = network.get_closest_lane_index(v.position, v.heading)
        v.lane = network.get_lane(v.lane_index)


class VectorSteps:
    """A fast road layer whose traffic decides (vector_control.py ``act_all``) and steps (``step_kinematics``) as
    arrays.

    Each vehicle's step reads only its own state and the network, so stepping the others first (kinds this module
    does not know, each with its own ``step``) changes nothing for the batched ones."""

    _held_of: np.ndarray | None = None  # the held positions that _held_index describes
    _landmarks_of: np.ndarray | None = None  # the held positions that _held_landmark describes

    def held_landmarks(self) -> np.ndarray:
        """Which of the held entities are landmarks (every search skips them), once per held positions: MOBIL's
        searches and the commands (vector_control.py) read the same mask."""
        if self._landmarks_of is not self._positions:
            self._landmarks_of = self._positions
            self._held_landmark = np.array([isinstance(e, Landmark) for e in self._entities], dtype=bool)
        return self._held_landmark

    def act(self) -> None:
        if self.neighbour_vehicles_connected_lanes or not isinstance(self.network, IndexedRoadNetwork):
            super().act()  # searches over connected lanes stay on the fast layer's scalar path
            return
        with self.positions_held() as (entities, positions):
            act_all(self, entities, positions)

    def neighbour_vehicles(self, vehicle, lane_index=None):  # noqa: D102
        """While the positions are held (MOBIL's searches in ``act``): the stock search as one compiled loop over
        the held positions (kernels/traffic.py ``neighbours``), for lanes of the stock on_lane; else the fast
        layer's."""
        positions, lane_index = self._positions, lane_index or vehicle.lane_index
        table = getattr(self.network, "table", None)
        row = None if table is None else table.row_of_index.get(lane_index)  # no lane id: the fast layer
        searched = positions is not None and not self.neighbour_vehicles_connected_lanes and kernels.runs("neighbours")
        if not searched or row is None or not table.stock_on_lane[row]:
            return super().neighbour_vehicles(vehicle, lane_index)
        if self._held_of is not positions:
            self._held_of = positions
            self._held_index = {id(e): k for k, e in enumerate(self._entities)}
        who = self._held_index.get(id(vehicle))
        if who is None:
            return super().neighbour_vehicles(vehicle, lane_index)
        front, rear = kernels.neighbours(
            *table.geometry, table.width, table.vehicle_length, table.length, row, positions, self.held_landmarks(),
            who, NEIGHBOUR_MARGIN, kernels.DOT_ROUNDING,
        )  # fmt: skip
        entities = self._entities
        return (entities[front] if front >= 0 else None), (entities[rear] if rear >= 0 else None)

    def step_vehicles(self, dt: float) -> None:
        batched, hooks = [], []
        for v in self.vehicles:
            hook = BATCHED_STEPS.get(type(v).step) if not self.record_history and v.road is self else None
            if hook is None:
                v.step(dt)  # a kind this module does not know: its own step, as on the fast layer
                continue
            before, after = hook
            if before is not None:
                before(v, dt)
            batched.append(v)
            hooks.append(after)
        if batched:
            step_kinematics(batched, dt)
        for v, after in zip(batched, hooks, strict=True):
            if after is not None:
                after(v)


class VectorRoad(VectorSteps, FastRoad):
    """FastRoad (no junction regulation) on the vector core."""


class VectorTownRoad(VectorSteps, TownRoad):
    """TownRoad (RegulatedRoad's junction priorities) on the vector core: the predicted paths and the pairs' box
    pre-filter as arrays (vector_regulation.py), and only the pairs that pass the pre-filter tested one by one (in
    the stock order); the conflicts and who yields as on TownRoad."""

    def enforce_road_rules(self) -> None:
        self._apart = None  # the pairs' box test, on the first pair this regulation step tests
        if not isinstance(self.network, IndexedRoadNetwork):
            super().enforce_road_rules()
            return
        self.predict()
        release_yielding(self)
        vehicles = self.vehicles
        if len(vehicles) < 2:
            return
        self._apart = pairs_apart(vehicles, self._predictions)
        self._place = {id(v): i for i, v in enumerate(vehicles)}
        # Nothing the loop writes (a yielding vehicle's target speed and colour) is read by a conflict test or a
        # priority, so the pairs apart, which the stock loop would test and skip, are left out before it.
        for i, j in zip(*np.nonzero(np.triu(~self._apart, 1)), strict=True):  # row-major: the stock (i, j) order
            resolve_conflict(self, vehicles[i], vehicles[j])

    def predict(self) -> None:
        if not isinstance(self.network, IndexedRoadNetwork):
            super().predict()
            return
        self._predictions = self.predicted_paths()  # the boxes around them: pairs_apart's, for all pairs at once

    def predicted_paths(self) -> Paths:
        if not isinstance(self.network, IndexedRoadNetwork):
            return super().predicted_paths()
        return predicted_paths(self.vehicles, self.network)

    def paths_apart(self, v1, v2) -> bool:
        if self._apart is None:
            self._apart = pairs_apart(self.vehicles, self._predictions)
            self._place = {id(v): i for i, v in enumerate(self.vehicles)}
        return bool(self._apart[self._place[id(v1)], self._place[id(v2)]])
