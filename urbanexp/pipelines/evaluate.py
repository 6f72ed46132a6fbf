"""Evaluation jobs: seeded episodes as Ray tasks, written as EpisodeRecord rows (episodes.parquet).

Every ready evaluation job of a suite is submitted at once, in chunks of ``envs_per_worker`` episodes, so
independent jobs (grid cells, agents, towns) run in parallel on every Ray CPU. A job's MLflow run is written
when its last episode is in: an interruption leaves no half-written evaluation run, and a rerun skips
exactly the jobs (grid cells) that finished.
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from urbanexp.agents import load_agent
from urbanexp.pipelines.jobs import JobSpec
from urbanexp.pipelines.progress import Progress
from urbanexp.pipelines.records import episodes_frame
from urbanexp.pipelines.rollout import FinishedEpisode
from urbanexp.pipelines.workers import run_chunk
from urbanexp.platform.fingerprint import TAG_OBSERVATIONS
from urbanexp.platform.records import EPISODES_ARTIFACT, METRIC_UNITS
from urbanexp.platform.seeding import child_seeds
from urbanexp.platform.tracking import Tracker


def episode_seeds(job: JobSpec) -> list[int]:
    """The same seeds for every agent of a suite, so they face the same towns, routes and traffic."""
    return child_seeds(job.seed, job.episodes, "evaluate")


def job_context(job: JobSpec, context: dict) -> dict:
    """The records' JOB_CONTEXT_COLUMNS of ``job``."""
    return {
        **context,
        "job": job.name,
        "job_id": job.job_id,
        "agent": job.agent["name"],
        "stage": job.stage,
        "variant": job.variant,
        "policy_job": job.policy_from or "",
        "train_seed": job.train_seed,
        "condition": job.condition,
    }


def evaluate_jobs(
    jobs: list[JobSpec],
    tracker: Tracker,
    start_run: Callable[[JobSpec], str],
    progress: Progress,
    workdir: Path,
    checkpoints: dict[str, Path],
    context: dict,
) -> None:
    """Run ``jobs`` (kind evaluate) in parallel; each finished job gets its run (``start_run``), records and
    summary, and is ended FINISHED. Pending episodes are cancelled when this is interrupted."""
    import ray

    task = ray.remote(num_cpus=1)(run_chunk)
    weights: dict[str, object] = {}
    pending: dict = {}
    left: dict[str, int] = {}
    episodes: dict[str, list[FinishedEpisode]] = defaultdict(list)
    group_total: dict[str, int] = defaultdict(int)
    for job in jobs:  # in suite order: Ray starts tasks roughly as submitted, so jobs finish in this order
        if job.depends_on is not None and job.depends_on not in weights:
            weights[job.depends_on] = ray.put(load_agent(checkpoints[job.depends_on]).get_weights())
        seeds = episode_seeds(job)
        chunk = job.envs_per_worker
        for i in range(0, len(seeds), chunk):
            ref = task.remote(
                job.scenario, job.agent, weights.get(job.depends_on), seeds[i : i + chunk], job.deterministic
            )
            pending[ref] = job
        left[job.name] = -(-len(seeds) // chunk)
        group_total[job.group] += len(seeds)
    for group, total in group_total.items():
        progress.job_started(group, total, "episodes")
    done: dict[str, int] = defaultdict(int)
    group_left = {g: sum(1 for j in jobs if j.group == g) for g in group_total}
    group_success: dict[str, list[float]] = defaultdict(list)
    started = time.perf_counter()
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                job, got = pending.pop(ref), ray.get(ref)
                episodes[job.name].extend(got)
                left[job.name] -= 1
                done[job.group] += len(got)
                progress.job_advanced(job.group, done[job.group], done[job.group] / (time.perf_counter() - started))
                if left[job.name] == 0:
                    frame = _write(job, episodes.pop(job.name), tracker, start_run, workdir, context)
                    group_success[job.group].extend(frame["success"])
                    group_left[job.group] -= 1
                    if group_left[job.group] == 0:
                        count = len(group_success[job.group])
                        jobs_note = (
                            f"{sum(1 for j in jobs if j.group == job.group)} jobs, " if job.name != job.group else ""
                        )
                        progress.job_finished(
                            job.group,
                            f"{jobs_note}success {np.mean(group_success[job.group]):.2f} over {count} episodes",
                        )
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise


def _write(
    job: JobSpec,
    finished: list[FinishedEpisode],
    tracker: Tracker,
    start_run: Callable[[JobSpec], str],
    workdir: Path,
    context: dict,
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
    tracker.log_metrics(run_id, summary, step=0)
    tracker.end_run(run_id)
    return frame
