"""The agent contract every agent keeps, and the spec that builds one on any worker.

An agent acts on a *batch* of observations (a dict of stacked arrays, one row per env slot) and
returns actions in the env's [-1, 1] box. Learners also ``learn`` from rollouts and expose weights;
``save``/``load`` keep the constructor arguments and the registered name beside the state, so a
checkpoint rebuilds its agent, whichever package registered it.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from urbanexp.agents import checkpoint
from urbanexp.platform.config import from_dict, to_dict
from urbanexp.platform.observations import observation_signature


@dataclass(frozen=True)
class AgentSpec:
    """A registered agent name plus its config overrides; plain data that travels to Ray workers."""

    name: str
    params: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "params": to_dict(self.params)}


@dataclass
class ActResult:
    actions: np.ndarray  # (B, action_dim) in [-1, 1]
    extras: dict[str, np.ndarray] = field(default_factory=dict)  # per-row values a learner needs later


# extras key: the action a demonstration records where it differs from the one executed (an expert acting with
# noise, DART: the noisy action drives, the clean one is the label)
LABEL_ACTION = "label_action"


@dataclass
class Rollout:
    """Time-major transitions from N env slots over T steps; observations are dicts of (T, N, ...) arrays."""

    observations: dict[str, Any]
    actions: np.ndarray  # (T, N, A)
    rewards: np.ndarray  # (T, N)
    terminated: np.ndarray  # (T, N) bool
    truncated: np.ndarray  # (T, N) bool
    extras: dict[str, np.ndarray]  # (T, N, ...) from ActResult.extras
    final_observations: dict[tuple[int, int], dict[str, Any]]  # (t, n) -> obs before a truncation reset
    last_observations: dict[str, Any]  # (N, ...) observations after the last step
    infos: dict[str, np.ndarray] = field(default_factory=dict)  # (T, N) per-step info values the agent asked for

    @property
    def steps(self) -> int:
        return int(self.rewards.size)


class Agent(abc.ABC):
    """Base of every agent; subclasses set ``config_class`` (a frozen dataclass) and implement ``act``."""

    config_class: ClassVar[type]
    trainable: ClassVar[bool] = False
    # One line for `urbanexp agents`: what the agent is (without its own, its docstring's first line is shown).
    summary: ClassVar[str] = ""
    # Trained offline on demonstrations (agents/imitation.py ``fit``) instead of from its own rollouts.
    learns_from_demos: ClassVar[bool] = False
    # Learns online, and can start from demonstrations first (``warm_start``) when its train job names some.
    warm_starts_from_demos: ClassVar[bool] = False
    # Per-step ``info`` scalars the rollout loop records into ``Rollout.infos`` for ``learn`` (e.g. "crashed").
    info_keys: tuple[str, ...] = ()
    # Set on the instance by build_agent/load_agent: the name it was built under. Never a class
    # attribute a subclass could inherit (a plugin subclassing ppo-gnn must not save as ppo-gnn).
    registered_name: str | None = None

    def __init__(
        self, observation_space: gym.spaces.Dict, action_space: gym.spaces.Box, config: Any, seed: int = 0
    ) -> None:
        self.observation_space = observation_space
        self.action_space = action_space
        self.config = config
        self.seed = seed

    @classmethod
    def from_spec(cls, spec: AgentSpec, observation_space, action_space, seed: int = 0) -> Agent:
        return cls(
            observation_space, action_space, from_dict(cls.config_class, spec.params, f"agent {spec.name}"), seed
        )

    @abc.abstractmethod
    def act(self, observations: dict[str, Any], deterministic: bool = False) -> ActResult:
        """Actions for a batch of observations."""

    def use_lean_acting(self, after: int = 0) -> bool:
        """Called by the processes that only act (rollout workers, evaluation tasks): switch to the cheapest path
        that gives the same actions (ppo-gnn: onnxruntime, to 1e-5) after ``after`` decisions (rows); True if it
        will. The default keeps acting as is."""
        return False

    def on_episode_start(self, slot: int, info: dict[str, Any]) -> None:  # noqa: B027 (an optional hook)
        """Called by the rollout loop when env slot ``slot`` starts an episode (``info`` from reset)."""

    def plan_training(self, total_steps: int) -> None:  # noqa: B027 (an optional hook)
        """Called by the training loop before the first update with the job's whole budget in env steps (a
        resumed job passes the same budget): what a learning-rate schedule runs over."""

    def warm_start(self, folder: str | Path, log=None) -> dict[str, float]:
        """Fit to the demonstrations at ``folder`` before online training (``warm_starts_from_demos`` agents);
        ``log(metrics, epoch)`` after each pass; returns what the run records."""
        raise NotImplementedError(f"agent '{self.name}' does not warm-start from demonstrations")

    def attach_demos(self, folder: str | Path) -> None:  # noqa: B027 (an optional hook)
        """Called instead of ``warm_start`` when a job that names demonstrations resumes from a checkpoint: an
        agent that also learns from them during training reloads them here."""

    def learn(self, rollout: Rollout) -> dict[str, float]:
        """Update from a rollout; returns named diagnostics. Agents that do not learn return nothing."""
        return {}

    def get_weights(self) -> dict[str, Any]:
        return {}

    def set_weights(self, weights: dict[str, Any]) -> None:  # noqa: B027 (an optional hook)
        pass

    def state(self) -> dict[str, Any]:
        """Everything beyond the config that ``load`` needs (weights, optimiser state)."""
        return self.get_weights()

    def load_state(self, state: dict[str, Any]) -> None:
        self.set_weights(state)

    def save(self, path: str | Path) -> Path:
        """Write the checkpoint: tensors and plain data only (``checkpoint.write`` refuses anything else), the
        spaces as plain descriptions, so ``load_agent`` reads it with ``torch.load(weights_only=True)``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        return checkpoint.write(
            path,
            {
                "agent": self.name,
                "config": to_dict(self.config),
                "observation_space": checkpoint.space_to_data(self.observation_space),
                "observation_schema": observation_signature(self.observation_space),
                "action_space": checkpoint.space_to_data(self.action_space),
                "seed": self.seed,
                "state": self.state(),
            },
        )

    @property
    def name(self) -> str:
        """The registered name this agent was built under: what ``save`` stores and ``load_agent`` resolves."""
        if self.registered_name is None:
            from urbanexp.agents.registry import registered_name  # here: the registry imports this module

            self.registered_name = registered_name(type(self))
        return self.registered_name


def stack_observations(observations: list[dict[str, Any]]) -> dict[str, Any]:
    """List of (nested) dict observations → dict of stacked arrays."""
    first = observations[0]
    return {
        k: stack_observations([o[k] for o in observations])
        if isinstance(first[k], dict)
        else np.stack([o[k] for o in observations])
        for k in first
    }


def index_observations(batch: dict[str, Any], index) -> dict[str, Any]:
    return {k: index_observations(v, index) if isinstance(v, dict) else v[index] for k, v in batch.items()}
