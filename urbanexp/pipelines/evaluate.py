"""Evaluation jobs: seeded episodes as Ray tasks, written as EpisodeRecord rows (episodes.parquet).

Every evaluation job of a suite starts once its policy is trained and CPUs are free, in chunks of
``envs_per_worker`` episodes, one CPU each, as many at once as the scheduler grants it (pipelines/scheduler.py),
so independent jobs (grid cells, agents, towns) run in parallel on the free Ray CPUs. A job's MLflow run is
written when its last episode is in: an interruption leaves no half-written evaluation run, and a rerun skips
exactly the jobs (grid cells) that finished.
"""

from __future__ import annotations

import time
from collections import defaultdict, deque
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from urbanexp.agents import load_agent
from urbanexp.pipelines.progress import Progress
from urbanexp.pipelines.records import episodes_frame
from urbanexp.pipelines.rollout import FinishedEpisode
from urbanexp.pipelines.worker_pool import death_cause
from urbanexp.pipelines.workers import run_chunk
from urbanexp.platform.errors import WorkerFailedError
from urbanexp.platform.fingerprint import TAG_OBSERVATIONS
from urbanexp.platform.records import EPISODES_ARTIFACT, METRIC_UNITS
from urbanexp.platform.seeding import child_seeds
from urbanexp.platform.tracking import Tracker
from urbanexp.suites.jobs import JobSpec


def episode_seeds(job: JobSpec) -> list[int]:
    """The same seeds for every agent of a suite, so they face the same towns, routes and traffic."""
    return child_seeds(job.seed, job.episodes, "evaluate")


def job_context(job: JobSpec, context: dict) -> dict:
    """The records' JOB_CONTEXT_COLUMNS of ``job``."""
    return {
        **context,
        "job": job.name,
        "job_id": job.job_id,
        "agent": job.agent.name,
        "stage": job.stage,
        "variant": job.variant,
        "policy_job": job.policy_from or "",
        "train_seed": job.train_seed,
        "condition": job.condition,
    }


EVAL_RETRIES_METRIC = "eval/retries"  # episode chunks run again after their Ray worker died
MAX_CHUNK_TRIES = 3  # runs of one chunk whose worker dies before its evaluation job fails


