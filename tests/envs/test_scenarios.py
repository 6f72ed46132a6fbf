import gymnasium as gym
import networkx as nx
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import urbanexp.envs  # noqa: F401  (registers the Gymnasium ids)
from urbanexp.envs import GYM_IDS, SCENARIOS, ScenarioSpec, make_env
from urbanexp.envs.config import TownSpec
from urbanexp.envs.towns.layouts import build_town
from urbanexp.platform import observations as schema
from urbanexp.platform.errors import ConfigError


@pytest.mark.parametrize("gym_id", sorted(GYM_IDS.values()))
def test_check_env_passes(gym_id):
    env = gym.make(gym_id)
    check_env(env, skip_render_check=True)


def test_grid_town_has_four_way_junctions_two_lanes_and_long_blocks():
    town = build_town(TownSpec())
    assert len(town.junctions) == 4
    junction_edges = [(a, b) for a, b, k in town.graph.edges(data="kind") if k != "road"]
    assert len(junction_edges) == 4 * 4 * 3  # every approach to every other side
    inner = [e for e in town.road_edges if "sink" not in e[1] and "source" not in e[0]]
    assert inner and all(town.graph.edges[e]["lanes"] == 2 for e in town.road_edges)
    # junction centres are a block apart; roads between them are the block minus the two junction boxes
    assert {round(town.graph.edges[e]["length"]) for e in inner} == {150 - 2 * 12}


@pytest.mark.parametrize("scenario", [n for n in SCENARIOS.names() if n != "straight-road"])
def test_every_town_is_connected(scenario):
    town = build_town(ScenarioSpec(scenario).resolve().town)
    sinks = [n for n in town.graph if town.graph.out_degree(n) == 0]
    for a, b in town.road_edges:  # every road is reachable from an entry and leads on to an exit
        assert (a, b) in town.sources or any(nx.has_path(town.graph, src[1], a) for src in town.sources)
        assert b in sinks or any(nx.has_path(town.graph, b, sink) for sink in sinks)
    if town.spec.layout == "grid":  # grids have loops: from every entry to every road and exit
        for a, b in town.road_edges:
            assert (a, b) in town.sources or all(nx.has_path(town.graph, src[1], a) for src in town.sources)
            assert b in sinks or all(nx.has_path(town.graph, b, sink) for sink in sinks)


def test_routes_cross_three_segments_with_a_turn():
    env = make_env("town-grid").unwrapped
    for seed in range(5):
        env.reset(seed=seed)
        kinds = [env.town.graph.edges[e]["kind"] for e in env.route.edges]
        assert kinds.count("road") >= 3
        assert any(k.startswith("turn") for k in kinds)


def test_observation_spaces_dtypes_and_units():
    env = make_env("town-grid")
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert obs["camera"].dtype == np.uint8 and obs["camera"].shape == (64, 64, 3)
    assert obs["lidar"].dtype == np.float32 and obs["lidar"].shape == (64, 3)
    lidar = schema.lidar_layout()
    assert set(np.unique(obs["lidar"][:, lidar.index("kind")])) <= set(range(len(schema.LIDAR_HIT_KINDS)))
    assert np.all(np.linalg.norm(obs["lidar"][:, lidar.indices(("x", "y"))], axis=1) <= 50.0 + 1e-3)
    tel = obs["telemetry"]
    ego = env.unwrapped.vehicle
    t = schema.telemetry_layout_for(len(tel)).index
    assert tel[t("speed")] == pytest.approx(ego.speed)  # m/s
    assert tel[t("x")] == pytest.approx(ego.position[0], abs=1e-3)  # m, world frame
    assert (tel[t("heading_cos")], tel[t("heading_sin")]) == pytest.approx((np.cos(ego.heading), np.sin(ego.heading)))
    goal_ego = tel[[t("goal_x"), t("goal_y")]]
    assert np.linalg.norm(goal_ego) == pytest.approx(np.linalg.norm(info["goal"] - ego.position), rel=1e-4)
    g = obs["graph"]
    n = schema.node_layout().index
    assert g["nodes"].shape[0] == g["adjacency"].shape[0] == g["mask"].shape[0]
    ego_node = g["nodes"][0]  # node 0 is the ego at the origin, with its footprint
    assert ego_node[n("is_ego")] == 1.0 and ego_node[n("x")] == ego_node[n("y")] == 0.0
    assert (ego_node[n("length")], ego_node[n("width")]) == (ego.LENGTH, ego.WIDTH)
    assert np.allclose(g["adjacency"], g["adjacency"].T)
    assert obs["valid"].tolist() == [1.0] * len(schema.VALIDITY_FLAGS)  # no noise: every modality measured


def test_reset_info_is_the_documented_planning_api():
    env = make_env(ScenarioSpec("town-grid", {"policy_frequency": 10, "simulation_frequency": 20}))
    _, info = env.reset(seed=0)
    assert set(schema.RESET_INFO) <= set(info)
    ego = env.unwrapped.vehicle
    assert info["policy_dt"] == pytest.approx(0.1)
    assert info["ego_size"] == {"length": ego.LENGTH, "width": ego.WIDTH}


def test_every_registered_scenario_builds_and_steps():
    for name in SCENARIOS.names():
        env = make_env(name)
        env.reset(seed=0)
        env.step(env.action_space.sample())


def test_bad_scenario_params_are_errors():
    with pytest.raises(ConfigError, match="scenario.params.town.rowz"):
        ScenarioSpec("town-grid", {"town": {"rowz": 3}}).resolve()
    with pytest.raises(ConfigError, match="traffic_density"):
        ScenarioSpec("town-grid", {"traffic_density": -1}).resolve()


@pytest.mark.parametrize(
    "params, match",
    [
        ({"duration": 0}, "duration must be more than 0 and at most 3600 s"),
        ({"policy_frequency": 4}, "positive multiple of policy_frequency"),
    ],
)
def test_bad_episode_params_are_errors(params, match):
    with pytest.raises(ConfigError, match=match):
        ScenarioSpec("town-grid", params).resolve()
