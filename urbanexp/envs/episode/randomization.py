"""The per-episode training sampler over towns, traffic, weather and noise, with its curriculum."""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from urbanexp.envs.config import JAM_DENSITY, ModalityNoise, ScenarioConfig, TownSpec, WeatherConfig
from urbanexp.envs.tools.nuscenes_stats import draw_recorded, load_statistics
from urbanexp.platform.config import deep_merge, from_dict, to_dict

# Scenario params the sampler draws for every episode, and the randomize setting that draws each.
DRAWN_PARAMS = {
    "town": "randomize.towns",
    "traffic_density": "randomize.traffic_density",
    "traffic_level": "randomize.traffic_density",
    "weather": "randomize.weather and randomize.max_severity",
}


# And those it draws from a statistics file (randomize.statistics), where one is given.
RECORDED_PARAMS = ("obstacle_density", "obstacle_level", "hazard", "traffic_speed_quantiles")


def drawn_overrides(params: Mapping[str, Any], base: ScenarioConfig) -> list[tuple[str, str]]:
    """The explicit ``params`` that a randomized ``base`` would draw anew each episode: (param, drawn by)."""
    found = [(key, by) for key, by in DRAWN_PARAMS.items() if key in params]
    if base.randomize.statistics:
        found += [(key, "randomize.statistics") for key in RECORDED_PARAMS if key in params]
    noise = params.get("noise")
    if base.randomize.max_noise_level > 0 and isinstance(noise, Mapping) and "level" in noise:
        found.append(("noise.level", "randomize.max_noise_level"))
    return found


def town_configs(
    base: ScenarioConfig, registered: Callable[[str], Mapping[str, Any]], explicit: Mapping[str, Any], where: str
) -> dict[str, ScenarioConfig]:
    """Each of ``base.randomize.towns`` as its episodes run it, before the per-episode draws.

    Starts from the suite's resolved ``base``, lays the drawn town's registered overrides over it
    (its town, and defaults such as t-junction's 40 s duration), then the ``explicit`` params again,
    so what the suite set wins over the town's defaults. The town itself is the drawn town's alone.
    """
    out = {}
    for name in base.randomize.towns:
        overrides = registered(name)
        merged = deep_merge(deep_merge(to_dict(base), overrides), explicit)
        merged["town"] = deep_merge(to_dict(TownSpec()), overrides.get("town", {}))
        out[name] = from_dict(ScenarioConfig, merged, f"{where} (drawing town '{name}')").with_levels()
    return out


class EpisodeSampler:
    """Draws each episode's (scenario name, config) from ``base.randomize``; one per env, so its curriculum
    follows that env's own episodes. ``towns`` holds each town's config (``town_configs``); the sampler
    draws only what the ranges name (town, traffic density, weather, noise levels), and everything that
    shapes observations and actions stays ``base``'s."""

    def __init__(self, base: ScenarioConfig, towns: Mapping[str, ScenarioConfig]) -> None:
        self.base = base
        self.randomize = base.randomize
        self.towns = dict(towns)
        self.level = 0 if self.randomize.curriculum else self.randomize.levels - 1
        self._recent: deque[float] = deque(maxlen=self.randomize.window)
        self.steps = 0  # env steps of this sampler's env so far (the schedule's clock)
        self.statistics = load_statistics(self.randomize.statistics) if self.randomize.statistics else None

    @property
    def fraction(self) -> float:
        return (self.level + 1) / self.randomize.levels

    def sample(self, rng: np.random.Generator) -> tuple[str, ScenarioConfig]:
        r, f = self.randomize, self.fraction
        towns = r.towns[: max(1, math.ceil(f * len(r.towns)))]
        name = towns[int(rng.integers(len(towns)))]
        lo, hi = r.traffic_density
        severity = int(rng.integers(0, round(f * r.max_severity) + 1))
        noise_top = round(f * r.max_noise_level)
        levels = ModalityNoise(*(float(rng.integers(0, noise_top + 1)) for _ in range(3)))
        density = float(rng.uniform(lo, lo + f * (hi - lo)))
        kind = r.weather[int(rng.integers(len(r.weather)))]
        town = self.towns[name]
        recorded: dict[str, Any] = {}
        if self.statistics is not None:  # recorded traffic, parked cars, hard braking and weather shares
            draw = draw_recorded(self.statistics, rng, town.duration)
            density = min(draw.traffic_density, lo + f * (hi - lo))
            dry = [k for k in r.weather if k not in ("night", "rain")] or ["sunny"]
            kind = draw.weather or dry[int(rng.integers(len(dry)))]
            if draw.obstacle_density is not None:
                recorded["obstacle_density"] = min(draw.obstacle_density, JAM_DENSITY)
            if draw.lead_brake is not None:
                recorded["hazard"] = "lead_brake" if draw.lead_brake else town.hazard
            if draw.speed_quantiles:
                recorded["traffic_speed_quantiles"] = draw.speed_quantiles
        b = self.base
        config = dataclasses.replace(
            town,
            traffic_density=density,
            weather=WeatherConfig(kind, severity),
            noise=dataclasses.replace(town.noise, level=levels) if noise_top else town.noise,
            sensors=b.sensors,
            reward=b.reward,
            vehicle=b.vehicle,
            policy_frequency=b.policy_frequency,
            simulation_frequency=b.simulation_frequency,
            max_acceleration=b.max_acceleration,
            max_steering=b.max_steering,
            simulation_core=b.simulation_core,
            randomize=b.randomize,
            **recorded,
        )
        return name, config

    def record(self, success: bool, steps: int) -> None:
        """An episode of ``steps`` env steps ended; promote when the rolling success rate over a full window
        passes the threshold, or when the schedule (``final_level_steps``) says so."""
        r = self.randomize
        self.steps += steps
        if not r.curriculum or self.level >= r.levels - 1:
            return
        self._recent.append(float(success))
        if len(self._recent) == self._recent.maxlen and np.mean(self._recent) >= r.promote_at:
            self.level += 1
            self._recent.clear()
        self._follow_schedule()

    def resume(self, steps: int) -> None:
        """Go on after ``steps`` env steps of an interrupted training: at least the level the schedule gives then
        (the success-promoted part of the level is not kept across an interruption)."""
        self.steps = steps
        self._follow_schedule()

    def _follow_schedule(self) -> None:
        r = self.randomize
        if r.curriculum and r.final_level_steps > 0:
            scheduled = min(r.levels - 1, (r.levels - 1) * self.steps // r.final_level_steps)
            if scheduled > self.level:
                self.level = scheduled
                self._recent.clear()
