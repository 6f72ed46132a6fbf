"""Running a suite: one parent MLflow run, a nested run per job, finished jobs skipped on a rerun.

Every job starts as soon as the jobs it needs have finished and the Ray cluster has room for it
(pipelines/scheduler.py): train, adapt and demos jobs each in a placement group of their own, their learner
in an actor there; evaluations as one-CPU episode tasks. A suite asking for resources the cluster does not
have is refused before any job runs.
"""

from __future__ import annotations

import contextlib
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

from urbanexp.envs.config import HELD_OUT_TOWNS, TRAINING_TOWNS
from urbanexp.pipelines.fingerprint import installation_fingerprint
from urbanexp.pipelines.placement import check_fits, cluster_resources
from urbanexp.pipelines.progress import Progress, SilentProgress
from urbanexp.pipelines.scheduler import Scheduler, output_artifact
from urbanexp.pipelines.train import PROGRESS
from urbanexp.platform.config import to_dict
from urbanexp.platform.errors import StoreError
from urbanexp.platform.execution import available_cpus, ray_session, stopped_on_purpose
from urbanexp.platform.locks import suite_lock
from urbanexp.platform.remote_store import GuardedClient
from urbanexp.platform.tracking import TAG_JOB, TAG_JOB_ID, TAG_KIND, TAG_SUITE, TAG_SUITE_ID, Tracker
from urbanexp.suites.jobs import JobSpec
from urbanexp.suites.kinds import runs_alone
from urbanexp.suites.resources import total
from urbanexp.suites.suite import SuiteSpec

# The town split that makes "transfer to unseen layouts" well defined, in every run's params.
SPLIT = {"train": list(TRAINING_TOWNS), "held_out": list(HELD_OUT_TOWNS)}
SUITE_ARTIFACT = "suite.json"  # on the suite run: every resolved job
MISSING_ARTIFACT = "missing_jobs.json"  # on the suite run: the jobs left out, with why (an unregistered agent)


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
    max_concurrent: int = 0,
) -> SuiteResult:
    """Run every job of ``suite``; a rerun of the same suite resumes its last parent run. ``max_concurrent``
    caps the jobs that learn at once (0: as many as the cluster holds; 1: one at a time).

    The driver holds the suite's lock throughout (sqlite stores, ``platform/locks.py``), so what a rerun
    finds RUNNING was left by a driver that was killed: it is marked KILLED, and resumed or run again.
    """
    progress = progress or SilentProgress()
    tracker = Tracker(tracking_uri)
    if isinstance(tracker.client, GuardedClient):  # a tracking server: say so when it stops answering
        tracker.client.notify = progress.message
    with suite_lock(tracker.uri, suite.suite_id, suite.name):
        return _run_suite(suite, tracker, address, progress, fresh, max_concurrent)


def _run_suite(
    suite: SuiteSpec, tracker: Tracker, address: str | None, progress: Progress, fresh: bool, max_concurrent: int
) -> SuiteResult:
    parent = None if fresh else tracker.find_suite_run(suite.suite_id)
    if parent is None:
        parent = tracker.start_run(
            f"suite:{suite.name}", {TAG_SUITE: suite.name, TAG_SUITE_ID: suite.suite_id, TAG_KIND: "suite"}
        )
        tracker.log_dict(parent, suite.to_dict(), SUITE_ARTIFACT)
        tracker.log_dict(parent, [to_dict(m) for m in suite.missing], MISSING_ARTIFACT)
    else:
        tracker.client.update_run(parent, status="RUNNING")
        progress.message(f"resuming suite run {parent}: finished jobs are skipped (--fresh starts anew)")
        stale = tracker.mark_stale_runs_killed(parent)
        if stale:
            progress.message(
                f"marked {len(stale)} run(s) left RUNNING by a killed driver as KILLED: {', '.join(stale)}"
            )
    if not tracker.client.get_run(parent).data.params:  # new, or its driver was killed before it logged them
        # The suite's own settings as params; every resolved job (a paper suite has over a thousand) in suite.json.
        summary = {k: v for k, v in suite.to_dict().items() if k != "jobs"}
        tracker.log_params(parent, {**summary, "job_count": len(suite.jobs), "split": SPLIT})
    for m in suite.missing:
        progress.message(f"missing: {m.job} ({m.stage}): {m.reason}")
    finished = tracker.finished_job_runs(parent)
    interrupted = tracker.interrupted_job_runs(parent, f"checkpoint/{PROGRESS}")
    context = {"suite": suite.name, "suite_run_id": parent}
    outputs: dict[str, Path] = {}  # job id -> the driver's copy of a policy job's checkpoint or dataset
    cpus = max((total(j).get("CPU", 1.0) for j in suite.jobs if runs_alone(j)), default=1.0)

    def start_run(job: JobSpec) -> str:
        tags = {TAG_SUITE: suite.name, TAG_JOB: job.name, TAG_JOB_ID: job.job_id, TAG_KIND: job.kind}
        tags.update(installation_fingerprint())  # what the report compares across runs (platform/fingerprint.py)
        run_id = tracker.start_run(job.name, tags, parent_run_id=parent)
        tracker.log_params(run_id, {**to_dict(job), "split": SPLIT})
        return run_id

    try:
        with (
            tempfile.TemporaryDirectory(prefix="urbanexp-") as tmp,
            ray_session(address, num_cpus=max(available_cpus(), math.ceil(cpus))),
        ):
            check_fits(suite.jobs, *cluster_resources())  # before any job runs: no job may wait forever
            todo = [j for j in suite.jobs if j.job_id not in finished]
            for job in suite.jobs:
                if job.job_id in finished and runs_alone(job):  # what the jobs still to run need of it
                    folder = Path(tmp) / job.job_id
                    folder.mkdir(parents=True, exist_ok=True)
                    outputs[job.job_id] = tracker.download(finished[job.job_id], output_artifact(job), folder)
            _skipped(suite.jobs, todo, progress)
            done = {j.name for j in suite.jobs if j.job_id in finished}
            scheduler = Scheduler(
                todo, done, tracker, start_run, progress, Path(tmp), outputs, context, interrupted, max_concurrent
            )
            scheduler.run()
    except BaseException as exc:
        with contextlib.suppress(StoreError):  # a store that is down: what stopped the suite is the error to say
            tracker.end_run(parent, _stopped_status(exc))
        raise
    tracker.end_run(parent)
    return SuiteResult(parent, tracker.uri)


def _skipped(jobs: tuple[JobSpec, ...], todo: list[JobSpec], progress: Progress) -> None:
    """One line per suite-file job whose resolved jobs all finished in an earlier run."""
    left = {j.group for j in todo}
    groups: dict[str, int] = {}
    for job in jobs:
        if job.group not in left:
            key = job.name if runs_alone(job) else job.group  # a job that runs alone has a wave (and a bar) of its own
            groups[key] = groups.get(key, 0) + 1
    for group, count in groups.items():
        what = (
            "finished in an earlier run: skipped" if count == 1 else f"{count} jobs finished in an earlier run: skipped"
        )
        progress.job_finished(group, what)


def _stopped_status(exc: BaseException) -> str:
    """The MLflow RunStatus of a run cut short: KILLED when stopped on purpose (Ctrl-C, SIGTERM), else FAILED.
    Either way a rerun resumes it."""
    return "KILLED" if stopped_on_purpose(exc) else "FAILED"
