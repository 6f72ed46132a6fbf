"""sota-drl's ego-attention: a distribution over the vehicles present, blind to padding and to node order."""

import numpy as np
import pytest
import torch

from urbanexp.agents import AgentSpec, build_agent
from urbanexp.agents.base import stack_observations
from urbanexp.envs import make_env
from urbanexp.platform import observations as schema
from urbanexp.platform.errors import ConfigError

LAYOUT = schema.node_layout()


def vehicle(x, y, vx):
    return schema.pack_nodes(
        LAYOUT,
        "vehicle",
        {"x": x, "y": y, "vx": vx, "vy": 0.0, "cos_h": 1.0, "sin_h": 0.0, "length": 5.0, "width": 2.0, "priority": 1.0},
    )[0]


@pytest.fixture(scope="module")
def setup():
    """The agent and a batch of two observations: three vehicles in slots 1-3, a padded slot holding garbage."""
    env = make_env("town-grid")
    obs, _ = env.reset(seed=0)
    agent = build_agent(AgentSpec("sota-drl"), env.observation_space, env.action_space, seed=0)
    nodes, mask = obs["graph"]["nodes"].copy(), obs["graph"]["mask"].copy()
    rows = (vehicle(12.0, 0.0, -2.0), vehicle(-8.0, 4.0, 1.0), vehicle(30.0, -4.0, 0.0))
    for slot, row in zip((1, 2, 3), rows, strict=True):
        nodes[slot], mask[slot] = row, 1.0
    padded = len(nodes) - 1
    nodes[padded], mask[padded] = vehicle(3.0, 0.0, -9.0), 0.0  # a vehicle's features in a slot marked absent
    obs["graph"] = {**obs["graph"], "nodes": nodes, "mask": mask}
    return agent, stack_observations([obs, obs]), padded


def test_the_weights_sum_to_one_over_the_present_vehicles_and_the_ego(setup):
    agent, batch, padded = setup
    weights = agent.attention_weights(batch)
    assert weights.shape == (2, agent.config.heads, batch["graph"]["nodes"].shape[1])
    assert torch.allclose(weights.sum(-1), torch.ones(2, agent.config.heads))
    nodes, mask = batch["graph"]["nodes"][0], batch["graph"]["mask"][0]
    attended = (mask > 0) & (nodes[:, LAYOUT.index("is_vehicle")] + nodes[:, LAYOUT.index("is_obstacle")] > 0)
    attended[schema.EGO_NODE] = True
    assert (weights[0][:, ~torch.as_tensor(attended)] == 0).all()  # padding and waypoints get nothing
    assert (weights[0][:, [schema.EGO_NODE, 1, 2, 3]] > 0).all()
    assert not attended[padded]


def test_padded_slots_do_not_change_the_action(setup):
    agent, batch, padded = setup
    before = agent.act(batch, deterministic=True).actions
    batch["graph"]["nodes"][:, padded] = vehicle(1.0, 0.5, 5.0)
    assert np.allclose(agent.act(batch, deterministic=True).actions, before, atol=1e-6)


def test_shuffling_the_vehicle_nodes_keeps_the_action(setup):
    agent, batch, _ = setup
    before = agent.act(batch, deterministic=True).actions
    weights = agent.attention_weights(batch)
    order = np.arange(batch["graph"]["nodes"].shape[1])
    order[1:] = np.random.default_rng(0).permutation(order[1:])  # the ego stays first (EGO_NODE)
    graph = batch["graph"]
    shuffled = {
        **batch,
        "graph": {
            "nodes": graph["nodes"][:, order],
            "mask": graph["mask"][:, order],
            "adjacency": graph["adjacency"][:, order][:, :, order],
        },
    }
    assert np.allclose(agent.act(shuffled, deterministic=True).actions, before, atol=1e-5)
    assert torch.allclose(agent.attention_weights(shuffled), weights[..., order], atol=1e-6)


def test_attend_to_names_node_types():
    from urbanexp.agents.sota_drl import SotaDRLConfig
    from urbanexp.platform.config import from_dict

    with pytest.raises(ConfigError, match="attend_to must name node types among vehicle, obstacle, waypoint"):
        from_dict(SotaDRLConfig, {"attend_to": ["pedestrian"]}, "agent")
