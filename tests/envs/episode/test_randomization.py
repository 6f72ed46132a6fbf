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
        sampler.record(True, 100)
    assert sampler.level == 1
    for _ in range(sampler.randomize.window):
        sampler.record(False, 100)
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


def test_the_suites_overrides_win_over_the_drawn_towns_defaults():
    explicit = {"duration": 33.0, "obstacle_density": 1.0, "hazard": "lead_brake"}
    randomize = {"enabled": True, "curriculum": False}
    env = make_env(ScenarioSpec("town-grid", {**explicit, "randomize": randomize}))
    plain = make_env(ScenarioSpec("town-grid", {"randomize": randomize}))
    seen = set()
    for seed in range(12):
        env.reset(seed=seed)
        plain.reset(seed=seed)
        u, p = env.unwrapped, plain.unwrapped
        assert u.scenario_name == p.scenario_name and u.scenario.traffic_density == p.scenario.traffic_density
        assert (u.scenario.duration, u.scenario.obstacle_density, u.scenario.hazard) == (33.0, 1.0, "lead_brake")
        registered = ScenarioSpec(u.scenario_name).resolve()
        assert p.scenario.duration == registered.duration  # without an override: the town's own (t-junction's 40 s)
        assert u.scenario.town == registered.town
        assert u.scenario.min_route_segments == registered.min_route_segments  # not overridden: the town's
        context = u.episode_context()
        assert context["duration"] == 33.0 and context["hazard"] == "lead_brake" and context["obstacle_density"] == 1.0
        seen.add(u.scenario_name)
    assert "t-junction" in seen


def test_params_the_sampler_would_draw_anyway_are_errors():
    for params, key in (
        ({"traffic_density": 1.5}, "traffic_density"),
        ({"weather": {"kind": "rain"}}, "weather"),
        ({"town": {"rows": 3}}, "town"),
        ({"noise": {"level": {"lidar": 2}}}, "noise.level"),
    ):
        with pytest.raises(ConfigError, match=rf"scenario\.params\.{key}: with randomize\.enabled every episode draws"):
            ScenarioSpec("randomized-towns", params).resolve()
    # Noise levels are not drawn when the range is 0, so a fixed level is what the episodes run with.
    spec = ScenarioSpec("randomized-towns", {"noise": {"level": {"lidar": 2}}, "randomize": {"max_noise_level": 0}})
    env = make_env(spec)
    env.reset(seed=0)
    assert env.unwrapped.scenario.noise.level.lidar == 2


def test_the_schedule_reaches_the_last_level_within_its_steps_even_without_success():
    env = make_env(ScenarioSpec("randomized-towns", {"randomize": {"final_level_steps": 3000}}))
    sampler = env.unwrapped.sampler
    levels = []
    for _ in range(30):  # episodes of 100 steps that all fail
        sampler.record(False, 100)
        levels.append(sampler.level)
    last = sampler.randomize.levels - 1
    assert levels[9] == 1 and levels[19] == 2  # linear in between: level k at k/3 of the 3000 steps
    assert levels[-1] == last and levels.index(last) == 29  # at 3000 steps, not before


def test_a_randomized_training_job_gets_its_schedule_at_half_its_budget():
    from urbanexp.suites.suite import load_suite

    suite = load_suite("smoke")
    train = next(j for j in suite.jobs if j.kind == "train")
    per_env = train.total_steps // (train.workers * train.envs_per_worker)
    assert train.scenario.params["randomize"]["final_level_steps"] == per_env // 2


def test_a_resumed_sampler_goes_on_from_its_schedule():
    env = make_env(ScenarioSpec("randomized-towns", {"randomize": {"final_level_steps": 3000}}))
    sampler = env.unwrapped.sampler
    sampler.resume(2000)
    assert sampler.level == 2 and sampler.steps == 2000
