"""Running a suite: one parent MLflow run, a nested run per job, finished jobs skipped on a rerun.

Jobs run in the order of the job graph (``plan.waves``): a train, adapt or demos job runs alone as soon
as what it needs has finished, on ``workers`` Ray actors; then every evaluation whose policy and
``after`` jobs are done runs at once, their episodes spread over every Ray CPU.
"""

from __future__ import annotations

import contextlib
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from urbanexp.agents import AGENTS
from urbanexp.envs.config import HELD_OUT_TOWNS, TRAINING_TOWNS
from urbanexp.pipelines.adapt import adapt
from urbanexp.pipelines.demos import DEMOS_ARTIFACT, collect_demos
from urbanexp.pipelines.evaluate import evaluate_jobs
from urbanexp.pipelines.fingerprint import installation_fingerprint
from urbanexp.pipelines.jobs import JobSpec
from urbanexp.pipelines.plan import waves
from urbanexp.pipelines.progress import Progress, SilentProgress
from urbanexp.pipelines.suite import SuiteSpec
from urbanexp.pipelines.train import CHECKPOINT, PROGRESS, checkpoint_is_whole, train, train_from_demos
from urbanexp.platform.config import to_dict
from urbanexp.platform.errors import StoreError
from urbanexp.platform.execution import available_cpus, ray_session, stopped_on_purpose
from urbanexp.platform.locks import suite_lock
from urbanexp.platform.remote_store import GuardedClient
from urbanexp.platform.tracking import TAG_JOB, TAG_JOB_ID, TAG_KIND, TAG_SUITE, TAG_SUITE_ID, Tracker

# The town split that makes "transfer to unseen layouts" well defined, in every run's params.
SPLIT = {"train": list(TRAINING_TOWNS), "held_out": list(HELD_OUT_TOWNS)}
SUITE_ARTIFACT = "suite.json"  # on the suite run: every resolved job
MISSING_ARTIFACT = "missing_jobs.json"  # on the suite run: the jobs left out, with why (an unregistered agent)


@dataclass
class SuiteResult:
    run_id: str
    tracking_uri: str


# Execution kinds that run one at a time in the driver and leave a policy checkpoint, -> their runner:
# runner(job, tracker, run_id, progress, workdir, resume, policy, context) -> the checkpoint's path. ``resume`` is
# the interrupted run's checkpoint folder (or None), ``policy`` the checkpoint of the job's policy_from (or None),
# ``context`` the records' suite columns.
Runner = Callable[[JobSpec, Tracker, str, Progress, Path, Path | None, Path | None, dict], Path]


def _train(job, tracker, run_id, progress, workdir, resume, upstream, context) -> Path:
    """A train job: online on the rollout workers, or (an agent that ``learns_from_demos``) on a demos dataset:
    the folder ``demos_dir`` or the output of its ``demos_from`` job (``upstream``). An online job that names
    demonstrations warm-starts from them first (``warm_starts_from_demos`` agents)."""
    demos = Path(job.demos_dir) if job.demos_dir else upstream
    if AGENTS.get(job.agent["name"]).learns_from_demos:
        return train_from_demos(job, tracker, run_id, progress, workdir, demos)
    return train(job, tracker, run_id, progress, workdir, resume, demos)


def _demos(job, tracker, run_id, progress, workdir, resume, upstream, context) -> Path:
    """Collect the demos job's episodes into ``workdir``, log the dataset and its outcome shares to the run."""
    folder = workdir / DEMOS_ARTIFACT
    summary = collect_demos(job, folder, progress)
    metrics = {"demos/episodes": summary["episodes"], "demos/steps": summary["steps"]}
    metrics.update({f"demos/share_{k}": v for k, v in summary["terminations"].items()})
    metrics.update({f"demos/kept_{k}": v for k, v in summary["kept"].items()})
    tracker.log_metrics(run_id, metrics, step=0)
    tracker.log_artifact(run_id, folder, DEMOS_ARTIFACT)
    return folder


RUNNERS: dict[str, Runner] = {
    "train": _train,
    "demos": _demos,
    "adapt": lambda job, tracker, run_id, progress, workdir, resume, policy, context: adapt(
        job, tracker, run_id, progress, workdir, policy, context
    )[1],
}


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
    if isinstance(tracker.client, GuardedClient):  # a tracking server: say so when it stops answering
        tracker.client.notify = progress.message
    with suite_lock(tracker.uri, suite.suite_id, suite.name):
        return _run_suite(suite, tracker, address, progress, fresh)


