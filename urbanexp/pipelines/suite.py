"""Suites: YAML files (shipped ones by name, or a path) validated strictly into a SuiteSpec and JobSpecs."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import yaml

from urbanexp.agents import AGENTS, AgentSpec, validate_agent_spec
from urbanexp.agents.adaptation import AdaptConfig, fine_tunable
from urbanexp.envs import SCENARIOS, ScenarioSpec
from urbanexp.platform.config import deep_merge, from_dict, require, stable_id, to_dict
from urbanexp.platform.errors import ConfigError, UnknownNameError

SUITES_PACKAGE = "urbanexp.pipelines.suites"

# Bounds no honest suite exceeds (town-ppo trains 61,440 steps per seed; 1e9 steps at 100 steps/s is 4 months):
# a value past them is a typo (an extra zero, 10**12), stopped here and not after hours on a worker.
MAX_TOTAL_STEPS = 10**9  # env steps of one train job
MAX_ROLLOUT_STEPS = 100_000  # steps per env slot between updates
MAX_EPISODES = 10**6  # episodes of one evaluate job
MAX_WORKERS = 256  # Ray rollout actors per job
MAX_ENVS_PER_WORKER = 64


@dataclass(frozen=True)
class NamedParams:
    name: str
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class JobConfig:
    """One job as written in a suite file."""

    name: str
    kind: Literal["train", "evaluate", "adapt"]
    agent: NamedParams | None = None
    policy_from: str | None = None  # evaluate, adapt: the train job whose final checkpoint is evaluated/adapted
    scenario: dict[str, Any] = field(default_factory=dict)  # overrides of the suite scenario's params
    total_steps: int = 0  # train: env steps over all workers
    rollout_steps: int = 128  # train: steps per env slot between updates
    episodes: int = 0  # evaluate: seeded episodes; adapt: seeded episodes before and after fine-tuning
    deterministic: bool = True  # evaluate: act on the policy mean
    seed: int | None = None  # train: this job's own seed (training seeds within one suite); default the suite's
    adapt: dict[str, Any] = field(default_factory=dict)  # adapt: AdaptConfig overrides (agents/adaptation.py)


@dataclass(frozen=True)
class SuiteConfig:
    name: str
    description: str = ""
    seed: int = 0
    workers: int = 2  # Ray rollout actors per job
    envs_per_worker: int = 1
    scenario: NamedParams = field(default_factory=lambda: NamedParams("town-grid"))
    jobs: tuple[JobConfig, ...] = ()


@dataclass(frozen=True)
class JobSpec:
    """A resolved job: plain data that pickles to Ray and hashes to the id that makes reruns skip it."""

    name: str
    kind: str
    agent: dict[str, Any]
    scenario: dict[str, Any]
    seed: int
    workers: int
    envs_per_worker: int
    total_steps: int = 0
    rollout_steps: int = 0
    episodes: int = 0
    deterministic: bool = True
    policy_from: str | None = None
    depends_on: str | None = None  # job id of policy_from
    adapt: dict[str, Any] = field(default_factory=dict)  # adapt: the resolved AdaptConfig

    @property
    def job_id(self) -> str:
        # An empty ``adapt`` is left out, so the ids of train and evaluate jobs are what they were before it.
        fields = {k: v for k, v in to_dict(self).items() if k != "name" and not (k == "adapt" and not v)}
        return stable_id(fields)

    @property
    def agent_spec(self) -> AgentSpec:
        return AgentSpec(self.agent["name"], self.agent["params"])

    @property
    def iterations(self) -> int:
        return math.ceil(self.total_steps / (self.rollout_steps * self.workers * self.envs_per_worker))


@dataclass(frozen=True)
class SuiteSpec:
    name: str
    description: str
    seed: int
    jobs: tuple[JobSpec, ...]
    source: str

    @property
    def suite_id(self) -> str:
        return stable_id({"name": self.name, "seed": self.seed, "jobs": [to_dict(j) for j in self.jobs]})

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "seed": self.seed,
            "jobs": {j.name: to_dict(j) for j in self.jobs},
        }


class SuiteLoader(yaml.SafeLoader):
    """YAML's safe loader that also reads ``3e-4`` and ``1e9`` as numbers (YAML 1.2), not strings: PyYAML follows
    YAML 1.1, where a float needs a dot and a signed exponent, and ``learning_rate: 3e-4`` would be refused."""


SuiteLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def shipped_suites() -> list[str]:
    return sorted(p.name[:-5] for p in resources.files(SUITES_PACKAGE).iterdir() if p.name.endswith(".yaml"))


def load_suite(name_or_path: str) -> SuiteSpec:
    """A shipped suite by name or a YAML file by path, validated completely before anything runs."""
    path = Path(name_or_path)
    if name_or_path in shipped_suites():
        text = resources.files(SUITES_PACKAGE).joinpath(f"{name_or_path}.yaml").read_text()
        source = f"shipped suite '{name_or_path}'"
    elif path.suffix in (".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise ConfigError(
                f"suite file '{name_or_path}' does not exist; give a shipped suite "
                f"({', '.join(shipped_suites())}) or the path of a YAML file"
            )
        text, source = _read_text(path), str(path)
    else:
        raise UnknownNameError("suite", name_or_path, shipped_suites(), "Or give the path of a suite YAML file.")
    try:
        data = yaml.load(text, Loader=SuiteLoader)  # a SafeLoader: plain data only
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(f"{source} is not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    if data is None:
        raise ConfigError(
            f"{source} is empty; a suite needs at least a name and jobs (see the shipped ones: urbanexp suites)"
        )
    return resolve_suite(from_dict(SuiteConfig, data, "suite"), source)


def _read_text(path: Path) -> str:
    """The suite file's text; a file that is not UTF-8 text (a binary pasted by mistake) or unreadable is one line."""
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"suite file '{path}' is not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start}); "
            "give a YAML suite file"
        ) from None
    except OSError as exc:
        raise ConfigError(f"cannot read suite file '{path}': {exc.strerror}") from None


