"""The kinds of job (``JOB_KINDS``: kind -> JobKind), each described in one place: the fields a suite-file job of
the kind takes, how it expands into resolved jobs (suites/stages.py), and how a resolved job of it runs.

A train, demos or adapt job runs alone: in a placement group and a job actor of its own, by its kind's runner, a
``"module:function"`` (as Gymnasium's registry names an env's ``entry_point``) that pipelines/job_actor.py
imports, so resolving a suite imports nothing that runs one. An evaluate job has no runner: its episodes run as
one-CPU tasks (pipelines/evaluate.py). Transfer and ablation jobs expand into evaluate (and train) jobs and are
never run as themselves. A new kind adds its JobKind here and its expand function in stages.py.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

from urbanexp.platform.errors import ConfigError
from urbanexp.suites.jobs import Context, JobConfig, JobSpec
from urbanexp.suites.stages import (
    expand_ablation,
    expand_adapt,
    expand_demos,
    expand_evaluate,
    expand_train,
    expand_transfer,
)


@dataclass(frozen=True)
class JobKind:
    """A kind of job: the JobConfig fields a suite-file job of it takes (besides COMMON_FIELDS), how that job
    expands into JobSpecs, and ``runner``, the ``"module:function"`` that runs a resolved job of it alone
    (pipelines/job_actor.py's ``Runner``), None where it runs as episode tasks or not at all."""

    fields: frozenset[str]
    expand: Callable[[JobConfig, Context, str], list[JobSpec]]
    runner: str | None = None

    @property
    def runs_alone(self) -> bool:
        """Whether a resolved job of this kind runs in a placement group and a job actor of its own."""
        return self.runner is not None


_EVAL_FIELDS = {"scenario", "episodes", "deterministic"}
JOB_KINDS: dict[str, JobKind] = {
    "train": JobKind(
        frozenset(
            {
                "agent",
                "scenario",
                "total_steps",
                "rollout_steps",
                "seed",
                "validation",
                "demos_from",
                "demos_dir",
                "policy_lag",
            }
        ),
        expand_train,
        "urbanexp.pipelines.train:run_train_job",
    ),
    "demos": JobKind(
        frozenset({"agent", "scenario", "episodes", "deterministic", "seed"}),
        expand_demos,
        "urbanexp.pipelines.demos:run_demos_job",
    ),
    "evaluate": JobKind(frozenset(_EVAL_FIELDS | {"agent", "agents", "policy_from", "grid"}), expand_evaluate),
    "transfer": JobKind(frozenset(_EVAL_FIELDS | {"agent", "agents", "policy_from", "towns"}), expand_transfer),
    "ablation": JobKind(frozenset(_EVAL_FIELDS | {"base", "variants", "seeds"}), expand_ablation),
    "adapt": JobKind(
        frozenset(_EVAL_FIELDS | {"policy_from", "adapt", "towns"}),
        expand_adapt,
        "urbanexp.pipelines.adapt:run_adapt_job",
    ),
}
COMMON_FIELDS = {"name", "kind", "after", "resources"}
FIELD_HINTS = {"seed": " (seed is for train jobs: every evaluation runs the suite's episode seeds)"}


def runs_alone(job: JobSpec) -> bool:
    """Whether ``job`` runs in a placement group of its own (train, adapt, demos), not as episode tasks."""
    return JOB_KINDS[job.kind].runs_alone


def check_fields(job: JobConfig, where: str) -> None:
    """Fields a kind does not take must be left out (a ``grid`` on a train job is a mistake, not ignored)."""
    allowed = JOB_KINDS[job.kind].fields | COMMON_FIELDS
    defaults = JobConfig(name="", kind="")
    for f in dataclasses.fields(JobConfig):
        if f.name not in allowed and getattr(job, f.name) != getattr(defaults, f.name):
            raise ConfigError(
                f"{where}: '{f.name}' is not a field of {job.kind} jobs{FIELD_HINTS.get(f.name, '')}; "
                f"they take {', '.join(sorted(allowed))}"
            )
