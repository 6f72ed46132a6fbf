"""Named scenarios, the ScenarioSpec that travels to workers, and ``make_env`` that builds the wrapped env."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym

from urbanexp.envs.config import ScenarioConfig
from urbanexp.envs.episode.randomization import EpisodeSampler, drawn_overrides, town_configs
from urbanexp.envs.episode.town_env import TownEnv
from urbanexp.envs.sensors import CameraObservation, GraphObservation, LidarObservation, TelemetryObservation
from urbanexp.envs.sensors.noise import NoisyObservation
from urbanexp.platform.config import deep_merge, from_dict, to_dict
from urbanexp.platform.errors import ConfigError, UnknownNameError
from urbanexp.platform.registry import Registry

# name -> overrides of ScenarioConfig defaults (plain data); plugins register the same shape.
SCENARIOS: Registry[Mapping[str, Any]] = Registry("scenario", "urbanexp.scenarios")
SCENARIOS.register("town-grid", {})
# A short, empty road whose ego starts slow and askew: driving straight on leaves the road, so an
# agent must steer onto its route and speed up (the PPO learning check uses it).
SCENARIOS.register(
    "straight-road",
    {
        "town": {"layout": "straight", "straight_length": 150.0},
        "traffic_density": 0.0,
        "min_route_segments": 1,
        "min_route_turns": 0,
        "duration": 20.0,
        "initial_speed": 3.0,
        "initial_heading_noise": 0.25,
    },
)

SCENARIOS.register("town-grid-3x3", {"town": {"rows": 3, "cols": 3}, "duration": 100.0})
SCENARIOS.register("town-grid-4x4", {"town": {"rows": 4, "cols": 4}, "duration": 120.0})
# Rare junction geometries: one junction, arms running 120 m out of town; routes cross it.
_SINGLE_JUNCTION = {"min_route_segments": 2, "min_route_turns": 0, "duration": 40.0}
SCENARIOS.register("t-junction", {"town": {"layout": "t-junction", "stub_length": 120.0}, **_SINGLE_JUNCTION})
SCENARIOS.register("skewed-crossing", {"town": {"layout": "skewed", "stub_length": 120.0}, **_SINGLE_JUNCTION})
SCENARIOS.register("five-way", {"town": {"layout": "five-way", "stub_length": 120.0}, **_SINGLE_JUNCTION})
SCENARIOS.register(
    "mixed-town",
    {
        "town": {"layout": "mixed", "block_length": 160.0},
        "duration": 80.0,
        "min_route_segments": 3,
        "min_route_turns": 1,
    },
)
SCENARIOS.register(
    "roundabout-town", {"town": {"layout": "roundabout", "stub_length": 120.0}, **_SINGLE_JUNCTION, "duration": 90.0}
)
# The bridge: the route crosses the span, traffic in the outer lane merges at the taper.
SCENARIOS.register(
    "bridge",
    {
        "town": {"layout": "bridge", "stub_length": 100.0},
        "traffic_density": 4.0,
        "duration": 60.0,
        "min_route_segments": 4,
        "min_route_turns": 0,
    },
)

# Training draws every episode from the training towns, traffic, weather and noise (see RandomizationConfig).
SCENARIOS.register("randomized-towns", {"randomize": {"enabled": True}})

GYM_IDS = {
    "town-grid": "urbanexp/TownGrid-v0",
    "straight-road": "urbanexp/StraightRoad-v0",
    "town-grid-3x3": "urbanexp/TownGrid3x3-v0",
    "town-grid-4x4": "urbanexp/TownGrid4x4-v0",
    "t-junction": "urbanexp/TJunction-v0",
    "skewed-crossing": "urbanexp/SkewedCrossing-v0",
    "five-way": "urbanexp/FiveWay-v0",
    "mixed-town": "urbanexp/MixedTown-v0",
    "bridge": "urbanexp/Bridge-v0",
    "roundabout-town": "urbanexp/RoundaboutTown-v0",
    "randomized-towns": "urbanexp/RandomizedTowns-v0",
}


@dataclass(frozen=True)
class ScenarioSpec:
    """A registered scenario name plus parameter overrides; plain data, so it pickles and hashes."""

    name: str = "town-grid"
    params: dict[str, Any] = field(default_factory=dict)

    def resolve(self, where: str = "scenario") -> ScenarioConfig:
        defaults = SCENARIOS.get(self.name)
        if not isinstance(self.params, Mapping):
            raise ConfigError(f"{where}.params: expected a mapping of scenario parameters, got {self.params!r}")
        merged = deep_merge(deep_merge(to_dict(ScenarioConfig()), defaults), self.params)
        config = from_dict(ScenarioConfig, merged, f"{where}.params").with_levels()
        stats = config.randomize.statistics
        if stats is not None and not Path(stats).is_file():
            raise ConfigError(
                f"{where}.params.randomize.statistics: file '{stats}' does not exist; write one with "
                "`urbanexp scenarios import-nuscenes DATAROOT --out FILE`"
            )
        unknown = [t for t in config.randomize.towns if t not in SCENARIOS]
        if unknown:
            raise UnknownNameError("scenario", unknown[0], SCENARIOS.names(), f"(in {where}.params.randomize.towns)")
        if config.randomize.enabled:
            self.town_configs(config, where)  # every drawn town must resolve with these params
        return config

    def town_configs(self, config: ScenarioConfig, where: str = "scenario") -> dict[str, ScenarioConfig]:
        """With ``randomize.enabled``: each drawn town's config before the per-episode draws (see
        ``town_configs``); params the sampler draws anyway are errors, so none is logged but unused."""
        drawn = drawn_overrides(self.params, config)
        if drawn:
            key, by = drawn[0]
            raise ConfigError(
                f"{where}.params.{key}: with randomize.enabled every episode draws it from {by}; "
                f"narrow {by} instead, or set {key} only in jobs that do not randomize"
            )
        return town_configs(config, SCENARIOS.get, self.params, f"{where}.params")

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "params": to_dict(self.params)}


def make_env(spec: ScenarioSpec | str = "town-grid", render_mode: str | None = None) -> gym.Env:
    """The scenario's TownEnv with every sensor wrapper: observation keys lidar, camera, telemetry, graph."""
    spec = ScenarioSpec(spec) if isinstance(spec, str) else spec
    config = spec.resolve()
    sampler = EpisodeSampler(config, spec.town_configs(config)) if config.randomize.enabled else None
    return wrap_sensors(TownEnv(config, render_mode=render_mode, name=spec.name, sampler=sampler), config)


