"""The imitation baselines (bc, resnet-sl): the loss falls, they act through the rollout loop, bc clones A*."""

import numpy as np
import pytest
import torch

from urbanexp.agents import AgentSpec, build_agent
from urbanexp.agents.imitation import demo_batch
from urbanexp.envs import make_env
from urbanexp.pipelines.rollout import RolloutLoop, collect, run_episodes

SMALL = {"bc": {"batch_size": 16}, "resnet-sl": {"batch_size": 16, "width": 8, "blocks": [1, 1]}}


@pytest.fixture(scope="module")
def envs():
    return [make_env("straight-road") for _ in range(2)]


@pytest.fixture(scope="module")
def expert_rollout(envs):
    expert = build_agent(AgentSpec("astar"), envs[0].observation_space, envs[0].action_space)
    rollout, _ = collect(RolloutLoop(envs, expert, iter(range(100))), 8)
    return rollout


@pytest.mark.parametrize("name", ["bc", "resnet-sl"])
def test_the_loss_falls_on_a_fixed_batch(name, envs, expert_rollout):
    agent = build_agent(AgentSpec(name, SMALL[name]), envs[0].observation_space, envs[0].action_space, seed=0)
    losses = [agent.learn(expert_rollout)["losses/loss_imitation"] for _ in range(10)]
    assert all(np.isfinite(losses)) and losses[-1] < 0.5 * losses[0], losses


@pytest.mark.parametrize("name", ["bc", "resnet-sl"])
def test_it_acts_through_the_rollout_loop(name, envs):
    agent = build_agent(AgentSpec(name, SMALL[name]), envs[0].observation_space, envs[0].action_space, seed=0)
    (episode,) = run_episodes(RolloutLoop(envs[:1], agent, iter([3])))
    assert episode.seed == 3 and episode.metrics["steps"] > 0


@pytest.mark.slow
def test_bc_clones_the_straight_road_expert_and_succeeds_more_than_random(envs, tmp_path, write_demos):
    write_demos(envs, tmp_path, range(10))
    # The camera pathway is left out only to fit the test's time: the road is empty, telemetry and graph suffice.
    params = {"max_epochs": 40, "patience": 8, "use_camera": False}
    agent = build_agent(AgentSpec("bc", params), envs[0].observation_space, envs[0].action_space, seed=0)
    summary = agent.fit(tmp_path)
    assert summary["demos/episodes_kept"] == 10 and summary["demos/validation_samples"] > 0
    batch = demo_batch(tmp_path, list(range(10)))
    predicted = agent.act(batch.observations).actions
    assert np.abs(predicted - batch.actions).mean() < 0.1
    held_out = range(100, 104)
    cloned = run_episodes(RolloutLoop(envs, agent, iter(held_out)))
    random = build_agent(AgentSpec("random"), envs[0].observation_space, envs[0].action_space, seed=0)
    baseline = run_episodes(RolloutLoop(envs, random, iter(held_out)))
    # Random reaches the end of the short straight road now and then (1 of these 4 seeds).
    cloned_success = np.mean([e.metrics["success"] for e in cloned])
    assert cloned_success >= 0.75 and cloned_success > np.mean([e.metrics["success"] for e in baseline])


def test_keep_last_ends_with_the_final_epochs_weights_and_best_with_the_best_epochs(envs, tmp_path, write_demos):
    write_demos(envs, tmp_path, range(4))
    params = {"max_epochs": 4, "patience": 4, "batch_size": 16, "use_camera": False, "learning_rate": 0.05}

    def fitted(**changes):
        agent = build_agent(AgentSpec("bc", {**params, **changes}), envs[0].observation_space, envs[0].action_space)
        losses = []
        summary = agent.fit(tmp_path, lambda m, epoch: losses.append(m["losses/validation_loss"]))
        return agent, summary, losses

    best, summary, losses = fitted()
    last, _, same_losses = fitted(keep="last")
    assert losses == same_losses and summary["train/epochs_run"] == 4  # the same training, to the end
    assert summary["train/best_epoch"] == int(np.argmin(losses)) < 3, losses  # lr 0.05 overshoots after it
    # the best epoch's weights are those of a run stopped after it; keep=last, those after the fourth epoch
    stopped, _, _ = fitted(max_epochs=summary["train/best_epoch"] + 1, keep="last")
    for name, weights in best.get_weights().items():
        assert torch.equal(weights, stopped.get_weights()[name])
    assert any(not torch.equal(w, last.get_weights()[k]) for k, w in best.get_weights().items())
