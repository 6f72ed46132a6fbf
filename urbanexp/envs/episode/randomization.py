"""The per-episode training sampler over towns, traffic, weather and noise, with its curriculum."""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np

from urbanexp.envs.config import ModalityNoise, ScenarioConfig, WeatherConfig
from urbanexp.envs.tools.nuscenes_stats import draw_density_and_weather, load_statistics


class EpisodeSampler:
    """Draws each episode's (scenario name, config) from ``base.randomize``; one per env, so its curriculum
    follows that env's own episodes. Everything that shapes observations and actions stays ``base``'s."""

    def __init__(self, base: ScenarioConfig, resolve) -> None:
        self.base = base
        self.randomize = base.randomize
        self._resolve = resolve  # scenario name -> its ScenarioConfig (the registry lives above envs' core)
        self.level = 0 if self.randomize.curriculum else self.randomize.levels - 1
        self._recent: deque[float] = deque(maxlen=self.randomize.window)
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
        if self.statistics is not None:  # recorded traffic and weather shares
            recorded, recorded_kind = draw_density_and_weather(self.statistics, rng)
            density = min(recorded, lo + f * (hi - lo))
            dry = [k for k in r.weather if k not in ("night", "rain")] or ["sunny"]
            kind = recorded_kind or dry[int(rng.integers(len(dry)))]
        town = self._resolve(name)
        b = self.base
        config = dataclasses.replace(
            town,
            traffic_density=density,
            weather=WeatherConfig(kind, severity),
            noise=dataclasses.replace(b.noise, level=levels) if noise_top else b.noise,
            sensors=b.sensors,
            reward=b.reward,
            vehicle=b.vehicle,
            policy_frequency=b.policy_frequency,
            simulation_frequency=b.simulation_frequency,
            max_acceleration=b.max_acceleration,
            max_steering=b.max_steering,
            simulation_core=b.simulation_core,
            randomize=b.randomize,
        )
        return name, config

    def record(self, success: bool) -> None:
        """An episode ended; promote when the rolling success rate over a full window passes the threshold."""
        if not self.randomize.curriculum or self.level >= self.randomize.levels - 1:
            return
        self._recent.append(float(success))
        if len(self._recent) == self._recent.maxlen and np.mean(self._recent) >= self.randomize.promote_at:
            self.level += 1
            self._recent.clear()
