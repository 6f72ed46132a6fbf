import networkx as nx
import numpy as np
import pytest

from urbanexp.agents import AgentSpec, build_agent
from urbanexp.agents.astar import astar_path
from urbanexp.envs import SCENARIOS, ScenarioSpec, make_env
from urbanexp.envs.config import TownSpec
from urbanexp.envs.towns.layouts import build_town
from urbanexp.pipelines.rollout import RolloutLoop, run_episodes


def test_astar_finds_the_shortest_path_length():
    graph = build_town(TownSpec()).graph
    path = astar_path(graph, "J00:W:in", "J11:E:out")
    length = sum(graph.edges[e]["length"] for e in zip(path[:-1], path[1:], strict=False))
    assert length == nx.shortest_path_length(graph, "J00:W:in", "J11:E:out", weight="length")


@pytest.mark.parametrize("scenario", [n for n in SCENARIOS.names() if n != "straight-road"])
def test_astar_drives_its_routes_without_traffic(scenario):
    # A randomized scenario draws its traffic: there the range is narrowed to none instead.
    randomized = SCENARIOS.get(scenario).get("randomize", {}).get("enabled", False)
    empty = {"randomize": {"traffic_density": [0.0, 0.0]}} if randomized else {"traffic_density": 0.0}
    envs = [make_env(ScenarioSpec(scenario, empty)) for _ in range(2)]
    agent = build_agent(AgentSpec("astar"), envs[0].observation_space, envs[0].action_space)
    episodes = run_episodes(RolloutLoop(envs, agent, iter(range(4))))
    assert [e.termination for e in episodes] == ["success"] * 4
    assert all(e.metrics["collisions"] == 0 and e.metrics["off_road_time"] == 0 for e in episodes)
    assert np.mean([e.metrics["completion_time"] for e in episodes]) > 0


def test_astar_dead_reckons_through_telemetry_dropout():
    # Blank telemetry reads as the origin heading east; the validity flag lets A* hold its course instead.
    params = {"traffic_density": 0.0, "noise": {"dropout": {"telemetry": 0.2}}}
    envs = [make_env(ScenarioSpec("town-grid", params)) for _ in range(2)]
    agent = build_agent(AgentSpec("astar"), envs[0].observation_space, envs[0].action_space)
    episodes = run_episodes(RolloutLoop(envs, agent, iter(range(4))))
    assert [e.termination for e in episodes] == ["success"] * 4


def test_execution_noise_drives_noisily_and_records_the_clean_action_as_the_label():
    """DART: the executed action is astar's plus noise drawn per episode; a demonstration records the clean one,
    and the same seeds give the same noise whatever ran before in the process."""
    from urbanexp.agents.base import LABEL_ACTION
    from urbanexp.pipelines.rollout import record_episodes

    def recorded(noise: float, seeds: list[int]):
        env = make_env(ScenarioSpec("town-grid", {"duration": 4.0}))
        agent = build_agent(AgentSpec("astar", {"execution_noise": noise}), env.observation_space, env.action_space)
        return record_episodes(RolloutLoop([env], agent, iter(seeds)))

    env = make_env(ScenarioSpec("town-grid", {"duration": 4.0}))
    agent = build_agent(AgentSpec("astar", {"execution_noise": 0.3}), env.observation_space, env.action_space)
    step = RolloutLoop([env], agent, iter([5])).step()
    clean = step.extras[LABEL_ACTION]
    assert np.abs(step.actions - clean).max() > 0 and np.abs(step.actions).max() <= 1.0
    noisy, again, later = recorded(0.3, [5])[0], recorded(0.3, [5])[0], recorded(0.3, [4, 5])[1]
    assert np.array_equal(noisy.actions, again.actions) and np.array_equal(noisy.actions, later.actions)
    assert np.array_equal(noisy.actions[0], clean[0])  # the first label is the clean action of the first step
    plain = recorded(0.0, [5])[0]
    assert not np.array_equal(plain.observations["telemetry"], noisy.observations["telemetry"])  # it drove otherwise
