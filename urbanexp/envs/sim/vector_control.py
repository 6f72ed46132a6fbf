"""The vector core's decisions: lane-following steering and IDM acceleration of many traffic vehicles at once.

``act_all(road)`` stands for ``Road.act``: first ``follow_road``'s end-of-lane test of every traffic vehicle at once
(``lanes_ended``); in the stock vehicle order it runs each vehicle's decisions that read other vehicles' decisions
or draw from the road's RNG (a hazard's cut-in, ``follow_road``'s next lane, MOBIL's lane change, which reads other
vehicles' target lanes); then, for all of them at once, what reads only positions,
speeds, headings and lanes: the leader on the current and target lanes (``Road.neighbour_vehicles``; IDM reads
no follower), IDM's acceleration and the steering controller (vehicles.py ``ScalarControl``), with the stock
arithmetic, in the stock order: one compiled call (kernels/traffic.py ``commands``) where the loops are on, else on
arrays (lane_table.py ``local``, ``heading_at``, ``on_lane``), so every command is bit-identical to the fast core's.
Nothing moves while the vehicles decide, so deciding them together sees what each saw alone.

Vehicles of other kinds act whole at their place in the order (their act reads no other vehicle's command).
"""

from __future__ import annotations

import functools
from operator import attrgetter

import numpy as np
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Landmark, RoadObject

from urbanexp.envs import kernels
from urbanexp.envs.sim.lane_table import wrap_to_pi
from urbanexp.envs.sim.vehicles import HazardVehicle, ScalarControl

BATCHED_ACTS = (ScalarControl.act, HazardVehicle.act)  # the act methods whose work act_all does
STOCK_LANE_POLICY = IDMVehicle.change_lane_policy
NOT_ZERO = 1e-2  # highway-env's utils.not_zero eps
NEIGHBOUR_MARGIN = 1  # the stock neighbour_vehicles' on_lane margin


def _not_zero(x: np.ndarray) -> np.ndarray:
    return np.where(np.abs(x) > NOT_ZERO, x, np.where(x >= 0, NOT_ZERO, -NOT_ZERO))


def _clip(x: np.ndarray, low, high) -> np.ndarray:
    """``min(max(x, low), high)`` elementwise (vehicles.py ``_clip``)."""
    return np.minimum(np.maximum(x, low), high)


# The vehicle attributes the commands read, gathered once per act (a column each)
COLUMNS = (
    "speed", "heading", "ACC_MAX", "COMFORT_ACC_MAX", "COMFORT_ACC_MIN", "DELTA", "DISTANCE_WANTED", "TIME_WANTED",
    "TAU_PURSUIT", "KP_LATERAL", "KP_HEADING", "LENGTH", "MAX_STEERING_ANGLE",
)  # fmt: skip
_read = attrgetter(*COLUMNS)


def _columns(vehicles: list, table) -> dict[str, np.ndarray]:
    """What the commands read of each vehicle, in one pass: COLUMNS, the table rows of its lane (``current``) and
    of its target lane index (``target``; -1 where the table does not hold that index as written), whether it is
    changing lane, and its IDM speed target (``target_speed``), clipped to its lane's limit where the lane has one."""
    row, by_index = table.row, table.row_of_index
    values = np.array(
        [
            (
                row[id(v.lane)], by_index.get(v.target_lane_index, -1), v.lane_index != v.target_lane_index,
                getattr(v, "target_speed", 0), (limit := v.lane.speed_limit) is not None, limit or 0.0, *_read(v),
            )
            for v in vehicles
        ],
        dtype=float,
    ).reshape(-1, 6 + len(COLUMNS))  # fmt: skip
    cols = {name: values[:, 6 + k] for k, name in enumerate(COLUMNS)}
    cols["current"], cols["target"] = values[:, 0].astype(np.int64), values[:, 1].astype(np.int64)
    cols["changing"] = values[:, 2] != 0
    target, limited, limit = values[:, 3], values[:, 4] != 0, values[:, 5]
    cols["target_speed"] = np.where(limited, _clip(target, 0, limit), target)
    return cols


