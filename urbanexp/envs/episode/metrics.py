"""Episode metrics, accumulated by the env once per policy step and returned when an episode ends."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from highway_env.vehicle.kinematics import Vehicle

from urbanexp.envs.config import DENSITY_LEVELS, OBSTACLES_PER_LEVEL, TRAFFIC_PER_LEVEL, VehicleModelConfig
from urbanexp.envs.episode.right_of_way import JunctionStep

G = 9.81  # [m/s²]
# The safety KPIs (docs/records.md "Safety KPIs"): the time scales that define them.
THREAT_TTC_FACTOR = 2.0  # a threat begins when the time-to-collision falls below this × near_miss_ttc (3 s)
MITIGATION_WINDOW = 2.0  # [s] a near miss followed by a collision within this long was not mitigated
EMERGENCY_WINDOW = 5.0  # [s] after a scripted hazard strikes, in which a collision fails the emergency


# How a collision happened (records' ``first_collision``): the other party's heading against the ego's.
SAME_DIRECTION = np.pi / 6  # [rad] within this of the ego's heading: a rear-end (other ahead) or rear-ended
OPPOSITE = 5 * np.pi / 6  # [rad] beyond this: head-on; in between: crossing


def collision_kind(
    position: np.ndarray, heading: float, other_position: np.ndarray, other_heading: float, vehicle: bool
) -> str:
    """``rear-end`` (the ego ran into the vehicle ahead), ``rear-ended``, ``head-on``, ``crossing`` or
    ``obstacle`` (``vehicle`` False: a static object), from the ego's and the other's poses at the collision."""
    if not vehicle:
        return "obstacle"
    turn = abs(float(np.angle(np.exp(1j * (other_heading - heading)))))
    if turn < SAME_DIRECTION:
        ahead = float(np.dot(np.asarray(other_position) - position, (np.cos(heading), np.sin(heading)))) > 0
        return "rear-end" if ahead else "rear-ended"
    return "head-on" if turn > OPPOSITE else "crossing"


def describe_collision(ego: Vehicle, parties, in_junction: bool) -> str:
    """Where and how the ego's collision that began this step happened (records' ``first_collision``):
    ``junction`` or ``road``, then collision_kind against the nearest other crashed vehicle or object among
    ``parties``, or ``unknown`` without one."""
    place = "junction" if in_junction else "road"
    others = [o for o in parties if o is not ego and o.crashed]
    if not others:
        return f"{place} unknown"
    other = min(others, key=lambda o: float(np.linalg.norm(o.position - ego.position)))
    kind = collision_kind(ego.position, ego.heading, other.position, other.heading, isinstance(other, Vehicle))
    return f"{place} {kind}"


def traction_power(model: VehicleModelConfig, speed: np.ndarray, acceleration: float) -> np.ndarray:
    """Power at the wheels [W] of the longitudinal model at ``speed`` [m/s] and ``acceleration`` [m/s²]."""
    rolling = model.mass * G * model.rolling_resistance * (speed > 0.01)
    drag = 0.5 * model.air_density * model.drag_coefficient * model.frontal_area * speed**2
    return (model.mass * acceleration + rolling + drag) * speed


def wheel_work(model: VehicleModelConfig, v0: float, v1: float, acceleration: float, dt: float) -> tuple[float, float]:
    """(traction, braking) work at the wheels [J], both >= 0, over ``dt`` [s] while speed goes v0→v1 (trapezoid
    over the step): the positive and the negative part of the wheel power."""
    p = traction_power(model, np.array([v0, v1]), acceleration)
    return float(np.maximum(p, 0.0).mean() * dt), float(np.maximum(-p, 0.0).mean() * dt)


@dataclass
class TractionEnergy:
    """The episode's energy [J]: what traction drew from the battery (wheel work / drivetrain efficiency) less
    what braking gave back at ``regenerative_share``. Braking gives back at most that share of the work traction
    has done so far: a car cannot recover the speed it started with or what a crash took (which would make the
    energy negative), only what its own drive put in. So it is never below 0."""

    model: VehicleModelConfig
    drawn_j: float = 0.0
    traction_work_j: float = 0.0
    recovered_j: float = 0.0

    def add(self, v0: float, v1: float, acceleration: float, dt: float) -> None:
        traction, braking = wheel_work(self.model, v0, v1, acceleration, dt)
        self.drawn_j += traction / self.model.drivetrain_efficiency
        self.traction_work_j += traction
        share = self.model.regenerative_share
        self.recovered_j += max(0.0, min(braking * share, share * self.traction_work_j - self.recovered_j))

    @property
    def joules(self) -> float:
        return self.drawn_j - self.recovered_j


@dataclass
class EpisodeMetrics:
    """Running totals of one episode; ``summary()`` gives urbanexp.platform.records.METRIC_UNITS."""

    model: VehicleModelConfig
    near_miss_ttc: float
    speed_limit: float = 13.9  # [m/s] of the town: the free-flow speed behind route_efficiency
    hazard_time: float | None = None  # [s] when a placed scripted hazard strikes; None without one
    time: float = 0.0
    path_length: float = 0.0
    energy: TractionEnergy | None = None  # built from ``model`` when not given
    collisions: int = 0
    near_misses: int = 0
    jerk_sum: float = 0.0
    jerk_count: int = 0
    peak_lateral: float = 0.0
    speeding_time: float = 0.0
    off_road_time: float = 0.0
    wrong_way_time: float = 0.0
    junction_entries: int = 0  # junctions entered: runs of steps on regulated lanes (envs/episode/right_of_way.py)
    yield_violations: int = 0  # of them, entered without giving way (platform/right_of_way.py)
    violation_collisions: int = 0  # collisions that began in a junction the ego entered without giving way
    steps: int = 0
    threats: int = 0  # times the time-to-collision fell below the threat threshold
    early_responses: int = 0  # threats that ended without becoming a near miss
    unmitigated: int = 0  # near misses followed by a collision within MITIGATION_WINDOW
    hazard_failed: bool = False  # a collision within EMERGENCY_WINDOW after the hazard struck
    _in_near_miss: bool = False
    _in_threat: bool = False
    _escalated: bool = False
    _open_near_misses: list = field(default_factory=list)  # [s] start times of near misses not yet resolved

    def __post_init__(self) -> None:
        if self.energy is None:
            self.energy = TractionEnergy(self.model)

    def update(
        self,
        *,
        dt: float,
        distance: float,
        v0: float,
        v1: float,
        acceleration: float,
        jerk: float,
        yaw_rate: float,
        min_ttc: float,
        crashed: bool,
        speeding: bool,
        off_road: bool,
        wrong_way: bool,
        junction: JunctionStep = JunctionStep(),  # noqa: B008 (frozen)
    ) -> bool:
        """Add one policy step; ``crashed``: a collision began in it. Returns whether a new near miss began."""
        self.steps += 1
        self.time += dt
        self.path_length += distance
        self.energy.add(v0, v1, acceleration, dt)
        close = min_ttc < self.near_miss_ttc
        new_near_miss = close and not self._in_near_miss
        self.near_misses += int(new_near_miss)
        self._in_near_miss = close
        if new_near_miss:
            self._open_near_misses.append(self.time)
        self._track_threat(min_ttc, close)
        self._open_near_misses = [t for t in self._open_near_misses if self.time - t <= MITIGATION_WINDOW]
        self.junction_entries += int(junction.entered)
        self.yield_violations += int(junction.violation)
        if crashed:
            self.collisions += 1
            self.violation_collisions += int(junction.in_violated)
            self.unmitigated += len(self._open_near_misses)
            self._open_near_misses = []
            if self.hazard_time is not None and self.hazard_time <= self.time <= self.hazard_time + EMERGENCY_WINDOW:
                self.hazard_failed = True
        if self.steps > 1:  # the first step has no previous acceleration to take jerk from
            self.jerk_sum += jerk
            self.jerk_count += 1
        self.peak_lateral = max(self.peak_lateral, abs(v1 * yaw_rate))
        self.speeding_time += dt * speeding
        self.off_road_time += dt * off_road
        self.wrong_way_time += dt * wrong_way
        return new_near_miss

    def _track_threat(self, min_ttc: float, close: bool) -> None:
        """A threat opens when the TTC falls below THREAT_TTC_FACTOR × near_miss_ttc and closes when it rises
        above again; it was answered early if it never became a near miss."""
        threatened = min_ttc < THREAT_TTC_FACTOR * self.near_miss_ttc
        if threatened and not self._in_threat:
            self.threats += 1
            self._escalated = False
        if threatened and close:
            self._escalated = True
        if self._in_threat and not threatened and not self._escalated:
            self.early_responses += 1
        self._in_threat = threatened

    def kpis(self) -> dict[str, float]:
        """The four safety KPIs of the paper's Fig. 4(c), fractions in [0, 1]; NaN where the episode had no
        occasion for one (no near miss, no threat, no hazard that struck). Definitions: docs/records.md."""
        nan = float("nan")
        violations = self.speeding_time + self.wrong_way_time + self.off_road_time
        gave_way = 1.0 - self.yield_violations / self.junction_entries if self.junction_entries else 1.0
        # A threat still open at the end counts as answered early only if it did not escalate.
        early = self.early_responses + int(self._in_threat and not self._escalated)
        struck = self.hazard_time is not None and self.time >= self.hazard_time
        return {
            "kpi_policy_compliance": float(np.clip(1.0 - violations / self.time, 0.0, 1.0)) * gave_way
            if self.time
            else nan,
            "kpi_mitigation": 1.0 - self.unmitigated / self.near_misses if self.near_misses else nan,
            "kpi_emergency_handling": (0.0 if self.hazard_failed else 1.0) if struck else nan,
            "kpi_early_response": early / self.threats if self.threats else nan,
        }

    def summary(self, success: bool, progress: float, route_length: float) -> dict[str, float]:
        """``progress`` [m] of the first planned route covered; the record's metric columns (METRIC_UNITS)."""
        free_flow = self.speed_limit * self.time
        return {
            "success": float(success),
            "completion_time": self.time,
            "path_length": self.path_length,
            "energy": self.energy.joules / 1000.0,
            "collisions": float(self.collisions),
            "near_misses": float(self.near_misses),
            "mean_abs_jerk": self.jerk_sum / self.jerk_count if self.jerk_count else 0.0,
            "peak_lateral_acceleration": self.peak_lateral,
            "speeding_time": float(self.speeding_time),
            "off_road_time": float(self.off_road_time),
            "wrong_way_time": float(self.wrong_way_time),
            "junction_entries": float(self.junction_entries),
            "yield_violations": float(self.yield_violations),
            "violation_collisions": float(self.violation_collisions),
            "route_completion": float(np.clip(progress / route_length, 0.0, 1.0)) if route_length > 0 else 0.0,
            "route_length": route_length,
            "steps": float(self.steps),
            "route_efficiency": float(np.clip(progress / free_flow, 0.0, 1.0)) if free_flow > 0 else 0.0,
            **self.kpis(),
        }


