"""The one rollout loop: steps a batch of envs with one agent, for training and evaluation alike."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from urbanexp.agents.base import LABEL_ACTION, Agent, Rollout, index_observations, stack_observations
from urbanexp.platform.fingerprint import observation_digest


@dataclass
class FinishedEpisode:
    slot: int
    seed: int
    episode_return: float
    termination: str
    metrics: dict[str, float]
    context: dict = field(default_factory=dict)  # the env's episode_context(): scenario, town, weather, ...
    first_observation: str = ""  # platform/fingerprint.py's observation_digest of the episode's reset observation


@dataclass
class Step:
    observations: dict[str, Any]  # batch the agent acted on
    actions: np.ndarray
    extras: dict[str, np.ndarray]
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    active: np.ndarray  # slots that stepped (evaluation idles slots once its seeds run out)
    infos: dict[str, np.ndarray] = field(default_factory=dict)  # the agent's info_keys, one value per slot
    final_observations: dict[int, dict[str, Any]] = field(default_factory=dict)  # slot -> obs before a reset
    # slot -> the observation after the last step, of every episode that ended (final_observations: truncations)
    ended_observations: dict[int, dict[str, Any]] = field(default_factory=dict)
    finished: list[FinishedEpisode] = field(default_factory=list)


class RolloutLoop:
    """N envs in lockstep; each slot resets with the next seed from ``seeds`` and idles when they run out."""

    def __init__(self, envs: list[gym.Env], agent: Agent, seeds: Iterator[int]) -> None:
        self.envs = envs
        self.agent = agent
        self.seeds = seeds
        self.obs: list[dict | None] = [None] * len(envs)
        self.episode_seed = [0] * len(envs)
        self.first_digest = [""] * len(envs)
        self.returns = np.zeros(len(envs))
        for slot in range(len(envs)):
            self._reset(slot)

    @property
    def active(self) -> np.ndarray:
        return np.array([o is not None for o in self.obs])

    def _reset(self, slot: int) -> None:
        seed = next(self.seeds, None)
        if seed is None:
            self.obs[slot] = None
            return
        self.obs[slot], info = self.envs[slot].reset(seed=int(seed))
        info = {**info, "episode_seed": int(seed)}  # what an agent's per-episode randomness is drawn from
        self.episode_seed[slot] = int(seed)
        self.first_digest[slot] = observation_digest(self.obs[slot])
        self.returns[slot] = 0.0
        self.agent.on_episode_start(slot, info)

    def step(self, deterministic: bool = False) -> Step:
        active = self.active
        template = next(o for o in self.obs if o is not None)
        batch = stack_observations([o if o is not None else template for o in self.obs])
        result = self.agent.act(batch, deterministic=deterministic)
        n = len(self.envs)
        rewards, terminated, truncated = np.zeros(n), np.zeros(n, bool), np.zeros(n, bool)
        infos = {k: np.zeros(n) for k in self.agent.info_keys}
        step = Step(batch, result.actions, result.extras, rewards, terminated, truncated, active, infos)
        for slot in np.flatnonzero(active):
            obs, reward, term, trunc, info = self.envs[slot].step(result.actions[slot])
            rewards[slot], terminated[slot], truncated[slot] = reward, term, trunc
            for key in infos:
                infos[key][slot] = float(info.get(key, 0.0))
            self.returns[slot] += reward
            self.obs[slot] = obs
            if term or trunc:
                if trunc and not term:
                    step.final_observations[slot] = obs
                step.ended_observations[slot] = obs
                step.finished.append(
                    FinishedEpisode(
                        slot,
                        self.episode_seed[slot],
                        float(self.returns[slot]),
                        info.get("termination", "unknown"),
                        info["episode_metrics"],
                        info.get("episode_context", {}),
                        self.first_digest[slot],
                    )
                )
                self._reset(slot)
        return step


def collect(loop: RolloutLoop, steps: int) -> tuple[Rollout, list[FinishedEpisode]]:
    """``steps`` lockstep steps of every slot as a time-major Rollout, with the episodes that ended."""
    records: list[Step] = [loop.step() for _ in range(steps)]
    finished = [e for s in records for e in s.finished]
    finals = {(t, slot): obs for t, s in enumerate(records) for slot, obs in s.final_observations.items()}
    rollout = Rollout(
        observations=stack_observations([s.observations for s in records]),
        actions=np.stack([s.actions for s in records]),
        rewards=np.stack([s.rewards for s in records]),
        terminated=np.stack([s.terminated for s in records]),
        truncated=np.stack([s.truncated for s in records]),
        extras={k: np.stack([s.extras[k] for s in records]) for k in records[0].extras},
        final_observations=finals,
        last_observations=stack_observations(loop.obs),
        infos={k: np.stack([s.infos[k] for s in records]) for k in records[0].infos},
    )
    return rollout, finished


def run_episodes(loop: RolloutLoop, deterministic: bool = True) -> list[FinishedEpisode]:
    """Run until every seed handed to the loop has finished its episode."""
    finished: list[FinishedEpisode] = []
    while loop.active.any():
        finished.extend(loop.step(deterministic=deterministic).finished)
    return finished


@dataclass
class Trajectory:
    """One whole episode as its slot saw it: T steps, T + 1 observations (the last one after the end)."""

    episode: FinishedEpisode
    observations: dict[str, Any]  # (T + 1, ...) stacked
    actions: np.ndarray  # (T, A)
    rewards: np.ndarray  # (T,)
    terminated: np.ndarray  # (T,) bool
    truncated: np.ndarray  # (T,) bool


def record_episodes(loop: RolloutLoop, deterministic: bool = True) -> list[Trajectory]:
    """``run_episodes``, keeping every step of each episode (for demonstrations)."""
    steps: list[list[tuple]] = [[] for _ in loop.envs]  # per slot: (obs, action, reward, terminated, truncated)
    out: list[Trajectory] = []
    while loop.active.any():
        step = loop.step(deterministic=deterministic)
        labels = step.extras.get(LABEL_ACTION, step.actions)  # the expert's clean action where it acts with noise
        for slot in np.flatnonzero(step.active):
            obs = index_observations(step.observations, slot)
            steps[slot].append((obs, labels[slot], step.rewards[slot], step.terminated[slot], step.truncated[slot]))
        for episode in step.finished:
            record, steps[episode.slot] = steps[episode.slot], []
            observations, actions, rewards, terminated, truncated = zip(*record, strict=True)
            out.append(
                Trajectory(
                    episode,
                    stack_observations([*observations, step.ended_observations[episode.slot]]),
                    np.stack(actions).astype(np.float32),
                    np.array(rewards, dtype=np.float64),
                    np.array(terminated, dtype=bool),
                    np.array(truncated, dtype=bool),
                )
            )
    return out
