"""The driver's loop: every job starts as soon as the jobs it needs have finished and the cluster has room.

A job that learns or collects (train, adapt, demos) asks Ray for its placement group (suites/resources.py)
and, once Ray has placed it whole, runs in a ``JobActor`` there; an evaluation submits its episode chunks as
one-CPU tasks (pipelines/evaluate.py). The driver waits on all of them at once with ``ray.wait``: placement
groups becoming ready, jobs ending, episode chunks coming in, and the events each running job relays
(pipelines/relay.py), which it writes to MLflow. The driver asks Ray only for what fits in the cluster's free
CPUs and GPUs, ready jobs in suite order (``_start_ready``), so what runs is what the plan models;
``max_concurrent`` caps the jobs that learn at once (1: one at a time, as before).

A job actor that dies (its process killed, out of memory, its node lost) is started again in its group from
the job's last checkpoint, counted in ``learner/restarts``; after MAX_LEARNER_DEATHS deaths without a new
checkpoint between them the job fails with one line and the jobs that need it are left out, while the others
go on. The suite then ends with a ``JobsFailedError`` naming them.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from urbanexp.pipelines.demos import DEMOS_ARTIFACT
from urbanexp.pipelines.evaluate import Evaluations
from urbanexp.pipelines.job_actor import JobActor
from urbanexp.pipelines.placement import learner_options
from urbanexp.pipelines.relay import EventSink, pack
from urbanexp.pipelines.train import CHECKPOINT, checkpoint_is_whole
from urbanexp.pipelines.worker_pool import death_cause
from urbanexp.platform.errors import UrbanexpError, WorkerFailedError
from urbanexp.platform.tracking import Tracker
from urbanexp.suites.jobs import JobSpec
from urbanexp.suites.kinds import runs_alone
from urbanexp.suites.resources import bundles, learner_threads, total

MAX_LEARNER_DEATHS = 3  # deaths of a job's actor without a new checkpoint in between before the job fails
LEARNER_RESTARTS_METRIC = "learner/restarts"
DRAIN_S = 0.25  # [s] between the driver's calls for a running job's events (a small actor call each)
FIT_SLACK = 1e-9  # fractional CPUs summed in floats


class JobsFailedError(UrbanexpError):
    """Jobs failed while the others went on; the suite's run ends FAILED and a rerun resumes it."""

    exit_code = 1


@dataclass
class PolicyJob:
    """A train, adapt or demos job from its placement request to its end."""

    job: JobSpec
    group: Any  # its Ray placement group
    ready: Any  # the group's ready() ref, until placed
    run_id: str = ""
    actor: Any = None
    result: Any = None  # the run() ref
    drain: Any = None  # the outstanding drain() ref, if any
    drained_at: float = 0.0
    sink: EventSink | None = None
    deaths: int = 0  # in a row, without a new checkpoint
    checkpoints_at_death: int = 0
    restarts: int = 0
    restart_step: int = -1  # the step the last restart was logged at
    interrupted_run: str | None = None
    files: dict = field(default_factory=dict)  # the inputs handed to run(): the upstream output


