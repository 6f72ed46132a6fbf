"""Suites: YAML files (shipped ones by name, or a path) validated strictly into a SuiteSpec and JobSpecs."""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from urbanexp.platform.config import from_dict, require, stable_id, to_dict
from urbanexp.platform.errors import ConfigError, UnknownNameError
from urbanexp.suites.jobs import (
    MAX_ENVS_PER_WORKER,
    MAX_WORKERS,
    Context,
    JobConfig,
    JobSpec,
    Missing,
    NamedParams,
    check_scenario_name,
    within,
)
from urbanexp.suites.kinds import JOB_KINDS, check_fields
from urbanexp.suites.resources import JobResources

SUITES_PACKAGE = "urbanexp.suites.shipped"


@dataclass(frozen=True)
class SuiteConfig:
    name: str
    description: str = ""
    seed: int = 0
    workers: int = 2  # Ray rollout actors per train job (evaluations spread over every Ray CPU)
    envs_per_worker: int = 1  # envs per actor, and episodes per evaluation task
    scenario: NamedParams = field(default_factory=lambda: NamedParams("town-grid"))
    optional_agents: tuple[str, ...] = ()  # agents whose jobs are left out (and recorded) while not registered
    resources: dict[str, Any] = field(default_factory=dict)  # resources.JobResources of every job that learns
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
        return stable_id({"name": self.name, "seed": self.seed, "jobs": [j.identity() for j in self.jobs]})

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "seed": self.seed,
            "jobs": {j.name: to_dict(j) for j in self.jobs},
        }


MAX_SUITE_FILE_JOBS = 500  # jobs a suite file lists (the paper suite: 12); each is a stage with a progress line
MAX_JOBS = 20_000  # resolved jobs (grid cells, methods, towns) of one suite (the paper suite: 1,713)
MAX_YAML_VALUES = 100_000  # values a suite file may hold once its aliases are expanded (the paper suite: 474)


class SuiteLoader(yaml.SafeLoader):
    """YAML's safe loader that also reads ``3e-4`` and ``1e9`` as numbers (YAML 1.2), not strings: PyYAML follows
    YAML 1.1, where a float needs a dot and a signed exponent, and ``learning_rate: 3e-4`` would be refused.

    A document whose aliases expand to more than MAX_YAML_VALUES values is refused before it is built: nested
    anchors (a "billion laughs" file of 1 KB) are small as a graph and unbounded once walked or printed."""

    def construct_document(self, node):
        expanded_size(node)
        return super().construct_document(node)


def expanded_size(node, limit: int = MAX_YAML_VALUES) -> int:
    """The values a YAML node graph holds with every alias written out; raises past ``limit``. Linear in the
    graph (each shared node is sized once), a node inside itself counts as one."""
    sizes: dict[int, int] = {}

    def size(n) -> int:
        if id(n) in sizes:
            return sizes[id(n)]
        sizes[id(n)] = 1  # while being sized: a recursive alias counts once
        children = n.value if isinstance(n.value, list) else []
        total = 1 + sum(size(c) for item in children for c in (item if isinstance(item, tuple) else (item,)))
        if total > limit:
            raise yaml.constructor.ConstructorError(
                None,
                None,
                f"its aliases (*name of an &name anchor) expand to more than {limit:,} values; write the values out "
                "or nest fewer aliases",
                n.start_mark,
            )
        sizes[id(n)] = total
        return total

    return size(node)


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
            what = "does not exist" if not path.exists() else f"is {_file_kind(path)}, not a regular file"
            raise ConfigError(
                f"suite file '{name_or_path}' {what}; give a shipped suite "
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


def _file_kind(path: Path) -> str:
    """What a path that exists but is no regular file is (a symlink is followed): a folder, a device, ..."""
    import stat

    mode = path.stat().st_mode
    kinds = [(stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device")]
    kinds += [(stat.S_ISFIFO, "a named pipe"), (stat.S_ISSOCK, "a socket")]
    return next((name for test, name in kinds if test(mode)), "a special file")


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


def job_resources(suite: dict[str, Any], job: dict[str, Any], where: str) -> dict[str, Any]:
    """A job's resources: its own over the suite's over JobResources' defaults, checked, as plain data."""
    resources = from_dict(JobResources, {**suite, **job}, where)
    resources.validate(where)
    return to_dict(resources)


def resolve_suite(config: SuiteConfig, source: str = "") -> SuiteSpec:
    """Every job of the suite file expanded by its kind (kinds.JOB_KINDS) into JobSpecs, in file order."""
    within(config.workers, MAX_WORKERS, "suite", "workers")
    within(config.envs_per_worker, MAX_ENVS_PER_WORKER, "suite", "envs_per_worker")
    require(config.seed >= 0, "suite", f"seed must be a non-negative integer, got {config.seed}")
    require(len(config.jobs) > 0, "suite.jobs", "a suite needs at least one job")
    require(
        len(config.jobs) <= MAX_SUITE_FILE_JOBS,
        "suite.jobs",
        f"a suite file may list at most {MAX_SUITE_FILE_JOBS} jobs, this one lists {len(config.jobs):,}; "
        "a grid (evaluate's grid:) or a stage's list (agents:, towns:, variants:) expands one entry into many",
    )
    require(bool(config.name.strip()), "suite", "name must not be blank")
    check_scenario_name(config.scenario.name)
    names = [j.name for j in config.jobs]
    dupes = sorted({n for n in names if names.count(n) > 1})
    require(not dupes, "suite.jobs", f"job names must be unique, repeated: {', '.join(dupes)}")
    blank = [i for i, n in enumerate(names) if not n.strip()]
    require(not blank, "suite.jobs", f"job names must not be blank: jobs {', '.join(map(str, blank))} (0 is the first)")
    bad = [n for n in names if "/" in n]
    require(not bad, "suite.jobs", f"job names may not contain '/' (it joins expanded names): {', '.join(bad)}")
    ctx = Context(
        config.name, config.seed, config.workers, config.envs_per_worker, config.scenario, config.optional_agents
    )
    ids: dict[str, str] = {}
    for i, job in enumerate(config.jobs):
        where = f"suite.jobs[{i}] ({job.name})"
        if job.kind not in JOB_KINDS:
            raise UnknownNameError("job kind", job.kind, JOB_KINDS, f"(in {where}.kind)")
        check_fields(job, where)
        after = ctx.after(job.after, f"{where}.after")
        placed = job_resources(config.resources, job.resources, f"{where}.resources")
        specs = [
            replace(s, after=s.after + after, resources=placed) for s in JOB_KINDS[job.kind].expand(job, ctx, where)
        ]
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
        require(
            len(ctx.jobs) <= MAX_JOBS,
            where,
            f"the suite expands to more than {MAX_JOBS:,} jobs here ({len(ctx.jobs):,} so far); "
            "split it into several suites or use smaller grids",
        )
        ctx.groups[job.name] = [s.name for s in specs]
    return SuiteSpec(config.name, config.description, config.seed, tuple(ctx.jobs.values()), source, tuple(ctx.missing))
