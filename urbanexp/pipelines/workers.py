"""Rollout workers: Ray actors that build their envs and agent from specs and run the rollout loop."""

from __future__ import annotations

import time
from collections import OrderedDict

import numpy as np

from urbanexp.agents import AgentSpec, Rollout, build_agent
from urbanexp.agents.onnx_acting import DECISIONS_BEFORE_TRACE
from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.pipelines.rollout import FinishedEpisode, RolloutLoop, Trajectory, collect, record_episodes, run_episodes
from urbanexp.platform.config import stable_id
from urbanexp.platform.seeding import child_seeds, endless_seeds

ENV_CACHE_SIZE = 4  # env sets a Ray worker process keeps between evaluation tasks (building a town takes time)
_ENVS: OrderedDict[str, list] = OrderedDict()


def evaluation_envs(scenario: ScenarioSpec, count: int) -> list:
    """``count`` envs of ``scenario``, reused across the tasks a worker process runs. A randomized scenario's
    envs are built afresh: its sampler's curriculum state would carry over from the worker's earlier tasks."""
    if scenario.resolve().randomize.enabled:
        return [make_env(scenario) for _ in range(count)]
    key = stable_id({"scenario": scenario, "count": count})
    if key not in _ENVS:
        _ENVS[key] = [make_env(scenario) for _ in range(count)]
        while len(_ENVS) > ENV_CACHE_SIZE:
            _ENVS.popitem(last=False)
    _ENVS.move_to_end(key)
    return _ENVS[key]


def run_chunk(
    scenario: ScenarioSpec,
    agent: AgentSpec,
    weights: dict | None,
    seeds: list[int],
    deterministic: bool,
    lean: bool = True,
) -> list[FinishedEpisode]:
    """One evaluation task: the seeded episodes ``seeds`` of ``agent`` (with ``weights``, if it learned) on
    ``scenario``, one env per seed in lockstep. The agent is built from the first seed, so what an episode does
    does not depend on which worker ran it or what it ran before. ``lean``: act through onnxruntime from the first
    decision (agents/onnx_acting.py); a training job's validation follows its rollouts' path instead."""
    import torch

    torch.set_num_threads(1)
    envs = evaluation_envs(scenario, len(seeds))
    policy = build_agent(
        agent, envs[0].observation_space, envs[0].action_space, seed=child_seeds(seeds[0], 1, "agent")[0]
    )
    if lean:
        policy.use_lean_acting()  # from the first decision: an episode never depends on what its process ran before
    if weights is not None:
        policy.set_weights(weights)
    return run_episodes(RolloutLoop(envs, policy, iter(seeds)), deterministic=deterministic)


class RolloutWorker:
    """Builds ``num_envs`` envs and one agent where it runs (specs travel, objects do not)."""

    def __init__(
        self, scenario: ScenarioSpec, agent: AgentSpec, num_envs: int, seed: int, env_steps_done: int = 0
    ) -> None:
        """``env_steps_done``: each env's steps before an interruption, so a curriculum resumes its schedule."""
        import torch

        torch.set_num_threads(1)
        self.envs = [make_env(scenario) for _ in range(num_envs)]
        for env in self.envs:
            sampler = getattr(env.unwrapped, "sampler", None)
            if sampler is not None and env_steps_done:
                sampler.resume(env_steps_done)
        self.agent = build_agent(
            agent,
            self.envs[0].observation_space,
            self.envs[0].action_space,
            seed=child_seeds(seed, 1, "agent")[0],
        )
        if getattr(self.agent.config, "lean_rollouts", False):  # the agent's choice (PPOConfig.lean_rollouts)
            self.agent.use_lean_acting(after=DECISIONS_BEFORE_TRACE)  # once enough decisions pay for the trace
        self.seed = seed
        self.agent_spec = agent
        self._train_loop: RolloutLoop | None = None

    def spaces(self):
        return self.envs[0].observation_space, self.envs[0].action_space

    def sample(self, weights: dict | None, steps: int) -> tuple[Rollout, list[FinishedEpisode], float]:
        """``steps`` steps of every env with the given weights; returns the rollout, ended episodes and steps/s."""
        if weights is not None:
            self.agent.set_weights(weights)
        if self._train_loop is None:
            self._train_loop = RolloutLoop(self.envs, self.agent, endless_seeds(self.seed))
        start = time.perf_counter()
        rollout, finished = collect(self._train_loop, steps)
        return rollout, finished, rollout.steps / max(time.perf_counter() - start, 1e-9)

    def evaluate(self, weights: dict | None, seeds: list[int], deterministic: bool) -> list[FinishedEpisode]:
        """Episodes of ``seeds`` on this actor's own envs (adapt's before and after, between its rollouts)."""
        if weights is not None:
            self.agent.set_weights(weights)
        return run_episodes(RolloutLoop(self.envs, self.agent, iter(seeds)), deterministic=deterministic)

    def validate(self, weights: dict, scenario: ScenarioSpec, seeds: list[int]) -> list[FinishedEpisode]:
        """Validation episodes of the current weights on another scenario (a held-out town), on this actor's CPU."""
        lean = getattr(self.agent.config, "lean_rollouts", False)  # training's choices rest on it: as the rollouts
        return run_chunk(scenario, self.agent_spec, weights, seeds, deterministic=True, lean=lean)

    def record(self, seeds: list[int], deterministic: bool = True) -> list[Trajectory]:
        """The episodes of ``seeds`` with every step kept (demonstrations)."""
        return record_episodes(RolloutLoop(self.envs, self.agent, iter(seeds)), deterministic=deterministic)


def concat_rollouts(parts: list[Rollout]) -> Rollout:
    """Join rollouts of equal length T from several workers along the env-slot axis."""

    def cat(items, axis):
        if isinstance(items[0], dict):
            return {k: cat([i[k] for i in items], axis) for k in items[0]}
        return np.concatenate(items, axis=axis)

    finals, offset = {}, 0
    for part in parts:
        finals.update({(t, n + offset): obs for (t, n), obs in part.final_observations.items()})
        offset += part.rewards.shape[1]
    return Rollout(
        observations=cat([p.observations for p in parts], 1),
        actions=cat([p.actions for p in parts], 1),
        rewards=cat([p.rewards for p in parts], 1),
        terminated=cat([p.terminated for p in parts], 1),
        truncated=cat([p.truncated for p in parts], 1),
        extras=cat([p.extras for p in parts], 1),
        final_observations=finals,
        last_observations=cat([p.last_observations for p in parts], 0),
        infos=cat([p.infos for p in parts], 1),
    )
