"""Evaluation jobs: seeded episodes on Ray actors, written as EpisodeRecord rows (episodes.parquet)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

from urbanexp.agents import load_agent
from urbanexp.pipelines.progress import Progress
from urbanexp.pipelines.records import episodes_frame
from urbanexp.pipelines.suite import JobSpec
from urbanexp.pipelines.worker_pool import RESTARTS_METRIC, WorkerPool
from urbanexp.platform.records import EPISODES_ARTIFACT, METRIC_UNITS
from urbanexp.platform.seeding import child_seeds
from urbanexp.platform.tracking import Tracker


def episode_seeds(job: JobSpec) -> list[int]:
    """The same seeds for every agent of a suite, so they face the same towns, routes and traffic."""
    return child_seeds(job.seed, job.episodes, "evaluate")


def evaluate(
    job: JobSpec,
    tracker: Tracker,
    run_id: str,
    progress: Progress,
    workdir: Path,
    checkpoint: Path | None,
    context: dict,
) -> pd.DataFrame:
    import ray

    seeds = episode_seeds(job)
    weights = ray.put(load_agent(checkpoint).get_weights()) if checkpoint else None
    pool = WorkerPool(job, "evaluate", count=min(job.workers, len(seeds)))
    chunk = job.envs_per_worker
    calls = [(weights, seeds[i : i + chunk], job.deterministic) for i in range(0, len(seeds), chunk)]
    progress.job_started(job.name, len(seeds), "episodes")
    finished, started = [], time.perf_counter()

    def arrived(_, episodes) -> None:
        finished.extend(episodes)
        progress.job_advanced(job.name, len(finished), len(finished) / (time.perf_counter() - started))

    pool.run("evaluate", calls, on_result=arrived)
    pool.kill()
    order = {s: i for i, s in enumerate(seeds)}
    finished.sort(key=lambda e: order[e.seed])
    frame = episodes_frame(
        finished, {**context, "job": job.name, "job_id": job.job_id, "agent": job.agent["name"]}, order
    )
    path = workdir / EPISODES_ARTIFACT
    frame.to_parquet(path, index=False)
    tracker.log_artifact(run_id, path)
    summary = {f"eval/{m}": float(frame[m].mean()) for m in METRIC_UNITS}
    summary["eval/episode_return"] = float(frame["episode_return"].mean())
    summary[RESTARTS_METRIC] = pool.restarts
    tracker.log_metrics(run_id, summary, step=0)
    progress.job_finished(job.name, f"success {np.mean(frame['success']):.2f} over {len(frame)} episodes")
    return frame
