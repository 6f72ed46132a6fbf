"""Suites: YAML files (shipped ones by name, or a path) validated strictly into a SuiteSpec and JobSpecs."""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from urbanexp.pipelines.jobs import (  # noqa: F401  (JobSpec and scenario_params are imported from here)
    MAX_ENVS_PER_WORKER,
    MAX_WORKERS,
    Context,
    JobConfig,
    JobSpec,
    Missing,
    NamedParams,
    check_scenario_name,
    scenario_params,
    within,
)
from urbanexp.pipelines.stages import STAGES, check_fields
from urbanexp.platform.config import from_dict, require, stable_id, to_dict
from urbanexp.platform.errors import ConfigError, UnknownNameError

SUITES_PACKAGE = "urbanexp.pipelines.suites"


@dataclass(frozen=True)
class SuiteConfig:
    name: str
    description: str = ""
    seed: int = 0
    workers: int = 2  # Ray rollout actors per train job (evaluations spread over every Ray CPU)
    envs_per_worker: int = 1  # envs per actor, and episodes per evaluation task
    scenario: NamedParams = field(default_factory=lambda: NamedParams("town-grid"))
    optional_agents: tuple[str, ...] = ()  # agents whose jobs are left out (and recorded) while not registered
    jobs: tuple[JobConfig, ...] = ()


@dataclass(frozen=True)
class SuiteSpec:
    name: str
    description: str
    seed: int
    jobs: tuple[JobSpec, ...]
    source: str
    missing: tuple[Missing, ...] = ()  # jobs left out: an optional agent they need is not registered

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


def resolve_suite(config: SuiteConfig, source: str = "") -> SuiteSpec:
    """Every job of the suite file through its stage (stages.STAGES) into JobSpecs, in file order."""
    within(config.workers, MAX_WORKERS, "suite", "workers")
    within(config.envs_per_worker, MAX_ENVS_PER_WORKER, "suite", "envs_per_worker")
    require(config.seed >= 0, "suite", f"seed must be a non-negative integer, got {config.seed}")
    require(len(config.jobs) > 0, "suite.jobs", "a suite needs at least one job")
    check_scenario_name(config.scenario.name)
    names = [j.name for j in config.jobs]
    dupes = sorted({n for n in names if names.count(n) > 1})
    require(not dupes, "suite.jobs", f"job names must be unique, repeated: {', '.join(dupes)}")
    bad = [n for n in names if "/" in n]
    require(not bad, "suite.jobs", f"job names may not contain '/' (it joins expanded names): {', '.join(bad)}")
    ctx = Context(
        config.name, config.seed, config.workers, config.envs_per_worker, config.scenario, config.optional_agents
    )
    ids: dict[str, str] = {}
    for i, job in enumerate(config.jobs):
        where = f"suite.jobs[{i}] ({job.name})"
        if job.kind not in STAGES:
            raise UnknownNameError("job kind", job.kind, STAGES, f"(in {where}.kind)")
        check_fields(job, where)
        after = ctx.after(job.after, f"{where}.after")
        specs = [replace(s, after=s.after + after) for s in STAGES[job.kind].expand(job, ctx, where)]
        for spec in specs:
            other = ids.get(spec.job_id)
            require(
                other is None,
                where,
                f"job '{spec.name}' is the same job as '{other}' (same agent, scenario, "
                "episodes and stage); remove one",
            )
            ids[spec.job_id] = spec.name
            ctx.jobs[spec.name] = spec
        ctx.groups[job.name] = [s.name for s in specs]
    return SuiteSpec(config.name, config.description, config.seed, tuple(ctx.jobs.values()), source, tuple(ctx.missing))
