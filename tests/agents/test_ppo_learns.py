"""PPO really learns: on the short, empty, straight-road variant it clears the random policy by far."""

import numpy as np
import pytest
import torch

from urbanexp.agents import AgentSpec, build_agent
from urbanexp.envs import make_env
from urbanexp.pipelines.rollout import RolloutLoop, collect, run_episodes
from urbanexp.platform.seeding import endless_seeds

EVAL_SEEDS = range(1000, 1020)


def success_rate(agent, envs, deterministic):
    episodes = run_episodes(RolloutLoop(envs, agent, iter(EVAL_SEEDS)), deterministic=deterministic)
    return float(np.mean([e.metrics["success"] for e in episodes]))


@pytest.mark.slow
def test_ppo_success_after_3k_steps_is_well_above_random():
    torch.set_num_threads(1)
    envs = [make_env("straight-road") for _ in range(4)]
    space, actions = envs[0].observation_space, envs[0].action_space
    random_rate = success_rate(build_agent(AgentSpec("random"), space, actions, seed=0), envs, False)
    agent = build_agent(AgentSpec("ppo-gnn"), space, actions, seed=0)
    untrained_rate = success_rate(agent, envs, True)
    loop = RolloutLoop(envs, agent, endless_seeds(7))
    for _ in range(6):  # 6 × 4 envs × 128 steps = 3072 steps
        rollout, _ = collect(loop, 128)
        agent.learn(rollout)
    trained_rate = success_rate(agent, envs, True)
    assert random_rate <= 0.2 and untrained_rate <= 0.2
    assert trained_rate >= random_rate + 0.5, (random_rate, untrained_rate, trained_rate)