class Evaluations:
    """Evaluation jobs submitted as they become ready (``submit``), in chunks of ``envs_per_worker`` episodes,
    as Ray tasks of one CPU; ``refs`` are what the caller waits on and ``collect`` takes one that is ready. A
    job's run is written when its last chunk is in; a chunk whose worker died is run again (counted in
    ``eval/retries``), and a third death fails the suite with one line."""

    def __init__(
        self,
        jobs: list[JobSpec],
        tracker: Tracker,
        start_run: Callable[[JobSpec], str],
        progress: Progress,
        workdir: Path,
        checkpoints: dict[str, Path],
        context: dict,
    ) -> None:
        import ray

        self.tracker, self.start_run, self.progress = tracker, start_run, progress
        self.workdir, self.checkpoints, self.context = workdir, checkpoints, context
        self._task = ray.remote(num_cpus=1, max_retries=0)(run_chunk)
        self._weights: dict[str, object] = {}
        self.pending: dict = {}  # ref -> (job, first seed index, tries)
        self._left: dict[str, int] = {}  # chunks not collected yet, per job
        self._queued: dict[str, deque[int]] = {}  # the first seed index of each chunk not submitted yet, per job
        self._episodes: dict[str, list[FinishedEpisode]] = defaultdict(list)
        self._retries: dict[str, int] = defaultdict(int)
        self._group_total: dict[str, int] = defaultdict(int)
        self._group_jobs: dict[str, int] = defaultdict(int)
        for job in jobs:
            self._group_total[job.group] += job.episodes
            self._group_jobs[job.group] += 1
        self._group_done: dict[str, int] = defaultdict(int)
        self._group_left = dict(self._group_jobs)
        self._group_success: dict[str, list[float]] = defaultdict(list)
        self._started: dict[str, float] = {}

    @property
    def refs(self) -> list:
        return list(self.pending)

    @property
    def cpus_held(self) -> int:
        """The CPUs the chunks submitted and not yet collected hold (one each)."""
        return len(self.pending)

    @staticmethod
    def chunks(job: JobSpec) -> int:
        """How many chunks of episodes ``job`` is run in (at least one)."""
        return max(1, -(-len(episode_seeds(job)) // job.envs_per_worker))

    def submit(self, job: JobSpec, width: int) -> None:
        """Start ``job``'s episodes, ``width`` chunks at once (one CPU each): a chunk collected is followed by the
        job's next, until none is left."""
        import ray

        if job.depends_on is not None and job.depends_on not in self._weights:
            self._weights[job.depends_on] = ray.put(load_agent(self.checkpoints[job.depends_on]).get_weights())
        if job.group not in self._started:
            self._started[job.group] = time.perf_counter()
            self.progress.job_started(job.group, self._group_total[job.group], "episodes")
        seeds = episode_seeds(job)
        self._queued[job.name] = deque(range(0, len(seeds), job.envs_per_worker))
        self._left[job.name] = len(self._queued[job.name])
        for _ in range(min(width, self._left[job.name])):
            self._submit_chunk(job, self._queued[job.name].popleft(), 1)

    def _submit_chunk(self, job: JobSpec, first: int, tries: int) -> None:
        seeds = episode_seeds(job)[first : first + job.envs_per_worker]
        ref = self._task.remote(job.scenario, job.agent, self._weights.get(job.depends_on), seeds, job.deterministic)
        self.pending[ref] = (job, first, tries)

    def collect(self, ref) -> JobSpec | None:
        """Take the chunk ``ref`` (ready); returns its job once that job's run is written, else None."""
        import ray
        from ray.exceptions import RayTaskError

        job, first, tries = self.pending.pop(ref)
        try:
            got = ray.get(ref)
        except RayTaskError:  # raised inside the episode (a bug, a bad config): as it is
            raise
        except ray.exceptions.RayError as exc:  # the worker died (killed, out of memory): the chunk again
            if tries >= MAX_CHUNK_TRIES:
                raise WorkerFailedError(
                    f"evaluation job '{job.name}': the Ray worker of its episodes {first}-"
                    f"{first + job.envs_per_worker - 1} died {tries} times, the last time: {death_cause(exc)}; "
                    "check the machine's memory and Ray's logs, then run the suite again to resume"
                ) from None
            self._retries[job.name] += 1
            self._submit_chunk(job, first, tries + 1)
            return None
        self._episodes[job.name].extend(got)
        self._left[job.name] -= 1
        if self._queued[job.name]:  # the chunk's CPU to the job's next chunk
            self._submit_chunk(job, self._queued[job.name].popleft(), 1)
        self._group_done[job.group] += len(got)
        rate = self._group_done[job.group] / max(time.perf_counter() - self._started[job.group], 1e-9)
        self.progress.job_advanced(job.group, self._group_done[job.group], rate)
        if self._left[job.name]:
            return None
        extra = {EVAL_RETRIES_METRIC: float(self._retries.pop(job.name, 0))}
        frame = _write(
            job, self._episodes.pop(job.name), self.tracker, self.start_run, self.workdir, self.context, extra
        )
        self._group_success[job.group].extend(frame["success"])
        self._group_left[job.group] -= 1
        if self._group_left[job.group] == 0:
            success = self._group_success[job.group]
            jobs_note = f"{self._group_jobs[job.group]} jobs, " if job.name != job.group else ""
            self.progress.job_finished(
                job.group, f"{jobs_note}success {np.mean(success):.2f} over {len(success)} episodes"
            )
        return job

    def cancel(self) -> None:
        import ray

        for ref in self.pending:
            ray.cancel(ref, force=True)


def _write(
    job: JobSpec,
    finished: list[FinishedEpisode],
    tracker: Tracker,
    start_run: Callable[[JobSpec], str],
    workdir: Path,
    context: dict,
    extra: dict[str, float] | None = None,
) -> pd.DataFrame:
    """The job's run: its records as ``episodes.parquet`` and the means as ``eval/*`` metrics, ended FINISHED."""
    order = {s: i for i, s in enumerate(episode_seeds(job))}
    finished.sort(key=lambda e: order[e.seed])
    frame = episodes_frame(finished, job_context(job, context), order)
    run_id = start_run(job)
    tracker.set_tag(run_id, TAG_OBSERVATIONS, finished[0].first_observation)  # the job's first seed's
    folder = workdir / job.job_id
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / EPISODES_ARTIFACT
    frame.to_parquet(path, index=False)
    tracker.log_artifact(run_id, path)
    summary = {
        f"eval/{m}": float(np.nanmean(frame[m])) if frame[m].notna().any() else float("nan") for m in METRIC_UNITS
    }
    summary["eval/episode_return"] = float(frame["episode_return"].mean())
    summary.update(extra or {})
    tracker.log_metrics(run_id, summary, step=0)
    tracker.end_run(run_id)
    return frame
