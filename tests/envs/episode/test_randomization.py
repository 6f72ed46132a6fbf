import numpy as np
import pytest

from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.envs.config import HELD_OUT_TOWNS, TRAINING_TOWNS
from urbanexp.platform.errors import ConfigError, UnknownNameError


def sampled(env, seeds):
    out = []
    for seed in seeds:
        env.reset(seed=seed)
        u = env.unwrapped
        out.append((u.scenario_name, u.scenario.weather.severity, u.scenario.traffic_density, u.sampler.level))
    return out


def test_training_and_held_out_towns_never_overlap():
    assert not set(TRAINING_TOWNS) & set(HELD_OUT_TOWNS)
    env = make_env(ScenarioSpec("randomized-towns", {"randomize": {"curriculum": False}}))
    names = {name for name, *_ in sampled(env, range(40))}
    assert names == set(TRAINING_TOWNS)


def test_the_curriculum_starts_simple_and_promotes_on_success():
    env = make_env("randomized-towns")
    first = sampled(env, range(20))
    assert {name for name, *_ in first} == {TRAINING_TOWNS[0]}
    assert max(s for _, s, _, _ in first) <= 1 and max(d for *_, d, _ in first) <= 0.75 + 1e-9
    sampler = env.unwrapped.sampler
    for _ in range(sampler.randomize.window):
        sampler.record(True)
    assert sampler.level == 1
    for _ in range(sampler.randomize.window):
        sampler.record(False)
    assert sampler.level == 1  # failing does not promote


def test_without_the_curriculum_every_episode_draws_from_the_full_ranges():
    env = make_env(ScenarioSpec("randomized-towns", {"randomize": {"curriculum": False}}))
    draws = sampled(env, range(60))
    assert max(s for _, s, _, _ in draws) == 4
    assert max(d for *_, d, _ in draws) > 2.0


def test_same_seed_same_draw_and_spaces_stay_fixed():
    env = make_env("randomized-towns")
    a, b = sampled(env, [5]), sampled(env, [5])
    assert a == b
    for seed in range(8):
        obs, info = env.reset(seed=seed)
        assert env.observation_space.contains(obs)
        assert info["road_graph"] is env.unwrapped.town.graph


def test_held_out_or_unknown_towns_cannot_be_sampled():
    with pytest.raises(ConfigError, match="held-out towns may not be sampled in training: five-way"):
        ScenarioSpec("randomized-towns", {"randomize": {"towns": ["town-grid", "five-way"]}}).resolve()
    with pytest.raises(UnknownNameError, match="unknown scenario 'town-grd'"):
        ScenarioSpec("randomized-towns", {"randomize": {"towns": ["town-grd"]}}).resolve()


def test_episode_context_reports_the_sampled_episode():
    env = make_env("randomized-towns")
    env.reset(seed=3)
    while True:
        *_, terminated, truncated, info = env.step(np.array([0.0, 0.0], dtype=np.float32))
        if terminated or truncated:
            break
    context = info["episode_context"]
    assert context["scenario"] in TRAINING_TOWNS and context["curriculum_level"] == 0
    assert context["weather"] == env.unwrapped.scenario.weather.kind
