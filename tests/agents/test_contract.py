"""The agent contract, over every registered agent."""

import numpy as np
import pytest

from urbanexp.agents import AGENTS, AgentSpec, build_agent, load_agent
from urbanexp.agents.base import stack_observations
from urbanexp.envs import make_env
from urbanexp.pipelines.rollout import RolloutLoop, collect


@pytest.fixture(scope="module")
def envs():
    return [make_env("town-grid") for _ in range(2)]


@pytest.mark.parametrize("name", AGENTS.names())
def test_act_returns_bounded_actions_for_a_batch(name, envs):
    agent = build_agent(AgentSpec(name), envs[0].observation_space, envs[0].action_space, seed=1)
    obs, infos = zip(*(env.reset(seed=s) for s, env in enumerate(envs)), strict=False)
    for slot, info in enumerate(infos):
        agent.on_episode_start(slot, info)
    result = agent.act(stack_observations(list(obs)), deterministic=True)
    assert result.actions.shape == (2, 2)
    assert np.all(np.abs(result.actions) <= 1.0) and np.all(np.isfinite(result.actions))
    for value in result.extras.values():
        assert len(value) == 2


@pytest.mark.parametrize("name", AGENTS.names())
def test_save_and_load_rebuild_the_same_agent(name, envs, tmp_path):
    agent = build_agent(AgentSpec(name), envs[0].observation_space, envs[0].action_space, seed=2)
    obs, info = envs[0].reset(seed=5)
    agent.on_episode_start(0, info)
    before = agent.act(stack_observations([obs]), deterministic=True).actions
    loaded = load_agent(agent.save(tmp_path / "agent.pt"))
    assert type(loaded) is type(agent) and loaded.config == agent.config
    loaded.on_episode_start(0, info)
    if name != "random":  # random acts on its own seeded stream, not on its inputs
        assert np.allclose(loaded.act(stack_observations([obs]), deterministic=True).actions, before, atol=1e-6)


@pytest.mark.parametrize("name", AGENTS.names())
def test_learn_returns_finite_named_diagnostics(name, envs):
    cls = AGENTS.get(name)
    params = {"epochs": 1} if cls.trainable and not cls.learns_from_demos else {}
    if name == "resnet-sl":  # ResNet-18's size takes tens of seconds per pass on a loaded CPU; the contract is the same
        params = {"width": 8, "blocks": [1, 1]}
    agent = build_agent(
        AgentSpec(name, params),
        envs[0].observation_space,
        envs[0].action_space,
        seed=3,
    )
    rollout, _ = collect(RolloutLoop(envs, agent, iter(range(100))), 8)
    assert rollout.rewards.shape == (8, 2) and rollout.actions.shape == (8, 2, 2)
    before = {k: v.clone() for k, v in agent.get_weights().items()}
    stats = agent.learn(rollout)
    if agent.learns_from_demos:  # one supervised pass with the rollout's actions as targets
        assert set(stats) == {"losses/loss_imitation"}
    elif agent.trainable:
        assert {"losses/loss_objective", "losses/loss_critic", "losses/kl_approx"} <= set(stats)
    if agent.trainable:
        assert all(np.isfinite(v) for v in stats.values())
        weights = agent.get_weights()
        assert any(not (before[k] == v).all() for k, v in weights.items())  # learning changed the weights
        other = build_agent(AgentSpec(name, params), envs[0].observation_space, envs[0].action_space, seed=4)
        other.set_weights(weights)
        assert all((other.get_weights()[k] == v).all() for k, v in weights.items())
    else:
        assert stats == {}


def test_unknown_agent_lists_the_known_ones(envs):
    from urbanexp.platform.errors import UnknownNameError

    with pytest.raises(UnknownNameError, match="astar, bc, .*ppo-gnn, random, resnet-sl"):
        build_agent(AgentSpec("ppo"), envs[0].observation_space, envs[0].action_space)
