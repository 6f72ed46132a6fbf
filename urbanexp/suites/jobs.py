"""Jobs as written in a suite file (JobConfig) and as resolved (JobSpec), and what stages resolve them with."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

from urbanexp.agents import AGENTS, AgentSpec, validate_agent_spec
from urbanexp.envs import SCENARIOS, ScenarioSpec
from urbanexp.envs.config import HELD_OUT_TOWNS, SAME_CORE_IN_ID
from urbanexp.envs.episode.randomization import DRAWN_PARAMS
from urbanexp.platform.config import deep_merge, require, stable_id, to_dict
from urbanexp.platform.errors import UnknownNameError
from urbanexp.platform.tracking import POLICY_KINDS

# Bounds no honest suite exceeds (town-ppo trains 102,400 steps per seed; 1e9 steps at 100 steps/s is 4 months):
# a value past them is a typo (an extra zero, 10**12), stopped here and not after hours on a worker.
MAX_TOTAL_STEPS = 10**9  # env steps of one train job
MAX_ROLLOUT_STEPS = 100_000  # steps per env slot between updates
MAX_EPISODES = 10**6  # episodes of one evaluate job
MAX_WORKERS = 256  # Ray rollout actors per job
MAX_ENVS_PER_WORKER = 64


def within(value: int, high: int, where: str, name: str) -> None:
    require(1 <= value <= high, where, f"{name} must be an integer 1-{high:,}, got {value:,}")


@dataclass(frozen=True)
class NamedParams:
    name: str
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ValidationConfig:
    """Early stopping of a train job on held-out validation towns (the paper's "convergence in route success
    rate across multiple held-out validation towns"): every ``every`` env steps the current policy drives
    ``episodes`` seeded episodes per town; training stops once the mean success rate has not improved by
    ``min_delta`` for ``patience`` validations in a row."""

    towns: tuple[str, ...] = ("town-grid-4x4", "mixed-town")
    every: int = 4096  # [env steps] between validations
    episodes: int = 4  # per town
    patience: int = 3  # validations without improvement before training stops
    min_delta: float = 0.02  # improvement of the mean success rate that counts
    scenario: dict[str, Any] = field(default_factory=dict)  # overrides for every validation town

    def validate(self, where: str) -> None:
        require(len(self.towns) > 0, where, "towns must name at least one held-out scenario")
        bad = [t for t in self.towns if t not in HELD_OUT_TOWNS]
        require(
            not bad,
            where,
            f"validation towns must be held out, got {', '.join(bad)}; held-out towns: {', '.join(HELD_OUT_TOWNS)}",
        )
        require(
            self.every > 0 and self.episodes > 0 and self.patience > 0,
            where,
            "every, episodes and patience must be positive integers",
        )
        require(self.min_delta >= 0, where, f"min_delta must be >= 0, got {self.min_delta}")


@dataclass(frozen=True)
class ValidationSpec(ValidationConfig):
    """A train job's ValidationConfig as resolved: with each validation town's scenario."""

    scenarios: dict[str, ScenarioSpec] = field(default_factory=dict)


@dataclass(frozen=True)
class JobConfig:
    """One job as written in a suite file; which fields a kind takes is in kinds.JOB_KINDS."""

    name: str
    kind: str
    agent: NamedParams | None = None
    agents: tuple[NamedParams, ...] = ()  # evaluate/transfer: several agents, each on the same episodes
    policy_from: str | tuple[str, ...] | None = None  # the train job(s) whose final checkpoint is evaluated
    after: tuple[str, ...] = ()  # earlier jobs that must finish first (ordering only)
    scenario: dict[str, Any] = field(default_factory=dict)  # overrides of the suite scenario's params
    total_steps: int = 0  # train: env steps over all workers
    rollout_steps: int = 128  # train: steps per env slot between updates
    episodes: int = 0  # evaluate: seeded episodes (per grid cell, town or variant)
    deterministic: bool = True  # evaluate: act on the policy mean
    seed: int | None = None  # train: this job's own seed (training seeds within one suite); default the suite's
    validation: ValidationConfig | None = None  # train: early stopping on held-out towns
    grid: dict[str, Any] = field(default_factory=dict)  # evaluate: axis -> values ("0..7" is a range), one job a cell
    towns: tuple[str, ...] = ()  # transfer: held-out scenarios (default all); adapt: one job per named town
    base: str | None = None  # ablation: the train job whose variants are trained
    variants: tuple[str, ...] = ()  # ablation: which (default all)
    seeds: tuple[int, ...] = ()  # ablation: training seeds (default the base job's)
    adapt: dict[str, Any] = field(default_factory=dict)  # adapt: AdaptConfig overrides (agents/adaptation.py)
    demos_from: str | None = None  # train (an agent that learns from demos): the demos job whose episodes it copies
    demos_dir: str | None = None  # train: or a folder written by `urbanexp demos collect`
    resources: dict[str, Any] = field(default_factory=dict)  # resources.JobResources over the suite's
    policy_lag: int = 0  # train: 1 lets the workers collect the next rollout while the learner updates


# Fields of a JobSpec that say where or under which name it runs, not what it computes: not part of its id.
NOT_IN_ID = ("name", "group", "after", "resources")
# Fields added after stores held jobs: part of the id only where they differ from these defaults, so the ids of
# the jobs written before them (and a rerun's skipping of those) stay as they were.
NEW_FIELD_DEFAULTS = {"policy_lag": 0}


@dataclass(frozen=True)
class JobSpec:
    """A resolved job: frozen specs that pickle to Ray and hash (``to_dict``) to the id that makes reruns skip it."""

    name: str
    kind: str  # a key of kinds.JOB_KINDS that resolved jobs have: train, evaluate, adapt or demos
    agent: AgentSpec
    scenario: ScenarioSpec  # as resolved by job_scenario
    seed: int
    workers: int
    envs_per_worker: int
    total_steps: int = 0
    rollout_steps: int = 0
    episodes: int = 0
    deterministic: bool = True
    policy_from: str | None = None
    depends_on: str | None = None  # job id of policy_from
    stage: str = "evaluate"  # the records' stage column
    variant: str = ""  # ablation variant
    condition: str = ""  # environment condition label; "" records each episode's weather kind
    train_seed: int = -1  # seed of the policy_from job
    validation: ValidationSpec | None = None  # train: early stopping on held-out towns
    adapt: dict[str, Any] = field(default_factory=dict)  # adapt: the resolved AdaptConfig
    demos_from: str | None = None  # train from demos: the demos job (its id is ``depends_on``)
    demos_dir: str | None = None  # train from demos: or a dataset folder (absolute)
    # train: 0 (default) the workers wait while the learner updates; 1 they collect the next rollout with the
    # weights before the update meanwhile (one policy version behind, as RLlib's APPO and IMPALA; PPO's ratio is
    # taken against the behaviour policy's stored log-probabilities)
    policy_lag: int = 0
    group: str = ""  # the suite file's job this one was expanded from (not part of the id)
    after: tuple[str, ...] = ()  # names of jobs that must finish first (not part of the id)
    resources: dict[str, Any] = field(default_factory=dict)  # resources.JobResources, resolved (not part of the id)

    @functools.cached_property
    def job_id(self) -> str:
        return stable_id(self.identity())

    def identity(self) -> dict[str, Any]:
        """What the job computes: the fields its id digests (simulation cores that compute the same episodes under
        one name: SAME_CORE_IN_ID)."""
        return {
            k: _one_core_name(v)
            for k, v in to_dict(self).items()
            if k not in NOT_IN_ID and not (k in NEW_FIELD_DEFAULTS and v == NEW_FIELD_DEFAULTS[k])
        }

    @property
    def iterations(self) -> int:
        return math.ceil(self.total_steps / (self.rollout_steps * self.workers * self.envs_per_worker))

    @property
    def needs(self) -> tuple[str, ...]:
        """Names of the jobs that must finish before this one."""
        upstream = tuple(n for n in (self.policy_from, self.demos_from) if n)
        return upstream + self.after


def _one_core_name(value: Any) -> Any:
    """``value`` with every scenario's ``simulation_core`` named as SAME_CORE_IN_ID names it."""
    if isinstance(value, dict):
        return {k: SAME_CORE_IN_ID.get(v, v) if k == "simulation_core" else _one_core_name(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_one_core_name(v) for v in value]
    return value


@dataclass(frozen=True)
class Missing:
    """A job left out because an agent it needs is not registered (an optional agent of the suite)."""

    job: str
    stage: str
    agent: str
    reason: str


def job_scenario(scenario: ScenarioSpec, where: str) -> ScenarioSpec:
    """The scenario a job carries and logs, its params what every one of its episodes runs with.

    A fixed scenario is fully resolved. A randomized one keeps the suite's explicit overrides (they
    apply to every drawn town) and its resolved ``randomize`` block; what varies per episode, from the
    drawn town's registered defaults to the drawn traffic and weather, is in each episode's record.
    """
    config = scenario.resolve(where)
    if not config.randomize.enabled:
        return ScenarioSpec(scenario.name, to_dict(config))
    return ScenarioSpec(scenario.name, deep_merge(scenario.params, {"randomize": to_dict(config.randomize)}))


CURRICULUM_SHARE = 0.5  # of a training job's budget by which its curriculum reaches the last level


def scheduled_curriculum(scenario: ScenarioSpec, steps_per_env: int, where: str) -> ScenarioSpec:
    """A randomized training job's scenario with the curriculum's schedule filled in where the suite left it:
    the last level (the whole training distribution) at CURRICULUM_SHARE of each env's budget."""
    r = scenario.resolve(where).randomize
    if not (r.enabled and r.curriculum) or r.final_level_steps:
        return scenario
    schedule = {"randomize": {"final_level_steps": max(1, int(CURRICULUM_SHARE * steps_per_env))}}
    return ScenarioSpec(scenario.name, deep_merge(scenario.params, schedule))


# Suite params that describe the suite's own town: a job on another town (transfer, validation) drops them.
TOWN_KEYS = ("town", "randomize")


@dataclass
class Context:
    """What a stage resolves its jobs against: the suite's settings and the jobs resolved before it."""

    suite_name: str
    seed: int
    workers: int
    envs_per_worker: int
    scenario: NamedParams
    optional_agents: tuple[str, ...]
    jobs: dict[str, JobSpec] = field(default_factory=dict)
    groups: dict[str, list[str]] = field(default_factory=dict)  # suite-file job name -> its resolved names
    missing: list[Missing] = field(default_factory=list)
    missing_policies: set[str] = field(default_factory=set)  # train jobs left out: their evaluations are too

    def suite_scenario(self, *overrides: dict[str, Any]) -> ScenarioSpec:
        """The suite's scenario with a job's overrides. A job that turns randomization on itself leaves out
        the suite's params that its sampler draws anyway (DRAWN_PARAMS: traffic density, weather, ...)."""
        params = self.scenario.params
        turns_on = any(isinstance(o.get("randomize"), dict) and o["randomize"].get("enabled") for o in overrides)
        if turns_on and not params.get("randomize"):  # a wrong randomize block is the scenario's own error
            params = {k: v for k, v in params.items() if k not in DRAWN_PARAMS}
        for o in overrides:
            params = deep_merge(params, o)
        return ScenarioSpec(self.scenario.name, params)

    def town_scenario(self, town: str, *overrides: dict[str, Any]) -> ScenarioSpec:
        """``town`` (a registered scenario) under the suite's protocol: its params but those of TOWN_KEYS."""
        params = {k: v for k, v in self.scenario.params.items() if k not in TOWN_KEYS}
        for o in overrides:
            params = deep_merge(params, o)
        return ScenarioSpec(town, params)

    def agent(self, named: NamedParams, job: str, stage: str, where: str) -> AgentSpec | None:
        """The agent, validated; None (recorded as missing) for an optional agent not registered."""
        if named.name not in AGENTS and named.name in self.optional_agents:
            reason = f"agent '{named.name}' is not registered: its jobs are left out"
            self.missing.append(Missing(job, stage, named.name, reason))
            return None
        agent = AgentSpec(named.name, dict(named.params))
        validate_agent_spec(agent, f"{where}.agent")
        return agent

    def policy(self, name: str, job: str, stage: str, where: str, key: str = "policy_from") -> JobSpec | None:
        """The resolved job called ``name`` that produces a policy; None (recorded) when it was left out."""
        if name in self.missing_policies:
            reason = f"train job '{name}' was left out: the evaluations of its policy are too"
            self.missing.append(Missing(job, stage, "", reason))
            return None
        upstream = self.jobs.get(name)
        trained = [n for n, j in self.jobs.items() if j.kind in POLICY_KINDS]
        require(
            upstream is not None and upstream.kind in POLICY_KINDS,
            where,
            f"{key} '{name}' must name an earlier train job; train jobs so far: {', '.join(trained) or '(none)'}",
        )
        return upstream

    def after(self, names: tuple[str, ...], where: str) -> tuple[str, ...]:
        """``after`` names (suite-file jobs or resolved ones) as resolved job names."""
        out: list[str] = []
        for name in names:
            require(
                name in self.groups or name in self.jobs,
                where,
                f"after '{name}' must name an earlier job; jobs so far: {', '.join(self.groups) or '(none)'}",
            )
            out.extend(self.groups.get(name, [name]))
        return tuple(out)


def check_scenario_name(name: str) -> None:
    if name not in SCENARIOS:
        raise UnknownNameError("scenario", name, SCENARIOS.names())
