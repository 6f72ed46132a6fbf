"""PPOConfig.target_kl: an update stops at the first minibatch that drifted too far from the rollout's policy."""

import pytest
import torch

from urbanexp.agents import AgentSpec, build_agent
from urbanexp.envs import make_env
from urbanexp.pipelines.rollout import RolloutLoop, collect
from urbanexp.platform.errors import ConfigError

PARAMS = {"use_aux": False, "normalize_returns": False, "epochs": 10, "minibatch_size": 16, "learning_rate": 1e-2}


@pytest.fixture(scope="module")
def env():
    return make_env("straight-road")


def update(env, **params):
    agent = build_agent(AgentSpec("ppo-gnn", {**PARAMS, **params}), env.observation_space, env.action_space, seed=0)
    before = {k: v.clone() for k, v in agent.model.state_dict().items()}
    rollout, _ = collect(RolloutLoop([env], agent, iter(range(100))), 64)
    stats = agent.learn(rollout)
    moved = max(float((v - before[k]).abs().max()) for k, v in agent.model.state_dict().items())
    return stats, moved


def test_without_a_target_every_epoch_runs(env):
    stats, moved = update(env)
    assert stats["losses/epochs_run"] == 10
    assert moved > 0


@pytest.mark.parametrize("target", [1e-4, 1e-3])
def test_a_target_stops_the_epochs_before_a_step_beyond_one_and_a_half_times_it(env, target):
    stats, moved = update(env, target_kl=target)
    full, _ = update(env)
    assert 0 < stats["losses/epochs_run"] < 10  # it took some steps, then stopped
    assert moved > 0
    # every step taken started within 1.5 x target; without the target the same update drifts further
    assert stats["losses/kl_approx"] <= 1.5 * target
    assert full["losses/kl_approx"] > 1.5 * target


def test_a_non_positive_target_is_refused(env):
    with pytest.raises(ConfigError, match=r"target_kl must be positive \(or null: no early stopping\), got 0"):
        build_agent(AgentSpec("ppo-gnn", {"target_kl": 0}), env.observation_space, env.action_space)


def test_hrl_stops_its_epochs_too(env):
    torch.manual_seed(0)
    params = {"epochs": 10, "minibatch_size": 8, "learning_rate": 1e-2, "target_kl": 1e-5, "option_steps": 2}
    agent = build_agent(AgentSpec("hrl", params), env.observation_space, env.action_space, seed=0)
    stats = agent.learn(collect(RolloutLoop([env], agent, iter(range(100))), 64)[0])
    assert stats["losses/epochs_run"] < 10
