"""Running a suite: one parent MLflow run, a nested run per job, finished jobs skipped on a rerun."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

from urbanexp.agents import AGENTS
from urbanexp.envs.config import HELD_OUT_TOWNS, TRAINING_TOWNS
from urbanexp.pipelines.demos import DEMOS_ARTIFACT, collect_demos
from urbanexp.pipelines.evaluate import evaluate
from urbanexp.pipelines.progress import Progress, SilentProgress
from urbanexp.pipelines.suite import JobSpec, SuiteSpec
from urbanexp.pipelines.train import CHECKPOINT, PROGRESS, train, train_from_demos
from urbanexp.platform.config import to_dict
from urbanexp.platform.execution import available_cpus, ray_session, stopped_on_purpose
from urbanexp.platform.tracking import TAG_JOB, TAG_JOB_ID, TAG_KIND, TAG_SUITE, TAG_SUITE_ID, Tracker

# The town split that makes "transfer to unseen layouts" well defined, in every run's params.
SPLIT = {"train": list(TRAINING_TOWNS), "held_out": list(HELD_OUT_TOWNS)}


@dataclass
class SuiteResult:
    run_id: str
    tracking_uri: str


def run_suite(
    suite: SuiteSpec,
    tracking_uri: str | None = None,
    address: str | None = None,
    progress: Progress | None = None,
    fresh: bool = False,
) -> SuiteResult:
    """Run every job of ``suite`` in order; a rerun of the same suite resumes its last parent run."""
    progress = progress or SilentProgress()
    tracker = Tracker(tracking_uri)
    parent = None if fresh else tracker.find_suite_run(suite.suite_id)
    if parent is None:
        parent = tracker.start_run(
            f"suite:{suite.name}", {TAG_SUITE: suite.name, TAG_SUITE_ID: suite.suite_id, TAG_KIND: "suite"}
        )
        tracker.log_params(parent, {**suite.to_dict(), "split": SPLIT})
    else:
        tracker.client.update_run(parent, status="RUNNING")
        progress.message(f"resuming suite run {parent}: finished jobs are skipped (--fresh starts anew)")
    finished = tracker.finished_job_runs(parent)
    interrupted = tracker.interrupted_job_runs(parent, f"checkpoint/{PROGRESS}")
    context = {"suite": suite.name, "suite_run_id": parent}
    outputs: dict[str, Path] = {}  # job id -> what it produced: a checkpoint, or a demos folder
    workers = max(j.workers for j in suite.jobs)
    try:
        with (
            tempfile.TemporaryDirectory(prefix="urbanexp-") as tmp,
            ray_session(address, num_cpus=max(available_cpus(), workers)),
        ):
            for job in suite.jobs:
                workdir = Path(tmp) / job.job_id
                workdir.mkdir(parents=True, exist_ok=True)
                if job.job_id in finished:
                    if job.kind == "train":
                        outputs[job.job_id] = tracker.download(
                            finished[job.job_id], f"checkpoint/{CHECKPOINT}", workdir
                        )
                    elif job.kind == "demos":  # what the jobs that learn from it read
                        outputs[job.job_id] = tracker.download(finished[job.job_id], DEMOS_ARTIFACT, workdir)
                    progress.job_finished(job.name, "finished in an earlier run: skipped")
                    continue
                _run_job(job, tracker, parent, progress, workdir, outputs, context, interrupted.get(job.job_id))
    except BaseException as exc:
        tracker.end_run(parent, _stopped_status(exc))
        raise
    tracker.end_run(parent)
    return SuiteResult(parent, tracker.uri)


def _run_job(
    job: JobSpec,
    tracker: Tracker,
    parent: str,
    progress: Progress,
    workdir: Path,
    outputs: dict[str, Path],
    context: dict,
    interrupted_run: str | None = None,
) -> None:
    resume = None
    if interrupted_run is not None and job.kind == "train":  # go on where the interrupted run stopped
        run_id = interrupted_run
        tracker.client.update_run(run_id, status="RUNNING")
        (workdir / "resume").mkdir(parents=True, exist_ok=True)
        resume = Path(tracker.download(run_id, "checkpoint", workdir / "resume"))
    else:
        run_id = tracker.start_run(
            job.name,
            {TAG_SUITE: context["suite"], TAG_JOB: job.name, TAG_JOB_ID: job.job_id, TAG_KIND: job.kind},
            parent_run_id=parent,
        )
        tracker.log_params(run_id, {**to_dict(job), "split": SPLIT})
    try:
        if job.kind == "demos":
            outputs[job.job_id] = _demos(job, tracker, run_id, progress, workdir)
        elif job.kind == "train" and AGENTS.get(job.agent["name"]).learns_from_demos:
            demos = Path(job.demos_dir) if job.demos_dir else outputs[job.depends_on]
            outputs[job.job_id] = train_from_demos(job, tracker, run_id, progress, workdir, demos)
        elif job.kind == "train":
            outputs[job.job_id] = train(job, tracker, run_id, progress, workdir, resume)
        else:
            evaluate(job, tracker, run_id, progress, workdir, outputs.get(job.depends_on), context)
    except BaseException as exc:
        if job.kind == "train" and stopped_on_purpose(exc):
            # Still buffered, so from after the last checkpoint (which flushes first): the resume logs them again.
            tracker.discard(run_id)
        tracker.end_run(run_id, _stopped_status(exc))
        raise
    tracker.end_run(run_id)


def _demos(job: JobSpec, tracker: Tracker, run_id: str, progress: Progress, workdir: Path) -> Path:
    """Collect the demos job's episodes into ``workdir``, log the dataset and its outcome shares to the run."""
    folder = workdir / DEMOS_ARTIFACT
    summary = collect_demos(job, folder, progress)
    metrics = {"demos/episodes": summary["episodes"], "demos/steps": summary["steps"]}
    metrics.update({f"demos/share_{k}": v for k, v in summary["terminations"].items()})
    metrics.update({f"demos/kept_{k}": v for k, v in summary["kept"].items()})
    tracker.log_metrics(run_id, metrics, step=0)
    tracker.log_artifact(run_id, folder, DEMOS_ARTIFACT)
    return folder


def _stopped_status(exc: BaseException) -> str:
    """The MLflow RunStatus of a run cut short: KILLED when stopped on purpose (Ctrl-C, SIGTERM), else FAILED.
    Either way a rerun resumes it."""
    return "KILLED" if stopped_on_purpose(exc) else "FAILED"
