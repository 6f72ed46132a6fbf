"""Evaluation jobs: seeded episodes on Ray actors, written as EpisodeRecord rows (episodes.parquet)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

from urbanexp.agents import load_agent
from urbanexp.pipelines.progress import Progress
from urbanexp.pipelines.records import episodes_frame
from urbanexp.pipelines.rollout import FinishedEpisode
from urbanexp.pipelines.suite import JobSpec
from urbanexp.pipelines.train import remote_workers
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
    seeds = episode_seeds(job)
    finished = run_evaluation(job, load_agent(checkpoint).get_weights() if checkpoint else None, seeds, progress)
    order = {s: i for i, s in enumerate(seeds)}
    frame = episodes_frame(
        finished, {**context, "job": job.name, "job_id": job.job_id, "agent": job.agent["name"]}, order
    )
    path = workdir / EPISODES_ARTIFACT
    frame.to_parquet(path, index=False)
    tracker.log_artifact(run_id, path)
    summary = {f"eval/{m}": float(frame[m].mean()) for m in METRIC_UNITS}
    summary["eval/episode_return"] = float(frame["episode_return"].mean())
    tracker.log_metrics(run_id, summary, step=0)
    progress.job_finished(job.name, f"success {np.mean(frame['success']):.2f} over {len(frame)} episodes")
    return frame


def run_evaluation(
    job: JobSpec,
    weights: dict | None,
    seeds: list[int],
    progress: Progress,
    label: str | None = None,
    workers: list | None = None,
) -> list[FinishedEpisode]:
    """The episodes of ``seeds`` (in that order) on Ray rollout actors, with ``weights`` if given; progress
    is reported under ``label`` (default the job's name). ``workers``: actors of the caller's to use (left
    running), else ``job.workers`` new ones (killed after)."""
    import ray

    label = label or job.name
    weights = ray.put(weights) if weights is not None else None
    own = workers is None
    workers = remote_workers(job, "evaluate", count=min(job.workers, len(seeds))) if own else workers
    chunk = job.envs_per_worker
    pending = {}
    for i in range(0, len(seeds), chunk):
        worker = workers[(i // chunk) % len(workers)]
        pending[worker.evaluate.remote(weights, seeds[i : i + chunk], job.deterministic)] = i
    progress.job_started(label, len(seeds), "episodes")
    finished: list[FinishedEpisode] = []
    started = time.perf_counter()
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        for ref in ready:
            pending.pop(ref)
            finished.extend(ray.get(ref))
        progress.job_advanced(label, len(finished), len(finished) / (time.perf_counter() - started))
    for w in workers if own else ():
        ray.kill(w)
    order = {s: i for i, s in enumerate(seeds)}
    return sorted(finished, key=lambda e: order[e.seed])