def scenario_params(scenario: ScenarioSpec, where: str) -> dict[str, Any]:
    """The params a job carries and logs: what every one of its episodes runs with.

    A fixed scenario is fully resolved. A randomized one keeps the suite's explicit overrides (they
    apply to every drawn town) and its resolved ``randomize`` block; what varies per episode, from the
    drawn town's registered defaults to the drawn traffic and weather, is in each episode's record.
    """
    config = scenario.resolve(where)
    if not config.randomize.enabled:
        return to_dict(config)
    return deep_merge(scenario.params, {"randomize": to_dict(config.randomize)})


CURRICULUM_SHARE = 0.5  # of a training job's budget by which its curriculum reaches the last level


def _scheduled_curriculum(scenario: ScenarioSpec, steps_per_env: int, where: str) -> ScenarioSpec:
    """A randomized training job's scenario with the curriculum's schedule filled in where the suite left it:
    the last level (the whole training distribution) at CURRICULUM_SHARE of each env's budget."""
    r = scenario.resolve(where).randomize
    if not (r.enabled and r.curriculum) or r.final_level_steps:
        return scenario
    schedule = {"randomize": {"final_level_steps": max(1, int(CURRICULUM_SHARE * steps_per_env))}}
    return ScenarioSpec(scenario.name, deep_merge(scenario.params, schedule))


def _within(value: int, high: int, where: str, name: str) -> None:
    require(1 <= value <= high, where, f"{name} must be an integer 1-{high:,}, got {value:,}")


