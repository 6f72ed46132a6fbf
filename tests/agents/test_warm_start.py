"""ppo-gnn's warm start from demonstrations: the actor clones the expert, the critic learns its returns."""

import numpy as np
import pytest
import torch

from urbanexp.agents import AgentSpec, build_agent
from urbanexp.agents.imitation import demo_batch
from urbanexp.agents.warm_start import discounted_returns
from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.platform.demos import DemoWriter
from urbanexp.platform.errors import ConfigError


def test_discounted_returns_run_backwards_from_zero_at_the_episode_end():
    np.testing.assert_allclose(discounted_returns(np.array([1.0, 0.0, 2.0]), 0.5), [1.5, 1.0, 2.0])


@pytest.fixture(scope="module")
def demos(tmp_path_factory, write_demos):
    envs = [make_env("straight-road") for _ in range(2)]
    folder = tmp_path_factory.mktemp("demos")
    write_demos(envs, folder, range(4))
    return folder, envs[0]


def _agent(env, **params):
    params = {"use_camera": False, "warm_start_batch_size": 32, **params}
    return build_agent(AgentSpec("ppo-gnn", params), env.observation_space, env.action_space, seed=0)


def test_the_warm_start_clones_the_expert_and_fits_its_returns_leaving_the_std(demos):
    folder, env = demos
    agent = _agent(env, warm_start_epochs=15)
    batch = demo_batch(folder, list(range(4)))
    before = np.abs(agent.act(batch.observations, deterministic=True).actions - batch.actions).mean()
    std = agent.model.log_std.detach().clone()
    history = []
    summary = agent.warm_start(folder, lambda metrics, epoch: history.append(metrics))
    after = np.abs(agent.act(batch.observations, deterministic=True).actions - batch.actions).mean()
    assert len(history) == 15 and summary["warm_start/episodes_kept"] == 4
    assert history[-1]["warm_start/actor_mse"] < 0.2 * history[0]["warm_start/actor_mse"]
    assert history[-1]["warm_start/critic_loss"] < 0.5 * history[0]["warm_start/critic_loss"]
    assert after < 0.1 and after < 0.5 * before, (before, after)
    assert torch.equal(agent.model.log_std.detach(), std)


def test_a_warm_start_with_no_successful_episode_says_so(demos, tmp_path):
    folder, env = demos
    empty = DemoWriter(tmp_path, env.observation_space, env.action_space, {"agent": {"name": "astar"}})
    del empty
    with pytest.raises(ConfigError, match="no episode reached the goal without a collision"):
        _agent(env).warm_start(tmp_path)


def test_demos_recorded_with_other_observations_are_refused_by_name(demos):
    folder, _ = demos
    other = make_env(ScenarioSpec("straight-road", {"sensors": {"lidar": {"rays": 32}}}))
    with pytest.raises(ConfigError, match=r"recorded with other observations .*\(lidar differ\)"):
        _agent(other).warm_start(folder)


def _rollout(agent, env):
    from urbanexp.pipelines.rollout import RolloutLoop, collect

    return collect(RolloutLoop([env], agent, iter(range(100))), 32)[0]


def _demo_mse(agent, folder) -> float:
    batch = demo_batch(folder, list(range(4)))
    return float(np.mean((agent.act(batch.observations, deterministic=True).actions - batch.actions) ** 2))


def test_the_demo_loss_keeps_ppo_near_the_expert_and_decays_per_update(demos):
    folder, env = demos
    rollout_agent = _agent(env, warm_start_epochs=3)
    rollout_agent.warm_start(folder)
    rollout = _rollout(rollout_agent, env)
    results = {}
    for coef in (0.0, 20.0):
        agent = _agent(env, warm_start_epochs=3, demo_loss_coef=coef, demo_loss_decay=0.5, learning_rate=3e-3)
        agent.warm_start(folder)
        assert (agent.demos is None) == (coef == 0)
        before = _demo_mse(agent, folder)
        stats = [agent.learn(rollout) for _ in range(2)]
        results[coef] = (before, _demo_mse(agent, folder), stats)
    (before0, after0, stats0), (before20, after20, stats20) = results[0.0], results[20.0]
    assert before0 == pytest.approx(before20)  # the same warm start
    assert after20 < after0, (after0, after20)
    assert [s["charts/demo_loss_weight"] for s in stats20] == [20.0, 10.0]
    assert stats20[0]["losses/loss_demo"] > 0 and "losses/loss_demo" not in stats0[0]


def test_the_demo_loss_stops_below_its_floor_and_needs_demos(demos):
    folder, env = demos
    agent = _agent(env, demo_loss_coef=1.5e-3, demo_loss_decay=0.5)
    with pytest.raises(ConfigError, match="demo_loss_coef 0.0015 needs demonstrations"):
        agent.learn(_rollout(agent, env))
    agent.attach_demos(folder)  # as a resumed job: the kept samples, no fitting
    assert len(agent.demos) == len(demo_batch(folder, list(range(4))))
    rollout = _rollout(agent, env)
    first, second = agent.learn(rollout), agent.learn(rollout)
    assert "losses/loss_demo" in first and "losses/loss_demo" not in second  # 7.5e-4 is below 1e-3
    plain = _agent(env)
    plain.attach_demos(folder)
    assert plain.demos is None  # demo_loss_coef 0 keeps nothing


def test_a_resumed_agent_reloads_the_demos_and_goes_on_with_the_decayed_weight(demos, tmp_path):
    from urbanexp.agents import load_agent

    folder, env = demos
    agent = _agent(env, warm_start_epochs=1, demo_loss_coef=2.0, demo_loss_decay=0.5)
    agent.warm_start(folder)
    rollout = _rollout(agent, env)
    agent.learn(rollout)
    agent.save(tmp_path / "agent.pt")
    resumed = load_agent(tmp_path / "agent.pt")
    assert resumed.demos is None  # the samples are not in the checkpoint
    resumed.attach_demos(folder)
    assert resumed.learn(rollout)["charts/demo_loss_weight"] == 1.0  # the second update: 2.0 * 0.5