def act_all(road, entities: list, positions: np.ndarray) -> None:
    """``Road.act`` of ``road`` while its positions are held (FastRoad.positions_held: ``entities``, the vehicles
    then the objects, and their ``positions``): the same commands, the batch at once."""
    table, network = road.network.table, road.network
    batch, ego, hazards = [], [], []
    ended = lanes_ended(road, table, positions)
    for j, v in enumerate(road.vehicles):  # a vehicle's index in road.vehicles is its index among the entities
        known = type(v).act in BATCHED_ACTS and v.road is road
        if not known or id(v.lane) not in table.row:
            v.act()
            continue
        hazard = isinstance(v, HazardVehicle)
        if hazard:
            v.before_act()
        if v.crashed:
            continue  # a crashed vehicle keeps its command (the stock act returns at once)
        if j not in ended:
            v.follow_road()
        elif ended[j]:  # follow_road past the end of its target lane: the next lane (the road's RNG may draw)
            v.target_lane_index = network.next_lane(
                v.target_lane_index, route=v.route, position=v.position, np_random=road.np_random
            )
        # the stock change_lane_policy returns at once, with no effect, while no lane change is under way and its
        # timer has not passed LANE_CHANGE_DELAY (utils.do_every): most calls
        idle = (
            type(v).change_lane_policy is STOCK_LANE_POLICY
            and v.lane_index == v.target_lane_index
            and not v.LANE_CHANGE_DELAY < v.timer
        )
        if v.enable_lane_change and not idle:
            v.change_lane_policy()
        batch.append(v)
        ego.append(j)
        if hazard:
            hazards.append(v)
    if batch:
        commands(road, table, batch, np.array(ego), entities, positions)
    for v in hazards:
        v.after_act()


def lanes_ended(road, table, positions: np.ndarray) -> dict[int, bool]:
    """``follow_road``'s test, ``after_end(position)`` of the target lane, of every traffic vehicle (by its index in
    road.vehicles) whose target lane is a straight or circular lane with the stock after_end, at once; the others
    (hazard vehicles, whose cut-in sets the target lane first) are left to follow_road. A vehicle's target lane and
    position change only in its own turn, so the test before the loop is the one its turn makes."""
    vehicles = road.vehicles
    which = [j for j, v in enumerate(vehicles) if type(v).act is ScalarControl.act and v.road is road]
    if not which:
        return {}
    rows = np.array([table.row_of_index.get(vehicles[j].target_lane_index, -1) for j in which], dtype=np.int64)
    if kernels.runs("ends_passed"):
        tested, passed = kernels.ends_passed(
            *table.geometry, table.length, table.vehicle_length, table.stock_after_end, rows, positions,
            np.array(which), kernels.DOT_ROUNDING,
        )  # fmt: skip
        return {j: p for j, t, p in zip(which, tested.tolist(), passed.tolist(), strict=True) if t}
    tested = rows >= 0
    tested[tested] = table.stock_after_end[rows[tested]]
    which, rows = np.array(which)[tested], rows[tested]
    longitudinal, _ = table.local(rows, positions[which])
    passed = longitudinal > table.length[rows] - table.vehicle_length[rows] / 2
    return dict(zip(which.tolist(), passed.tolist(), strict=True))