def resolve_suite(config: SuiteConfig, source: str = "") -> SuiteSpec:
    _within(config.workers, MAX_WORKERS, "suite", "workers")
    _within(config.envs_per_worker, MAX_ENVS_PER_WORKER, "suite", "envs_per_worker")
    require(config.seed >= 0, "suite", f"seed must be a non-negative integer, got {config.seed}")
    require(len(config.jobs) > 0, "suite.jobs", "a suite needs at least one job")
    if config.scenario.name not in SCENARIOS:
        raise UnknownNameError("scenario", config.scenario.name, SCENARIOS.names())
    names = [j.name for j in config.jobs]
    dupes = sorted({n for n in names if names.count(n) > 1})
    require(not dupes, "suite.jobs", f"job names must be unique, repeated: {', '.join(dupes)}")
    jobs: dict[str, JobSpec] = {}
    for i, job in enumerate(config.jobs):
        where = f"suite.jobs[{i}] ({job.name})"
        scenario = ScenarioSpec(config.scenario.name, deep_merge(config.scenario.params, job.scenario))
        if job.kind == "train":
            steps_per_env = job.total_steps // (config.workers * config.envs_per_worker)
            scenario = _scheduled_curriculum(scenario, steps_per_env, f"{where}.scenario")
        resolved_scenario = scenario_params(scenario, f"{where}.scenario")
        if job.kind == "train":
            _within(job.total_steps, MAX_TOTAL_STEPS, where, "total_steps")
            _within(job.rollout_steps, MAX_ROLLOUT_STEPS, where, "rollout_steps")
            require(job.agent is not None, where, "a train job needs an agent")
            require(job.seed is None or job.seed >= 0, where, f"seed must be a non-negative integer, got {job.seed}")
            require(
                AGENTS.get(job.agent.name).trainable,
                where,
                f"agent '{job.agent.name}' does not learn; "
                f"trainable agents: {', '.join(n for n in AGENTS.names() if AGENTS.get(n).trainable)}",
            )
        else:
            _within(job.episodes, MAX_EPISODES, where, "episodes")
            require(job.seed is None, where, "seed is for train jobs: every evaluation runs the suite's episode seeds")
            require(
                (job.agent is None) != (job.policy_from is None),
                where,
                f"an {job.kind} job needs exactly one of 'agent' or 'policy_from'",
            )
        require(job.kind == "adapt" or not job.adapt, where, "'adapt' settings are for jobs of kind adapt")
        adapt_config: dict[str, Any] = {}
        if job.kind == "adapt":
            require(job.policy_from is not None, where, "an adapt job takes its policy from a train job: policy_from")
            adapt_config = to_dict(from_dict(AdaptConfig, job.adapt, f"{where}.adapt"))
        agent = job.agent
        depends_on = None
        if job.policy_from is not None:
            upstream = jobs.get(job.policy_from)
            require(
                upstream is not None and upstream.kind == "train",
                where,
                f"policy_from '{job.policy_from}' must name an earlier train job; "
                f"train jobs so far: {', '.join(n for n, j in jobs.items() if j.kind == 'train') or '(none)'}",
            )
            agent = NamedParams(upstream.agent["name"], upstream.agent["params"])
            depends_on = upstream.job_id
            require(
                job.kind != "adapt" or fine_tunable(AGENTS.get(agent.name)),
                where,
                f"policy_from '{job.policy_from}' trains '{agent.name}', which cannot be fine-tuned with the PPO loss; "
                "adapt a ppo-gnn or sota-drl policy (or another agent built on ppo-gnn's learner)",
            )
        validate_agent_spec(AgentSpec(agent.name, agent.params), f"{where}.agent")
        jobs[job.name] = JobSpec(
            name=job.name,
            kind=job.kind,
            agent={"name": agent.name, "params": dict(agent.params)},
            scenario={"name": scenario.name, "params": resolved_scenario},
            seed=config.seed if job.seed is None else job.seed,
            workers=config.workers,
            envs_per_worker=config.envs_per_worker,
            total_steps=job.total_steps if job.kind == "train" else 0,
            rollout_steps=job.rollout_steps if job.kind == "train" else 0,
            episodes=job.episodes if job.kind in ("evaluate", "adapt") else 0,
            deterministic=job.deterministic,
            policy_from=job.policy_from,
            depends_on=depends_on,
            adapt=adapt_config,
        )
    return SuiteSpec(config.name, config.description, config.seed, tuple(jobs.values()), source)
