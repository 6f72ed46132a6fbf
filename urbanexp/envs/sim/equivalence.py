"""Side-by-side runs of two simulation cores (highway-env's stock road layer, urbanexp's fast one, the vector
core), compared step by step.

Both runs start from the same seed on the same road network and get the same actions; after every
policy step every vehicle's position, heading and speed are compared, and so are the sets of
yielding and crashed vehicles and every vehicle's lane and target lane (its lane-change decision). The claim
checked is bit-for-bit equality: ``EquivalenceReport.identical``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from highway_env.envs.intersection_env import ContinuousIntersectionEnv
from highway_env.envs.roundabout_env import RoundaboutEnv
from highway_env.road.regulation import RegulatedRoad

from urbanexp.envs.sim.fast_road import FastRoad, TownRoad
from urbanexp.envs.sim.lane_index import IndexedRoadNetwork
from urbanexp.envs.sim.vector_road import VectorRoad, VectorTownRoad
from urbanexp.platform.geometry import wrap_angle


def indexed(network) -> IndexedRoadNetwork:
    fast = IndexedRoadNetwork()
    fast.graph = network.graph
    return fast


def on_fast_layer(road, core: str = "fast"):
    """The same road (network, vehicles, RNG) rebuilt on the fast layer (``core``: "fast" or "vector")."""
    regulated = isinstance(road, RegulatedRoad)
    cls = {"fast": (FastRoad, TownRoad), "vector": (VectorRoad, VectorTownRoad)}[core][regulated]
    return cls(
        indexed(road.network),
        road.vehicles,
        road.objects,
        road.np_random,
        road.record_history,
        road.neighbour_vehicles_connected_lanes,
    )


class FastIntersectionEnv(ContinuousIntersectionEnv):
    """Stock ``intersection-v1`` on the fast road layer."""

    def _make_road(self) -> None:
        super()._make_road()
        self.road = on_fast_layer(self.road)


class FastRoundaboutEnv(RoundaboutEnv):
    """Stock ``roundabout-v0`` on the fast road layer."""

    def _make_road(self) -> None:
        super()._make_road()
        self.road = on_fast_layer(self.road)


class VectorIntersectionEnv(ContinuousIntersectionEnv):
    """Stock ``intersection-v1`` on the vector core."""

    def _make_road(self) -> None:
        super()._make_road()
        self.road = on_fast_layer(self.road, "vector")


class VectorRoundaboutEnv(RoundaboutEnv):
    """Stock ``roundabout-v0`` on the vector core."""

    def _make_road(self) -> None:
        super()._make_road()
        self.road = on_fast_layer(self.road, "vector")


@dataclass
class EquivalenceReport:
    steps: int = 0
    vehicles_compared: int = 0
    max_position_error: float = 0.0  # [m]
    max_heading_error: float = 0.0  # [rad]
    max_speed_error: float = 0.0  # [m/s]
    count_mismatches: int = 0  # steps with different vehicle counts
    state_mismatches: int = 0  # steps where any position, heading or speed differs in any bit
    yield_mismatches: int = 0  # steps with different sets of yielding vehicles
    lane_mismatches: int = 0  # steps where any vehicle's lane or target lane (its lane-change decision) differs
    collision_mismatches: int = 0  # steps with different sets of crashed vehicles
    yield_events: int = 0  # vehicle-steps spent yielding (stock run)
    collision_events: int = 0  # vehicle-steps crashed (stock run)
    lane_change_events: int = 0  # vehicle-steps changing lane: target lane other than the lane it is on (stock run)

    @property
    def identical(self) -> bool:
        """True when both runs were bit-for-bit equal: same counts, events and float state at every step."""
        return not any(
            (self.count_mismatches, self.state_mismatches, self.yield_mismatches, self.lane_mismatches,
             self.collision_mismatches)
        )  # fmt: skip


def _state(road) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
    vs = road.vehicles
    x = np.array([[*v.position, v.heading, v.speed] for v in vs]).reshape(-1, 4)
    yielding = np.array([bool(getattr(v, "is_yielding", False)) for v in vs])
    crashed = np.array([bool(v.crashed) for v in vs])
    lanes = [(v.lane_index, getattr(v, "target_lane_index", v.lane_index)) for v in vs]
    return x, yielding, crashed, lanes


def compare(
    make_stock: Callable[[], gym.Env], make_fast: Callable[[], gym.Env], seed: int, steps: int
) -> EquivalenceReport:
    """Run both envs for ``steps`` policy steps (resetting both, with the next seed, when an episode ends)."""
    stock, fast = make_stock().unwrapped, make_fast().unwrapped
    rng = np.random.default_rng(seed)
    report = EquivalenceReport()
    episode = 0
    stock.reset(seed=seed)
    fast.reset(seed=seed)
    space = stock.action_space
    for _ in range(steps):
        if isinstance(space, gym.spaces.Discrete):
            action = int(rng.integers(space.n))
        else:
            action = rng.uniform(space.low, space.high).astype(space.dtype)
        _, _, te1, tr1, _ = stock.step(action)
        _, _, te2, tr2, _ = fast.step(action)
        report.steps += 1
        (x1, y1, c1, l1), (x2, y2, c2, l2) = _state(stock.road), _state(fast.road)
        if len(x1) != len(x2) or (te1 or tr1) != (te2 or tr2):
            report.count_mismatches += 1
            break
        if len(x1):
            err = np.abs(x1 - x2)
            err[:, 2] = np.abs(wrap_angle(x1[:, 2] - x2[:, 2]))
            report.max_position_error = max(report.max_position_error, float(err[:, :2].max()))
            report.max_heading_error = max(report.max_heading_error, float(err[:, 2].max()))
            report.max_speed_error = max(report.max_speed_error, float(err[:, 3].max()))
        report.state_mismatches += int(not np.array_equal(x1, x2))
        report.vehicles_compared += len(x1)
        report.yield_mismatches += int(not np.array_equal(y1, y2))
        report.collision_mismatches += int(not np.array_equal(c1, c2))
        report.lane_mismatches += int(l1 != l2)
        report.lane_change_events += sum(lane != target for lane, target in l1)
        report.yield_events += int(y1.sum())
        report.collision_events += int(c1.sum())
        if te1 or tr1:
            episode += 1
            stock.reset(seed=seed + episode)
            fast.reset(seed=seed + episode)
    return report