def commands(road, table, batch: list, ego: np.ndarray, entities: list, positions: np.ndarray) -> None:
    """ScalarControl.act's steering and acceleration for every vehicle of ``batch`` (entities ``ego``), written to
    its ``action``."""
    cols = _columns(batch, table)
    current, target, changing, target_speed = cols["current"], cols["target"], cols["changing"], cols["target_speed"]
    if (target < 0).any():  # an index the table does not hold as written (get_lane resolves it)
        target = np.array([table.row[id(road.network.get_lane(v.target_lane_index))] for v in batch])
    compiled = kernels.runs("commands") and table.stock_on_lane[current].all() and table.stock_on_lane[target].all()
    if compiled and all(_stock_motion(type(e)) for e in entities):
        landmark = road.held_landmarks()  # the mask MOBIL's searches of this act built, if they ran
        headings = np.array([e.heading for e in entities], dtype=float)
        speeds = np.array([e.speed for e in entities], dtype=float)
        acceleration, steering = kernels.commands(
            *table.geometry, table.width, table.vehicle_length, table.length, table.heading, positions, headings,
            speeds, landmark, ego, current, target, changing, target_speed, cols["COMFORT_ACC_MAX"],
            cols["COMFORT_ACC_MIN"], cols["DELTA"], cols["DISTANCE_WANTED"], cols["TIME_WANTED"], cols["ACC_MAX"],
            cols["TAU_PURSUIT"], cols["KP_LATERAL"], cols["KP_HEADING"], cols["LENGTH"] / 2,
            cols["MAX_STEERING_ANGLE"], NEIGHBOUR_MARGIN, kernels.DOT_ROUNDING,
        )  # fmt: skip
    else:
        # leaders on the current lane of every vehicle and on the target lane of those changing lanes
        rows = np.concatenate([current, target[changing]])
        who = np.concatenate([ego, ego[changing]])
        s, front = _leaders(table, entities, positions, rows, who)
        n = len(batch)
        # lane_distance_to measures on the vehicle's current lane, whichever lane its leader was found on
        acceleration = idm(batch, cols, entities, s[:n], ego, front[:n], np.arange(n), target_speed)
        if changing.any():
            which = np.flatnonzero(changing)
            on_target = idm(batch, cols, entities, s[:n], ego, front[n:], which, target_speed[which])
            acceleration[changing] = np.minimum(acceleration[changing], on_target)
        acceleration = _clip(acceleration, -cols["ACC_MAX"], cols["ACC_MAX"])
        max_steering = cols["MAX_STEERING_ANGLE"]
        steering = _clip(steering_control(table, positions[ego], cols, target), -max_steering, max_steering)
    for v, a, d in zip(batch, acceleration.tolist(), steering.tolist(), strict=True):
        v.action = {"steering": d, "acceleration": a}


@functools.cache
def _stock_motion(kind: type) -> bool:
    """Whether ``kind``'s velocity and direction are highway-env's: speed times (cos, sin) of the heading, what the
    compiled commands compute from the held headings and speeds."""
    return kind.velocity in (Vehicle.velocity, RoadObject.velocity) and kind.direction is RoadObject.direction


def _leaders(table, entities: list, positions, rows, who) -> tuple[np.ndarray, np.ndarray]:
    """For each query (lane ``rows[q]``, the vehicle that is entity ``who[q]``): every entity's longitudinal
    coordinate on the query's lane, and the index of the leader the stock ``neighbour_vehicles`` finds there (-1:
    none). The stock loop over ``road.vehicles + road.objects`` keeps the last entity at the smallest s ahead (s >= the
    vehicle's own) among those on the lane (``on_lane`` with margin 1), landmarks and the vehicle itself left out.
    """
    lanes, inverse = np.unique(rows, return_inverse=True)
    landmark = np.array([isinstance(e, Landmark) for e in entities])
    m = len(entities)
    lane_rows = np.repeat(lanes, m)
    tiled = np.tile(positions, (len(lanes), 1))
    s_all, r_all = table.local(lane_rows, tiled)
    on_all = table.on_lane(lane_rows, tiled, s_all, r_all, NEIGHBOUR_MARGIN).reshape(len(lanes), m)
    s_all = s_all.reshape(len(lanes), m)
    s, on = s_all[inverse], on_all[inverse]
    on &= ~landmark
    on[np.arange(len(who)), who] = False
    own = s[np.arange(len(who)), who]
    ahead = on & (own[:, None] <= s)
    nearest = np.where(ahead, s, np.inf).min(axis=1)
    ties = ahead & (s == nearest[:, None])
    front = np.where(ahead.any(axis=1), m - 1 - np.argmax(ties[:, ::-1], axis=1), -1)
    return s, front