def _run_suite(suite: SuiteSpec, tracker: Tracker, address: str | None, progress: Progress, fresh: bool) -> SuiteResult:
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
    checkpoints: dict[str, Path] = {}
    workers = max((j.workers for j in suite.jobs), default=1)

    def start_run(job: JobSpec) -> str:
        tags = {TAG_SUITE: suite.name, TAG_JOB: job.name, TAG_JOB_ID: job.job_id, TAG_KIND: job.kind}
        tags.update(installation_fingerprint())  # what the report compares across runs (platform/fingerprint.py)
        run_id = tracker.start_run(job.name, tags, parent_run_id=parent)
        tracker.log_params(run_id, {**to_dict(job), "split": SPLIT})
        return run_id

    try:
        with (
            tempfile.TemporaryDirectory(prefix="urbanexp-") as tmp,
            ray_session(address, num_cpus=max(available_cpus(), workers)),
        ):
            for wave in waves(suite.jobs):
                todo = []
                for job in wave:
                    if job.job_id not in finished:
                        todo.append(job)
                    elif job.runs_alone:
                        folder = Path(tmp) / job.job_id
                        folder.mkdir(parents=True, exist_ok=True)
                        output = DEMOS_ARTIFACT if job.kind == "demos" else f"checkpoint/{CHECKPOINT}"
                        checkpoints[job.job_id] = tracker.download(finished[job.job_id], output, folder)
                _skipped(wave, todo, progress)
                if not todo:
                    continue
                if todo[0].runs_alone:  # such a wave holds one job
                    job = todo[0]
                    _run_policy_job(
                        job, tracker, start_run, progress, Path(tmp), checkpoints, context, interrupted.get(job.job_id)
                    )
                else:
                    evaluate_jobs(todo, tracker, start_run, progress, Path(tmp), checkpoints, context)
    except BaseException as exc:
        with contextlib.suppress(StoreError):  # a store that is down: what stopped the suite is the error to say
            tracker.end_run(parent, _stopped_status(exc))
        raise
    tracker.end_run(parent)
    return SuiteResult(parent, tracker.uri)


def _skipped(wave: list[JobSpec], todo: list[JobSpec], progress: Progress) -> None:
    """One line per suite-file job whose resolved jobs in this wave all finished in an earlier run."""
    left = {j.group for j in todo}
    groups: dict[str, int] = {}
    for job in wave:
        if job.group not in left:
            key = job.name if job.runs_alone else job.group  # a job that runs alone has a wave (and a bar) of its own
            groups[key] = groups.get(key, 0) + 1
    for group, count in groups.items():
        what = (
            "finished in an earlier run: skipped" if count == 1 else f"{count} jobs finished in an earlier run: skipped"
        )
        progress.job_finished(group, what)


def _run_policy_job(
    job: JobSpec,
    tracker: Tracker,
    start_run: Callable[[JobSpec], str],
    progress: Progress,
    tmp: Path,
    checkpoints: dict[str, Path],
    context: dict,
    interrupted_run: str | None = None,
) -> None:
    workdir = tmp / job.job_id
    workdir.mkdir(parents=True, exist_ok=True)
    resume = None
    if interrupted_run is not None and job.kind == "train":  # go on where the interrupted run stopped
        (workdir / "resume").mkdir(parents=True, exist_ok=True)
        # not checked against the tags: a driver killed between the two files leaves a torn pair, which is expected
        resume = Path(tracker.download(interrupted_run, "checkpoint", workdir / "resume", verify=False))
        if not checkpoint_is_whole(resume):
            progress.message(
                f"{job.name}: the checkpoint of run {interrupted_run} does not match the SHA-256 its progress.json "
                "names (cut short while written, or changed since): starts over in a new run"
            )
            resume = None
    if resume is not None:
        run_id = interrupted_run
        tracker.resume(run_id)  # steps it logged past the checkpoint are not logged again
    else:
        run_id = start_run(job)
    try:
        policy = checkpoints.get(job.depends_on) if job.depends_on else None
        checkpoints[job.job_id] = RUNNERS[job.kind](job, tracker, run_id, progress, workdir, resume, policy, context)
    except BaseException as exc:
        with contextlib.suppress(StoreError):
            tracker.end_run(run_id, _stopped_status(exc))  # writes what is buffered: a resume skips those steps
        raise
    tracker.end_run(run_id)


def _stopped_status(exc: BaseException) -> str:
    """The MLflow RunStatus of a run cut short: KILLED when stopped on purpose (Ctrl-C, SIGTERM), else FAILED.
    Either way a rerun resumes it."""
    return "KILLED" if stopped_on_purpose(exc) else "FAILED"