class Scheduler:
    """Runs ``todo`` (in suite order) of a suite whose other jobs finished earlier; ``outputs`` holds the driver's
    copy of each finished job's output (checkpoint or dataset) and gains those of the jobs run here."""

    def __init__(
        self,
        todo: list[JobSpec],
        done: set[str],
        tracker: Tracker,
        start_run,
        progress,
        workdir: Path,
        outputs: dict[str, Path],
        context: dict,
        interrupted: dict[str, str],
        max_concurrent: int = 0,
    ) -> None:
        self.waiting, self.done = list(todo), set(done)
        self.tracker, self.start_run, self.progress = tracker, start_run, progress
        self.workdir, self.outputs, self.context = workdir, outputs, context
        self.interrupted, self.max_concurrent = interrupted, max_concurrent
        self.evaluations = Evaluations(
            [j for j in todo if not runs_alone(j)], tracker, start_run, progress, workdir, outputs, context
        )
        self.running: dict[str, PolicyJob] = {}
        self.failed: dict[str, str] = {}  # job name -> why
        self.left_out: list[str] = []  # jobs that need a failed one

    def run(self) -> None:
        try:
            self._loop()
        except BaseException as exc:
            self._stop(exc)
            raise
        if self.failed:
            names = ", ".join(sorted(self.failed))
            first = next(iter(self.failed.values()))
            left = f"; {len(self.left_out)} job(s) that need them left out" if self.left_out else ""
            hint = "" if "run the suite again" in first else "; run the suite again to resume (finished jobs skipped)"
            raise JobsFailedError(f"{len(self.failed)} job(s) failed ({names}){left}: {first}{hint}")

    def _loop(self) -> None:
        import ray

        while self.waiting or self.running or self.evaluations.pending:
            self._start_ready()
            refs = self._refs()
            if not refs:  # nothing runs and nothing can start: every waiting job needs one that failed
                break
            ready, _ = ray.wait(refs, num_returns=1, timeout=DRAIN_S)
            for ref in ready:
                self._handle(ref)
            self._request_events()

    def _start_ready(self) -> None:
        """Start the ready jobs in suite order, each that fits in what the cluster has free (a later job may start
        before an earlier one that does not fit yet), as suites/schedule_model.py plans them: a policy job's whole
        group, an evaluation as many episode chunks at once as CPUs are free (it keeps that width, one chunk after
        another, until its chunks run out). Ray is only asked for what fits, so it never queues a group or a chunk
        and a CPU freed goes to the first job in suite order that it lets start."""
        free_cpus, free_gpus = self._free()
        ready = []
        for job in list(self.waiting):
            lost = [n for n in job.needs if n in self.failed or n in self.left_out]
            if lost:
                self.waiting.remove(job)
                self.left_out.append(job.name)
                self.progress.message(f"{job.name}: left out: it needs {lost[0]}, which failed")
            elif all(n in self.done for n in job.needs):
                ready.append(job)
        for job in ready:
            if not runs_alone(job):
                width = min(self.evaluations.chunks(job), math.floor(free_cpus + FIT_SLACK))
                if width >= 1:
                    self.waiting.remove(job)
                    self.evaluations.submit(job, width)
                    free_cpus -= width
            elif not self.max_concurrent or len(self.running) < self.max_concurrent:
                need = total(job)
                cpus, gpus = need.get("CPU", 0.0), need.get("GPU", 0.0)
                if cpus <= free_cpus + FIT_SLACK and gpus <= free_gpus + FIT_SLACK:
                    self.waiting.remove(job)
                    self._place(job)
                    free_cpus, free_gpus = free_cpus - cpus, free_gpus - gpus
        if ready and ready[0] in self.waiting and not self.running and not self.evaluations.pending:
            # Nothing of the suite's holds anything and still the first ready job does not fit (the cluster has
            # shrunk, or other work holds it): ask Ray for it as it is; it waits there for room (or for nodes an
            # autoscaler adds for it).
            self.waiting.remove(ready[0])
            if runs_alone(ready[0]):
                self._place(ready[0])
            else:
                self.evaluations.submit(ready[0], 1)

    def _free(self) -> tuple[float, float]:
        """The cluster's CPUs and GPUs that neither a policy job's group nor an episode chunk holds."""
        import ray

        capacity = ray.cluster_resources()
        held = [total(p.job) for p in self.running.values()]
        cpus = capacity.get("CPU", 0.0) - sum(h.get("CPU", 0.0) for h in held) - self.evaluations.cpus_held
        return cpus, capacity.get("GPU", 0.0) - sum(h.get("GPU", 0.0) for h in held)

    def _refs(self) -> list:
        refs = list(self.evaluations.refs)
        for p in self.running.values():
            refs.extend(r for r in (p.ready, p.result, p.drain) if r is not None)
        return refs

    def _place(self, job: JobSpec) -> None:
        from ray.util.placement_group import placement_group

        group = placement_group(bundles(job), strategy="PACK", name=f"urbanexp:{job.name}")
        self.running[job.name] = PolicyJob(job, group, group.ready(), interrupted_run=self.interrupted.get(job.job_id))

    def _handle(self, ref) -> None:
        if ref in self.evaluations.pending:
            job = self.evaluations.collect(ref)
            if job is not None:
                self.done.add(job.name)
            return
        for p in list(self.running.values()):
            if ref == p.ready:
                p.ready = None
                self._launch(p)
            elif ref == p.drain:
                p.drain = None
                self._apply_drained(p, ref)
            elif ref == p.result:
                self._ended(p)

    def _request_events(self) -> None:
        now = time.monotonic()
        for p in self.running.values():
            if p.actor is not None and p.drain is None and now - p.drained_at >= DRAIN_S:
                p.drain, p.drained_at = p.actor.drain.remote(), now

    def _apply_drained(self, p: PolicyJob, ref) -> None:
        import ray

        try:
            events = ray.get(ref)
        except ray.exceptions.RayActorError:  # the actor died: its run() ref says so and restarts it
            return
        p.sink.apply(events)

    def _launch(self, p: PolicyJob, resume: Path | None = None) -> None:
        """Start (or start again) ``p``'s actor in its placed group, with the run it writes to."""
        job = p.job
        folder = self.workdir / job.job_id
        folder.mkdir(parents=True, exist_ok=True)
        if p.sink is None:  # the first start: a new run, or the interrupted run's checkpoint to go on from
            resume = self._interrupted_checkpoint(p, folder)
            if resume is not None:
                p.run_id = p.interrupted_run
                self.tracker.resume(p.run_id)  # steps it logged past the checkpoint are not logged again
            else:
                p.run_id = self.start_run(job)
            p.sink = EventSink(self.tracker, p.run_id, self.progress, folder)
            upstream = self.outputs.get(job.depends_on) if job.depends_on else None
            if upstream is None and job.demos_dir:  # a dataset on the driver's disk: the actor may run elsewhere
                upstream = Path(job.demos_dir)
            p.files = {"upstream": pack(upstream) if upstream else None, "name": upstream.name if upstream else ""}
        metrics = {}
        if resume is not None:
            metrics = dict(self.tracker.client.get_run(p.run_id).data.metrics)
        p.actor = self._actor(job, p.group)
        p.result = p.actor.run.remote(
            job,
            p.run_id,
            metrics,
            self.context,
            pack(resume) if resume is not None else None,
            p.files["upstream"],
            p.files["name"],
        )
        p.drained_at = time.monotonic()

    def _actor(self, job: JobSpec, group):
        import ray
        from ray.util.scheduling_strategies import PlacementGroupSchedulingStrategy

        strategy = PlacementGroupSchedulingStrategy(
            placement_group=group, placement_group_bundle_index=0, placement_group_capture_child_tasks=True
        )
        options = {**learner_options(job), "max_concurrency": 2, "max_restarts": 0, "scheduling_strategy": strategy}
        return ray.remote(JobActor).options(**options).remote(learner_threads(job))

    def _interrupted_checkpoint(self, p: PolicyJob, folder: Path) -> Path | None:
        """The checkpoint of the run an earlier driver left unfinished (a train job's), if it is whole."""
        if p.interrupted_run is None or p.job.kind != "train":
            return None
        (folder / "resume").mkdir(parents=True, exist_ok=True)
        # not checked against the tags: a driver killed between the two files leaves a torn pair, which is expected
        resume = Path(self.tracker.download(p.interrupted_run, "checkpoint", folder / "resume", verify=False))
        if checkpoint_is_whole(resume):
            self.progress.message(f"{p.job.name}: resuming run {p.interrupted_run} from its last checkpoint")
            return resume
        self.progress.message(
            f"{p.job.name}: the checkpoint of run {p.interrupted_run} does not match the SHA-256 its progress.json "
            "names (cut short while written, or changed since): starts over in a new run"
        )
        return None

    def _ended(self, p: PolicyJob) -> None:
        import ray
        from ray.exceptions import RayActorError, RayTaskError

        if p.drain is not None:  # events taken before the run ended come first
            with contextlib.suppress(RayActorError):
                p.sink.apply(ray.get(p.drain))
            p.drain = None
        try:
            output = ray.get(p.result)
        except RayActorError as exc:
            self._died(p, exc)
            return
        except RayTaskError as exc:
            p.sink.apply(ray.get(p.actor.drain.remote()))  # what it logged before the error
            cause = exc.cause
            while isinstance(cause, RayTaskError):  # raised in one of its rollout workers
                cause = cause.cause
            if not isinstance(cause, WorkerFailedError):  # a bug or a user mistake: the suite stops on it
                raise
            self._fail(p, str(cause))
            return
        p.sink.apply(ray.get(p.actor.drain.remote()))
        self.outputs[p.job.job_id] = p.sink.local[output]
        self.tracker.end_run(p.run_id)
        self._release(p)
        self.done.add(p.job.name)

    def _died(self, p: PolicyJob, exc: BaseException) -> None:
        """The job's actor died: start it again from the job's last checkpoint, or fail the job after too many."""
        if p.sink.checkpoints > p.checkpoints_at_death:
            p.deaths = 0
        p.deaths += 1
        p.checkpoints_at_death = p.sink.checkpoints
        if p.deaths >= MAX_LEARNER_DEATHS:
            self._fail(
                p,
                f"the actor of job '{p.job.name}' died {p.deaths} times in a row, the last time: {death_cause(exc)}; "
                "check the machine's memory and Ray's logs (/tmp/ray/session_latest/logs), then run the suite again",
            )
            return
        p.restarts += 1
        resume = p.sink.checkpoint_folder if checkpoint_is_whole(p.sink.checkpoint_folder) else None
        self.tracker.flush(p.run_id)
        self.tracker.resume(p.run_id)  # what the dead actor logged stays; its steps are not logged twice
        steps = _checkpoint_steps(resume)
        p.restart_step = max(steps, p.restart_step + 1)  # a later restart from the same step must not be dropped
        self.tracker.log_metrics(p.run_id, {LEARNER_RESTARTS_METRIC: float(p.restarts)}, step=p.restart_step)
        self.tracker.flush(p.run_id)
        where = f"its checkpoint at step {steps}" if resume is not None else "the start"
        self.progress.message(
            f"{p.job.name}: its actor died ({death_cause(exc)}); restarted from {where} "
            f"(restart {p.restarts}, {p.deaths} death(s) in a row)"
        )
        p.drain = None
        self._launch(p, resume)

    def _fail(self, p: PolicyJob, why: str) -> None:
        with contextlib.suppress(UrbanexpError):
            self.tracker.end_run(p.run_id, "FAILED")
        self._release(p)
        self.failed[p.job.name] = why
        self.progress.message(f"{p.job.name}: failed: {why}; the other jobs go on")

    def _release(self, p: PolicyJob) -> None:
        import ray
        from ray.util.placement_group import remove_placement_group

        if p.actor is not None:
            ray.kill(p.actor)
        remove_placement_group(p.group)
        self.running.pop(p.job.name, None)

    def _stop(self, exc: BaseException) -> None:
        """Stopped (Ctrl-C, SIGTERM, an error): every running job's run ends with what the driver has applied
        (what its actor did since is dropped, as if it had stopped then), and Ray's work is cancelled. A rerun
        resumes the train jobs from their checkpoints."""
        from urbanexp.platform.execution import stopped_on_purpose

        status = "KILLED" if stopped_on_purpose(exc) else "FAILED"
        self.evaluations.cancel()
        for p in list(self.running.values()):
            if p.run_id:
                with contextlib.suppress(UrbanexpError):
                    self.tracker.end_run(p.run_id, status)
            with contextlib.suppress(Exception):
                self._release(p)


def _checkpoint_steps(folder: Path | None) -> int:
    import json

    if folder is None:
        return 0
    return int(json.loads((folder / "progress.json").read_text())["steps"])


def output_artifact(job: JobSpec) -> str:
    """The artifact a finished policy job leaves for the jobs that need it."""
    return DEMOS_ARTIFACT if job.kind == "demos" else f"checkpoint/{CHECKPOINT}"