def idm(vehicles, cols, entities, s, ego, front, which, target) -> np.ndarray:
    """ScalarControl.acceleration(ego_vehicle=v, front_vehicle=entities[front[q]]) of each vehicle v =
    vehicles[which[q]], bit for bit. ``cols``: _columns(vehicles, table); ``s[i]``: every entity's longitudinal
    coordinate on vehicle i's current lane (lane_distance_to's lane); ``ego[i]``: vehicle i's entity index;
    ``target[q]``: the speed target of vehicles[which[q]] (``cols["target_speed"]``)."""
    speed, comfort = cols["speed"][which], cols["COMFORT_ACC_MAX"][which]
    free = np.power(np.maximum(speed, 0) / np.abs(_not_zero(target)), cols["DELTA"][which])
    acceleration = comfort * (1 - free)
    has = front >= 0
    if has.any():
        q = np.flatnonzero(has)
        i = which[q]
        ahead = [entities[j] for j in front[q]]
        near = [vehicles[k] for k in i]
        d = s[i, front[q]] - s[i, ego[i]]
        direction = np.array([v.direction for v in near], dtype=float).reshape(-1, 2)
        relative = np.array([v.velocity for v in near], dtype=float).reshape(-1, 2)
        relative = relative - np.array([f.velocity for f in ahead], dtype=float).reshape(-1, 2)
        dv = np.matmul(relative[:, None, :], direction[:, :, None])[:, 0, 0]  # np.dot's rounding (lane_table.py)
        ab = -cols["COMFORT_ACC_MAX"][i] * cols["COMFORT_ACC_MIN"][i]
        v = cols["speed"][i]
        gap = cols["DISTANCE_WANTED"][i] + v * cols["TIME_WANTED"][i] + v * dv / (2 * np.sqrt(ab))
        acceleration[q] -= comfort[q] * np.power(gap / _not_zero(d), 2)
    return acceleration


def steering_control(table, positions: np.ndarray, cols: dict, rows: np.ndarray) -> np.ndarray:
    """ScalarControl.steering_control(v.target_lane_index) of each vehicle at ``positions`` (its target lane:
    ``rows``), bit for bit."""
    speed, heading = cols["speed"], cols["heading"]
    if kernels.runs("steering") and not table.other[rows].any():
        return kernels.steering(
            *table.geometry, table.heading, rows, positions, speed, heading,
            cols["TAU_PURSUIT"], cols["KP_LATERAL"], cols["KP_HEADING"], cols["LENGTH"] / 2,
            cols["MAX_STEERING_ANGLE"], kernels.DOT_ROUNDING,
        )  # fmt: skip
    longitudinal, lateral = table.local(rows, positions)
    future_heading = table.heading_at(rows, longitudinal + speed * cols["TAU_PURSUIT"])
    lateral_speed_command = -cols["KP_LATERAL"] * lateral
    heading_command = np.arcsin(_clip(lateral_speed_command / _not_zero(speed), -1, 1))
    heading_ref = future_heading + _clip(heading_command, -np.pi / 4, np.pi / 4)
    heading_rate_command = cols["KP_HEADING"] * wrap_to_pi(heading_ref - heading)
    slip = np.arcsin(_clip(cols["LENGTH"] / 2 / _not_zero(speed) * heading_rate_command, -1, 1))
    steering = np.arctan(2 * np.tan(slip))
    max_steering = cols["MAX_STEERING_ANGLE"]
    return _clip(steering, -max_steering, max_steering)
