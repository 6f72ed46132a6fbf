"""Running a suite: one parent MLflow run, a nested run per job, finished jobs skipped on a rerun."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

from urbanexp.envs.config import HELD_OUT_TOWNS, TRAINING_TOWNS
from urbanexp.pipelines.evaluate import evaluate
from urbanexp.pipelines.progress import Progress, SilentProgress
from urbanexp.pipelines.suite import JobSpec, SuiteSpec
from urbanexp.pipelines.train import CHECKPOINT, PROGRESS, checkpoint_is_whole, train
from urbanexp.platform.config import to_dict
from urbanexp.platform.execution import available_cpus, ray_session, stopped_on_purpose
from urbanexp.platform.locks import suite_lock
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
    """Run every job of ``suite`` in order; a rerun of the same suite resumes its last parent run.

    The driver holds the suite's lock throughout (sqlite stores, ``platform/locks.py``), so what a rerun
    finds RUNNING was left by a driver that was killed: it is marked KILLED, and resumed or run again.
    """
    progress = progress or SilentProgress()
    tracker = Tracker(tracking_uri)
    with suite_lock(tracker.uri, suite.suite_id, suite.name):
        return _run_suite(suite, tracker, address, progress, fresh)


def _run_suite(suite: SuiteSpec, tracker: Tracker, address: str | None, progress: Progress, fresh: bool) -> SuiteResult:
    parent = None if fresh else tracker.find_suite_run(suite.suite_id)
    if parent is None:
        parent = tracker.start_run(
            f"suite:{suite.name}", {TAG_SUITE: suite.name, TAG_SUITE_ID: suite.suite_id, TAG_KIND: "suite"}
        )
    else:
        tracker.client.update_run(parent, status="RUNNING")
        progress.message(f"resuming suite run {parent}: finished jobs are skipped (--fresh starts anew)")
        stale = tracker.mark_stale_runs_killed(parent)
        if stale:
            progress.message(
                f"marked {len(stale)} run(s) left RUNNING by a killed driver as KILLED: {', '.join(stale)}"
            )
    if not tracker.client.get_run(parent).data.params:  # new, or its driver was killed before it logged them
        tracker.log_params(parent, {**suite.to_dict(), "split": SPLIT})
    finished = tracker.finished_job_runs(parent)
    interrupted = tracker.interrupted_job_runs(parent, f"checkpoint/{PROGRESS}")
    context = {"suite": suite.name, "suite_run_id": parent}
    checkpoints: dict[str, Path] = {}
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
                        checkpoints[job.job_id] = tracker.download(
                            finished[job.job_id], f"checkpoint/{CHECKPOINT}", workdir
                        )
                    progress.job_finished(job.name, "finished in an earlier run: skipped")
                    continue
                _run_job(job, tracker, parent, progress, workdir, checkpoints, context, interrupted.get(job.job_id))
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
    checkpoints: dict[str, Path],
    context: dict,
    interrupted_run: str | None = None,
) -> None:
    resume = None
    if interrupted_run is not None and job.kind == "train":  # go on where the interrupted run stopped
        (workdir / "resume").mkdir(parents=True, exist_ok=True)
        resume = Path(tracker.download(interrupted_run, "checkpoint", workdir / "resume"))
        if not checkpoint_is_whole(resume):
            progress.message(
                f"{job.name}: the checkpoint of run {interrupted_run} was cut short while written: starts over"
            )
            resume = None
    if resume is not None:
        run_id = interrupted_run
        tracker.resume(run_id)  # steps it logged past the checkpoint are not logged again
    else:
        run_id = tracker.start_run(
            job.name,
            {TAG_SUITE: context["suite"], TAG_JOB: job.name, TAG_JOB_ID: job.job_id, TAG_KIND: job.kind},
            parent_run_id=parent,
        )
        tracker.log_params(run_id, {**to_dict(job), "split": SPLIT})
    try:
        if job.kind == "train":
            checkpoints[job.job_id] = train(job, tracker, run_id, progress, workdir, resume)
        else:
            evaluate(job, tracker, run_id, progress, workdir, checkpoints.get(job.depends_on), context)
    except BaseException as exc:
        tracker.end_run(run_id, _stopped_status(exc))  # writes what is buffered: a resume skips those steps
        raise
    tracker.end_run(run_id)


def _stopped_status(exc: BaseException) -> str:
    """The MLflow RunStatus of a run cut short: KILLED when stopped on purpose (Ctrl-C, SIGTERM), else FAILED.
    Either way a rerun resumes it."""
    return "KILLED" if stopped_on_purpose(exc) else "FAILED"