def min_time_to_collision(
    ego_pos: np.ndarray, ego_vel: np.ndarray, pos: np.ndarray, vel: np.ndarray, gap: float = 5.0
) -> float:
    """Smallest time [s] until an ego-to-vehicle distance closes to ``gap`` [m] at current velocities."""
    if len(pos) == 0:
        return np.inf
    rel = pos - ego_pos
    dist = np.linalg.norm(rel, axis=1)
    closing = -np.sum(rel * (vel - ego_vel), axis=1) / np.maximum(dist, 1e-6)
    ttc = np.where(closing > 1e-3, np.maximum(dist - gap, 0.0) / np.maximum(closing, 1e-3), np.inf)
    return float(ttc.min())


# Layouts whose complexity is not in junction boxes: the roundabout's ring joins four arms, the bridge's
# lane drop is one merge (two lanes into one).
LAYOUT_EXTRA_ARMS = {"roundabout": 4, "bridge": 2}
COMPLEXITY_ARMS = 36  # junction arms at which the layout term saturates: a 3x3 grid of four-way junctions


def layout_arms(town) -> int:
    """Junction arms of a town (each junction area has two mouth corners per arm) plus LAYOUT_EXTRA_ARMS."""
    return sum(len(area) // 2 for area in town.junction_areas) + LAYOUT_EXTRA_ARMS.get(town.spec.layout, 0)


def complexity_index(traffic_vehicles: int, obstacles: int, lane_km: float, arms: int) -> float:
    """Scenario complexity in [0, 1]: the mean of three terms, each in [0, 1] (docs/records.md).

    Traffic: placed vehicles per km of lane over the density of the highest traffic level (9); obstacles:
    placed obstacles per km of lane over that of the highest obstacle level (9); layout: junction arms
    (``layout_arms``) over COMPLEXITY_ARMS.
    """
    km = max(lane_km, 1e-6)
    traffic = min(1.0, traffic_vehicles / km / (TRAFFIC_PER_LEVEL * (DENSITY_LEVELS - 1)))
    obstacle = min(1.0, obstacles / km / (OBSTACLES_PER_LEVEL * (DENSITY_LEVELS - 1)))
    layout = min(1.0, arms / COMPLEXITY_ARMS)
    return float((traffic + obstacle + layout) / 3.0)
