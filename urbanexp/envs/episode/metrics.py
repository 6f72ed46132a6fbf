"""Episode metrics, accumulated by the env once per policy step and returned when an episode ends."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from urbanexp.envs.config import VehicleModelConfig

G = 9.81  # [m/s²]


def traction_power(model: VehicleModelConfig, speed: np.ndarray, acceleration: float) -> np.ndarray:
    """Power at the wheels [W] of the longitudinal model at ``speed`` [m/s] and ``acceleration`` [m/s²]."""
    rolling = model.mass * G * model.rolling_resistance * (speed > 0.01)
    drag = 0.5 * model.air_density * model.drag_coefficient * model.frontal_area * speed**2
    return (model.mass * acceleration + rolling + drag) * speed


def battery_energy(model: VehicleModelConfig, v0: float, v1: float, acceleration: float, dt: float) -> float:
    """Energy drawn from the battery [J] over ``dt`` [s] while speed goes v0→v1 (trapezoid over the step).

    Positive wheel power costs power / efficiency; braking power is recovered at ``regenerative_share``.
    """
    p = traction_power(model, np.array([v0, v1]), acceleration)
    p = np.where(p > 0, p / model.drivetrain_efficiency, p * model.regenerative_share)
    return float(p.mean() * dt)


@dataclass
class EpisodeMetrics:
    """Running totals of one episode; ``summary()`` gives urbanexp.platform.records.METRIC_UNITS."""

    model: VehicleModelConfig
    near_miss_ttc: float
    time: float = 0.0
    path_length: float = 0.0
    energy_j: float = 0.0
    collisions: int = 0
    near_misses: int = 0
    jerk_sum: float = 0.0
    jerk_count: int = 0
    peak_lateral: float = 0.0
    speeding_time: float = 0.0
    off_road_time: float = 0.0
    wrong_way_time: float = 0.0
    steps: int = 0
    _in_near_miss: bool = False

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
    ) -> bool:
        """Add one policy step; returns whether a new near miss began in it."""
        self.steps += 1
        self.time += dt
        self.path_length += distance
        self.energy_j += battery_energy(self.model, v0, v1, acceleration, dt)
        self.collisions += int(crashed)
        close = min_ttc < self.near_miss_ttc
        new_near_miss = close and not self._in_near_miss
        self.near_misses += int(new_near_miss)
        self._in_near_miss = close
        if self.steps > 1:  # the first step has no previous acceleration to take jerk from
            self.jerk_sum += jerk
            self.jerk_count += 1
        self.peak_lateral = max(self.peak_lateral, abs(v1 * yaw_rate))
        self.speeding_time += dt * speeding
        self.off_road_time += dt * off_road
        self.wrong_way_time += dt * wrong_way
        return new_near_miss

    def summary(self, success: bool, progress: float, route_length: float) -> dict[str, float]:
        return {
            "success": float(success),
            "completion_time": self.time,
            "path_length": self.path_length,
            "energy": self.energy_j / 1000.0,
            "collisions": float(self.collisions),
            "near_misses": float(self.near_misses),
            "mean_abs_jerk": self.jerk_sum / self.jerk_count if self.jerk_count else 0.0,
            "peak_lateral_acceleration": self.peak_lateral,
            "speeding_time": float(self.speeding_time),
            "off_road_time": float(self.off_road_time),
            "wrong_way_time": float(self.wrong_way_time),
            "route_completion": float(np.clip(progress / route_length, 0.0, 1.0)) if route_length > 0 else 0.0,
            "route_length": route_length,
            "steps": float(self.steps),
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
