"""ppo-gnn's learning-rate schedule: linear annealing over the budget the training loop plans, resumable."""

import pytest

from urbanexp.agents import AgentSpec, build_agent, checkpoint, load_agent
from urbanexp.envs import make_env
from urbanexp.pipelines.rollout import RolloutLoop, collect
from urbanexp.platform.errors import ConfigError


@pytest.fixture(scope="module")
def env():
    return make_env("straight-road")


@pytest.mark.parametrize("name", ["ppo-gnn", "hrl"])
def test_linear_schedule_falls_with_the_steps_learned_of_the_planned_budget_and_resumes_where_it_was(
    name, env, tmp_path
):
    params = {"epochs": 1, "learning_rate": 1e-3, "learning_rate_schedule": "linear"}
    agent = build_agent(AgentSpec(name, params), env.observation_space, env.action_space, seed=0)
    agent.plan_training(32)
    loop = RolloutLoop([env], agent, iter(range(100)))
    rates = []
    for _ in range(2):
        rollout, _ = collect(loop, 8)
        rates.append(agent.learn(rollout)["charts/learning_rate"])
    assert rates == pytest.approx([1e-3, 0.75e-3])
    resumed = load_agent(agent.save(tmp_path / "agent.pt"))
    # a loaded agent's optimizer holds the config's rate, not the last scheduled one (adapt fine-tunes with it)
    assert resumed.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3)
    resumed.plan_training(32)
    rollout, _ = collect(loop, 8)
    assert resumed.learn(rollout)["charts/learning_rate"] == pytest.approx(0.5e-3)
    assert resumed.optimizer.param_groups[0]["lr"] == pytest.approx(0.5e-3)


def test_constant_schedule_keeps_the_rate_and_a_bad_name_is_refused(env):
    agent = build_agent(AgentSpec("ppo-gnn", {"epochs": 1}), env.observation_space, env.action_space, seed=0)
    agent.plan_training(16)
    loop = RolloutLoop([env], agent, iter(range(100)))
    rates = [agent.learn(collect(loop, 8)[0])["charts/learning_rate"] for _ in range(2)]
    assert rates == pytest.approx([3e-4, 3e-4])  # linear would give 0 on the second
    with pytest.raises(ConfigError, match="learning_rate_schedule must be one of constant, linear, got 'cosine'"):
        build_agent(AgentSpec("ppo-gnn", {"learning_rate_schedule": "cosine"}), env.observation_space, env.action_space)


def test_hrl_counts_the_steps_of_a_rollout_without_decisions(env):
    params = {"epochs": 1, "learning_rate": 1e-3, "learning_rate_schedule": "linear", "option_steps": 100}
    agent = build_agent(AgentSpec("hrl", params), env.observation_space, env.action_space, seed=0)
    agent.plan_training(64)
    loop = RolloutLoop([env], agent, iter(range(100)))
    stats = [agent.learn(collect(loop, 8)[0]) for _ in range(4)]
    assert any(s["charts/decisions"] == 0 for s in stats)  # an option of 100 steps spans whole rollouts
    assert [s["charts/learning_rate"] for s in stats] == pytest.approx([1e-3, 0.875e-3, 0.75e-3, 0.625e-3])


def test_a_checkpoint_from_before_the_schedule_loads_with_no_steps_learned(env, tmp_path):
    params = {"epochs": 1, "learning_rate_schedule": "linear"}
    agent = build_agent(AgentSpec("ppo-gnn", params), env.observation_space, env.action_space, seed=0)
    agent.learn(collect(RolloutLoop([env], agent, iter(range(100))), 8)[0])
    path = agent.save(tmp_path / "agent.pt")
    data = checkpoint.read(path)
    del data["state"]["steps_learned"]
    checkpoint.write(path, data)
    loaded = load_agent(path)
    assert loaded.steps_learned == 0 and loaded.optimizer.param_groups[0]["lr"] == pytest.approx(3e-4)
