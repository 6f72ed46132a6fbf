"""learner_processes 2: the encoder's half-minibatch forward and backward in a second process give the
one-process update (up to the order of float additions), and a helper that dies leaves one process going on."""

import pytest
import torch

from urbanexp.agents import AgentSpec, build_agent
from urbanexp.envs import make_env
from urbanexp.pipelines.rollout import RolloutLoop, collect
from urbanexp.platform.errors import ConfigError

PARAMS = {"normalize_returns": False, "epochs": 2, "minibatch_size": 16, "learning_rate": 1e-3, "entropy_coef": 0.01}


@pytest.fixture(scope="module")
def rollout():
    env = make_env("town-grid")
    agent = build_agent(AgentSpec("ppo-gnn", PARAMS), env.observation_space, env.action_space, seed=0)
    return env, collect(RolloutLoop([env], agent, iter(range(100))), 48)[0]


def learned(rollout, **params):
    env, data = rollout
    agent = build_agent(AgentSpec("ppo-gnn", {**PARAMS, **params}), env.observation_space, env.action_space, seed=0)
    agent.plan_training(10_000)
    stats = agent.learn(data)
    return agent, stats


def test_two_processes_make_the_one_process_update(rollout):
    threads = torch.get_num_threads()
    one, one_stats = learned(rollout)
    two, two_stats = learned(rollout, learner_processes=2)
    assert two._helper is not None and two._helper.process.is_alive()  # the update really ran split
    before, _ = learned(rollout, epochs=1, learning_rate=1e-12)  # the same start, barely moved
    moved = max(float((v - before.get_weights()[k]).abs().max()) for k, v in one.get_weights().items())
    worst = max(float((v - two.get_weights()[k]).abs().max()) for k, v in one.get_weights().items())
    print(f"moved {moved:.3g}, largest difference {worst:.3g}")
    assert moved > 1e-4 and worst < 1e-3 * moved  # every weight moved the same, to float rounding
    for key in ("losses/loss_objective", "losses/loss_critic", "losses/loss_aux_collision", "losses/kl_approx"):
        assert two_stats[key] == pytest.approx(one_stats[key], rel=1e-3, abs=1e-6), key
    assert torch.get_num_threads() == threads  # the learner's one thread per process ends with the update
    two._helper.close()
    assert not two._helper.process.is_alive()


def test_a_helper_that_dies_leaves_the_update_to_one_process(rollout):
    agent, _ = learned(rollout, learner_processes=2)
    threads = torch.get_num_threads()
    agent._helper.process.kill()
    agent._helper.process.join()
    stats = agent.learn(rollout[1])
    assert agent._helper is None and agent._helper_failed
    assert stats["losses/epochs_run"] == 2 and torch.isfinite(torch.tensor(stats["losses/loss"]))
    assert torch.get_num_threads() == threads


def test_learner_processes_other_than_one_or_two_are_refused(rollout):
    env, _ = rollout
    with pytest.raises(ConfigError, match=r"learner_processes must be 1 or 2, got 3"):
        build_agent(AgentSpec("ppo-gnn", {"learner_processes": 3}), env.observation_space, env.action_space)
