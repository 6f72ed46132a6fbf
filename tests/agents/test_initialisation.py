"""ppo-gnn's ``orthogonal_init``: every weight layer orthogonal (CleanRL's layer_init), an input-sensitive start."""

import math

import numpy as np
import pytest
import torch
from torch import nn

from urbanexp.agents import AgentSpec, build_agent
from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.pipelines.rollout import stack_observations


@pytest.fixture(scope="module")
def town_grid():
    """An env and 24 of town-grid's observations from 4 routes."""
    env = make_env(ScenarioSpec("town-grid", {"traffic_density": 1.5}))
    observations = []
    for seed in range(4):
        obs, _ = env.reset(seed=seed)
        for _ in range(6):
            obs, *_ = env.step(np.array([0.3, 0.0]))
            observations.append(obs)
    return env, stack_observations(observations)


def _last_hidden_spread(agent, batch) -> float:
    """Mean over the actor's last hidden units of their standard deviation across ``batch``."""
    seen = {}
    hook = agent.model.actor[0].register_forward_hook(lambda _m, _i, out: seen.setdefault("h", out))
    agent.act(batch, deterministic=True)
    hook.remove()
    return float(seen["h"].std(0).mean())


@pytest.mark.parametrize("name", ["ppo-gnn", "sota-drl"])
def test_orthogonal_init_sets_every_layer_and_the_two_outputs_gains(town_grid, name):
    env, _ = town_grid
    agent = build_agent(AgentSpec(name, {"orthogonal_init": True}), env.observation_space, env.action_space, seed=1)
    layers = [m for m in agent.model.modules() if isinstance(m, nn.Linear | nn.Conv1d | nn.Conv2d)]
    outputs = {id(agent.model.actor[-1]): 0.01, id(agent.model.critic[-1]): 1.0}
    for layer in layers:
        w = layer.weight.detach().reshape(layer.weight.shape[0], -1)
        gain = outputs.get(id(layer), math.sqrt(2.0))
        # orthogonal: the rows (or columns, whichever are fewer) are orthonormal times the gain
        gram = w @ w.T if w.shape[0] <= w.shape[1] else w.T @ w
        assert torch.allclose(gram, gain**2 * torch.eye(gram.shape[0]), atol=1e-4 * max(gain**2, 1e-2))
        assert layer.bias is None or not layer.bias.detach().any()


def test_orthogonal_init_starts_a_policy_that_reads_its_observations(town_grid):
    env, batch = town_grid
    spread = {}
    for ortho in (False, True):
        agent = build_agent(AgentSpec("ppo-gnn", {"orthogonal_init": ortho}), env.observation_space, env.action_space)
        spread[ortho] = _last_hidden_spread(agent, batch)
    # torch's defaults shrink each layer's signal: the last hidden layer barely moves with the observation
    assert spread[False] < 0.005 < 0.03 < spread[True]
