"""Adding a telemetry field to the observation schema cannot misalign any agent: all read by name."""

import numpy as np
import pytest

from urbanexp.agents import AGENTS, AgentSpec, build_agent, load_agent
from urbanexp.agents.base import stack_observations
from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.envs.sensors.telemetry import TELEMETRY_MEASURES
from urbanexp.pipelines.rollout import RolloutLoop, collect, run_episodes
from urbanexp.platform import observations as schema

EXTRA = schema.Field("route_progress", "m", "distance along the route from its start", 1 / 200, 0.5)


def insert_field(monkeypatch, before: str = "x") -> None:
    """Insert EXTRA into the telemetry schema before field ``before``, with its measurement."""
    fields = list(schema.TELEMETRY_FIELDS)
    fields.insert([f.name for f in fields].index(before), EXTRA)
    monkeypatch.setattr(schema, "TELEMETRY_FIELDS", tuple(fields))
    monkeypatch.setitem(TELEMETRY_MEASURES, EXTRA.name, lambda scene: scene.progress)


def astar_episodes() -> list[tuple]:
    """A* on town-grid with traffic (it follows, yields and stops): every metric of four seeded episodes."""
    envs = [make_env("town-grid") for _ in range(2)]
    agent = build_agent(AgentSpec("astar"), envs[0].observation_space, envs[0].action_space)
    episodes = run_episodes(RolloutLoop(envs, agent, iter(range(4))))
    # NaN (a safety KPI without an occasion) never compares equal: compare the metrics that are defined.
    return sorted((e.seed, e.termination, {k: v for k, v in e.metrics.items() if v == v}) for e in episodes)


def test_the_inserted_field_is_measured_where_the_schema_puts_it(monkeypatch):
    size = make_env("town-grid").observation_space["telemetry"].shape[0]
    insert_field(monkeypatch)
    env = make_env("town-grid")
    obs, _ = env.reset(seed=0)
    layout = schema.telemetry_layout_for(obs["telemetry"].shape[0])
    assert obs["telemetry"].shape == (size + 1,) and layout.index("route_progress") == layout.index("x") - 1
    assert obs["telemetry"][layout.index("route_progress")] == pytest.approx(env.unwrapped.progress)
    assert obs["telemetry"][layout.index("x")] == pytest.approx(env.unwrapped.vehicle.position[0], abs=1e-3)


def test_astar_drives_and_yields_exactly_as_before(monkeypatch):
    before = astar_episodes()
    insert_field(monkeypatch)
    assert astar_episodes() == before


def test_ppo_gnn_sizes_and_scales_its_input_from_the_schema(monkeypatch):
    insert_field(monkeypatch)
    envs = [make_env("town-grid") for _ in range(2)]
    agent = build_agent(AgentSpec("ppo-gnn", {"epochs": 1}), envs[0].observation_space, envs[0].action_space)
    layout = schema.telemetry_layout_for(envs[0].observation_space["telemetry"].shape[0])
    encoder = agent.model.encoder.telemetry
    assert encoder.net[0].in_features == layout.size
    scale = dict(zip(layout.names, encoder.scale.tolist(), strict=True))
    assert scale["route_progress"] == pytest.approx(EXTRA.scale) and scale["x"] == scale["y"] == 0.0
    assert scale["speed_limit"] == pytest.approx(1 / 15)  # the fields after the insertion keep their scales
    rollout, _ = collect(RolloutLoop(envs, agent, iter(range(100))), 8)
    assert np.all(np.abs(rollout.actions) <= 1.0)
    assert all(np.isfinite(v) for v in agent.learn(rollout).values())


def test_a_checkpoint_from_before_the_field_is_refused_not_misread(monkeypatch, tmp_path):
    env = make_env("town-grid")
    path = build_agent(AgentSpec("ppo-gnn"), env.observation_space, env.action_space).save(tmp_path / "old.pt")
    insert_field(monkeypatch)
    with pytest.raises(schema.ObservationLayoutError, match="route_progress"):
        load_agent(path)


@pytest.mark.parametrize("before", ["speed", "x", "speed_limit"])
@pytest.mark.parametrize("name", AGENTS.names())
def test_every_agent_acts_in_an_env_with_an_extra_field(name, before, monkeypatch):
    insert_field(monkeypatch, before)
    envs = [make_env(ScenarioSpec("town-grid")) for _ in range(2)]
    agent = build_agent(AgentSpec(name), envs[0].observation_space, envs[0].action_space, seed=1)
    obs, infos = zip(*(env.reset(seed=s) for s, env in enumerate(envs)), strict=True)
    for slot, info in enumerate(infos):
        agent.on_episode_start(slot, info)
    actions = agent.act(stack_observations(list(obs)), deterministic=True).actions
    assert actions.shape == (2, 2) and np.all(np.abs(actions) <= 1.0)
    if name == "astar":  # at the start of a route A* drives off: it read speed and pose where they are
        assert np.all(actions[:, 0] > 0)
