"""The vehicle kinds of a town: the ego, background traffic, scripted hazards and static obstacles."""

from __future__ import annotations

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


class ParkedCar(Obstacle):
    """A car parked at the curb, half in the outer lane."""

    LENGTH = 4.5  # [m]
    WIDTH = 1.9  # [m]


class RoadWorks(Obstacle):
    """A fenced work site blocking one lane."""

    LENGTH = 4.0  # [m]
    WIDTH = 2.5  # [m]