def wrap_sensors(env: TownEnv, config: ScenarioConfig) -> gym.Env:
    s = config.sensors
    env = LidarObservation(env, s.lidar)
    env = CameraObservation(env, s.camera)
    env = TelemetryObservation(env, s.graph.waypoints, s.waypoint_spacing)
    env = GraphObservation(env, s.graph, s.waypoint_spacing)
    return NoisyObservation(env, 1.0 / config.policy_frequency)


def _make_from_gym(
    scenario: str = "town-grid", params: dict | None = None, render_mode: str | None = None, observation: str = "dict"
) -> gym.Env:
    """``gym.make``'s entry point: ``params`` override the scenario's config; ``observation`` picks the form
    (envs/wrappers.py: ``dict``, the nested Dict; ``flat-dict`` for SB3's MultiInputPolicy; ``box``)."""
    from urbanexp.envs.wrappers import with_observation_form

    return with_observation_form(
        make_env(ScenarioSpec(scenario, dict(params or {})), render_mode=render_mode), observation
    )


def register_gym_ids() -> None:
    for name, gym_id in GYM_IDS.items():
        if gym_id not in gym.registry:
            gym.register(
                gym_id,
                entry_point="urbanexp.envs.scenarios:_make_from_gym",
                kwargs={"scenario": name},
                disable_env_checker=True,
            )
