"""The vehicle kinds of a town: the ego, background traffic, scripted hazards and static obstacles."""

from __future__ import annotations

import numpy as np
from highway_env import utils
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Obstacle

HAZARD_BRAKING = -7.0  # [m/s²] of the hard-braking lead vehicle
HAZARD_GAP = 25.0  # [m] ahead of the ego, along its route, where the hazard vehicle starts
HAZARD_HOLD = 2.0  # [s] the braking lead stands still before it drives on


class EgoVehicle(Vehicle):
    """The controlled vehicle: a kinematic bicycle that cannot reverse (no spinning in place to farm reward)."""

    MIN_SPEED = 0.0  # [m/s]
    MAX_SPEED = 20.0  # [m/s]


class TrafficVehicle(IDMVehicle):
    """IDM longitudinal and MOBIL lateral behaviour with urban gaps.

    Class constants, so the stock classes stay untouched."""

    DISTANCE_WANTED = 6.0  # [m] jam distance
    COMFORT_ACC_MAX = 3.0  # [m/s²]
    COMFORT_ACC_MIN = -5.0  # [m/s²]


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
        self.before_act()
        super().act(action)
        self.after_act()

    def before_act(self) -> None:
        """The cut-in: once triggered, steer for the ego's lane (before the IDM/MOBIL decisions)."""
        if self.triggered and self.hazard == "cut_in" and self.cut_into is not None:
            self.enable_lane_change = False  # MOBIL must not undo the cut-in
            self.target_lane_index = self.cut_into
            self.cut_into = None

    def after_act(self) -> None:
        """The braking lead: once triggered, its command overrides IDM's acceleration."""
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


class ParkedCar(Obstacle):
    """A car parked at the curb, half in the outer lane."""

    LENGTH = 4.5  # [m]
    WIDTH = 1.9  # [m]


class RoadWorks(Obstacle):
    """A fenced work site blocking one lane."""

    LENGTH = 4.0  # [m]
    WIDTH = 2.5  # [m]


def _clip(x, low, high):
    """``np.clip`` of one number, without its array machinery (about 5 µs a call): the same value."""
    return min(max(x, low), high)


class ScalarControl:
    """highway-env's IDM/MOBIL step, lane-following steering and IDM acceleration with ``np.clip`` of single
    numbers replaced by ``_clip``: the fast core's traffic (bit-identical to stock's,
    tests/envs/sim/test_equivalence.py). Every other operation, and its order, is the stock code's
    (highway_env/vehicle/behavior.py ``IDMVehicle.act`` and ``acceleration``, controller.py ``steering_control``)."""

    def act(self, action=None) -> None:
        if self.crashed:
            return
        action = {}
        self.follow_road()
        if self.enable_lane_change:
            self.change_lane_policy()
        steering = self.steering_control(self.target_lane_index)
        action["steering"] = _clip(steering, -self.MAX_STEERING_ANGLE, self.MAX_STEERING_ANGLE)
        front, rear = self.road.neighbour_vehicles(self, self.lane_index)
        action["acceleration"] = self.acceleration(ego_vehicle=self, front_vehicle=front, rear_vehicle=rear)
        if self.lane_index != self.target_lane_index:  # changing lane: the slower of the current and target lanes
            front, rear = self.road.neighbour_vehicles(self, self.target_lane_index)
            target = self.acceleration(ego_vehicle=self, front_vehicle=front, rear_vehicle=rear)
            action["acceleration"] = min(action["acceleration"], target)
        action["acceleration"] = _clip(action["acceleration"], -self.ACC_MAX, self.ACC_MAX)
        Vehicle.act(self, action)  # as stock: not ControlledVehicle.act, which would override the command

    def steering_control(self, target_lane_index) -> float:
        target_lane = self.road.network.get_lane(target_lane_index)
        lane_coords = target_lane.local_coordinates(self.position)
        lane_next_coords = lane_coords[0] + self.speed * self.TAU_PURSUIT
        lane_future_heading = target_lane.heading_at(lane_next_coords)
        lateral_speed_command = -self.KP_LATERAL * lane_coords[1]
        heading_command = np.arcsin(_clip(lateral_speed_command / utils.not_zero(self.speed), -1, 1))
        heading_ref = lane_future_heading + _clip(heading_command, -np.pi / 4, np.pi / 4)
        heading_rate_command = self.KP_HEADING * utils.wrap_to_pi(heading_ref - self.heading)
        slip_angle = np.arcsin(_clip(self.LENGTH / 2 / utils.not_zero(self.speed) * heading_rate_command, -1, 1))
        steering_angle = np.arctan(2 * np.tan(slip_angle))
        return float(_clip(steering_angle, -self.MAX_STEERING_ANGLE, self.MAX_STEERING_ANGLE))

    def acceleration(self, ego_vehicle, front_vehicle=None, rear_vehicle=None) -> float:
        if not ego_vehicle or not isinstance(ego_vehicle, Vehicle):
            return 0
        ego_target_speed = getattr(ego_vehicle, "target_speed", 0)
        if ego_vehicle.lane and ego_vehicle.lane.speed_limit is not None:
            ego_target_speed = _clip(ego_target_speed, 0, ego_vehicle.lane.speed_limit)
        acceleration = self.COMFORT_ACC_MAX * (
            1 - np.power(max(ego_vehicle.speed, 0) / abs(utils.not_zero(ego_target_speed)), self.DELTA)
        )
        if front_vehicle:
            d = ego_vehicle.lane_distance_to(front_vehicle)
            acceleration -= self.COMFORT_ACC_MAX * np.power(
                self.desired_gap(ego_vehicle, front_vehicle) / utils.not_zero(d), 2
            )
        return acceleration


class FastTrafficVehicle(ScalarControl, TrafficVehicle):
    """TrafficVehicle on the fast core."""


class FastHazardVehicle(HazardVehicle, FastTrafficVehicle):
    """HazardVehicle on the fast core (its ``act`` runs first and calls ScalarControl's)."""


def traffic_classes(road) -> tuple[type[TrafficVehicle], type[HazardVehicle]]:
    """The (traffic, hazard) vehicle classes of ``road``'s core: the fast ones on the fast road layer."""
    from urbanexp.envs.sim.fast_road import FastRoad

    if isinstance(road, FastRoad):
        return FastTrafficVehicle, FastHazardVehicle
    return TrafficVehicle, HazardVehicle
