"""Suites: YAML files (shipped ones by name, or a path) validated strictly into a SuiteSpec and JobSpecs."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import yaml

from urbanexp.agents import AGENTS, AgentSpec, validate_agent_spec
from urbanexp.envs import SCENARIOS, ScenarioSpec
from urbanexp.platform.config import deep_merge, from_dict, require, stable_id, to_dict
from urbanexp.platform.errors import ConfigError, UnknownNameError

SUITES_PACKAGE = "urbanexp.pipelines.suites"


@dataclass(frozen=True)
class NamedParams:
    name: str
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class JobConfig:
    """One job as written in a suite file."""

    name: str
    kind: Literal["train", "evaluate", "demos"]
    agent: NamedParams | None = None  # demos: the expert
    policy_from: str | None = None  # evaluate: the train job whose final checkpoint is evaluated
    demos_from: str | None = None  # train (an agent that learns from demos): the demos job whose episodes it copies
    demos_dir: str | None = None  # train: or a folder written by `urbanexp demos collect`
    scenario: dict[str, Any] = field(default_factory=dict)  # overrides of the suite scenario's params
    total_steps: int = 0  # train: env steps over all workers
    rollout_steps: int = 128  # train: steps per env slot between updates
    episodes: int = 0  # evaluate, demos: seeded episodes
    deterministic: bool = True  # evaluate, demos: act on the policy mean
    seed: int | None = None  # train, demos: this job's own seed; default the suite's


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
    depends_on: str | None = None  # job id of policy_from (evaluate) or demos_from (train)
    demos_from: str | None = None
    demos_dir: str | None = None

    @property
    def job_id(self) -> str:
        # Fields added after the first suites ran count only when set, so those suites' job ids still match.
        added = ("demos_from", "demos_dir")
        return stable_id({k: v for k, v in to_dict(self).items() if k != "name" and not (k in added and v is None)})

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
        text, source = path.read_text(), str(path)
    else:
        raise UnknownNameError("suite", name_or_path, shipped_suites(), "Or give the path of a suite YAML file.")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(f"{source} is not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    return resolve_suite(from_dict(SuiteConfig, data, "suite"), source)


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


def _check_train(job: JobConfig, where: str) -> None:
    require(job.agent is not None, where, "a train job needs an agent")
    require(job.seed is None or job.seed >= 0, where, f"seed must be a non-negative integer, got {job.seed}")
    cls = AGENTS.get(job.agent.name)
    require(
        cls.trainable,
        where,
        f"agent '{job.agent.name}' does not learn; "
        f"trainable agents: {', '.join(n for n in AGENTS.names() if AGENTS.get(n).trainable)}",
    )
    if cls.learns_from_demos:
        require(
            (job.demos_from is None) != (job.demos_dir is None),
            where,
            f"agent '{job.agent.name}' learns from demonstrations: give exactly one of 'demos_from' (a demos job) "
            "or 'demos_dir' (a folder of `urbanexp demos collect`)",
        )
        require(job.total_steps == 0, where, f"agent '{job.agent.name}' trains on demos: its budget is in its params")
    else:
        require(job.demos_from is None and job.demos_dir is None, where, f"agent '{job.agent.name}' learns online")
        require(job.total_steps > 0, where, f"total_steps must be a positive integer, got {job.total_steps}")
        require(job.rollout_steps > 0, where, f"rollout_steps must be a positive integer, got {job.rollout_steps}")


def _check_evaluate(job: JobConfig, where: str) -> None:
    require(job.episodes > 0, where, f"episodes must be a positive integer, got {job.episodes}")
    require(job.seed is None, where, "seed is for train jobs: every evaluation runs the suite's episode seeds")
    require(
        (job.agent is None) != (job.policy_from is None),
        where,
        "an evaluate job needs exactly one of 'agent' or 'policy_from'",
    )


def _check_demos(job: JobConfig, where: str) -> None:
    require(job.episodes > 0, where, f"episodes must be a positive integer, got {job.episodes}")
    require(job.agent is not None and job.policy_from is None, where, "a demos job needs an (expert) agent")
    require(job.seed is None or job.seed >= 0, where, f"seed must be a non-negative integer, got {job.seed}")


_CHECKS = {"train": _check_train, "evaluate": _check_evaluate, "demos": _check_demos}


def _upstream(jobs: dict[str, JobSpec], name: str, kind: str, field_name: str, where: str) -> JobSpec:
    upstream = jobs.get(name)
    require(
        upstream is not None and upstream.kind == kind,
        where,
        f"{field_name} '{name}' must name an earlier {kind} job; "
        f"{kind} jobs so far: {', '.join(n for n, j in jobs.items() if j.kind == kind) or '(none)'}",
    )
    return upstream


def resolve_suite(config: SuiteConfig, source: str = "") -> SuiteSpec:
    require(config.workers >= 1 and config.envs_per_worker >= 1, "suite", "workers and envs_per_worker must be >= 1")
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
        _CHECKS[job.kind](job, where)
        agent = job.agent
        depends_on = None
        if job.policy_from is not None:
            upstream = _upstream(jobs, job.policy_from, "train", "policy_from", where)
            agent = NamedParams(upstream.agent["name"], upstream.agent["params"])
            depends_on = upstream.job_id
        if job.kind == "train" and job.demos_from is not None:
            depends_on = _upstream(jobs, job.demos_from, "demos", "demos_from", where).job_id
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
            rollout_steps=job.rollout_steps if job.kind == "train" and job.total_steps else 0,
            episodes=job.episodes if job.kind in ("evaluate", "demos") else 0,
            deterministic=job.deterministic,
            policy_from=job.policy_from,
            depends_on=depends_on,
            demos_from=job.demos_from if job.kind == "train" else None,
            demos_dir=str(Path(job.demos_dir).resolve()) if job.kind == "train" and job.demos_dir else None,
        )
    return SuiteSpec(config.name, config.description, config.seed, tuple(jobs.values()), source)
