"""Demonstration jobs: an expert's seeded episodes, recorded step by step on Ray actors into a Minari dataset.

``urbanexp demos collect`` and a suite's ``demos`` job both run ``collect_demos`` on a JobSpec of kind
``demos``. Episode ``i`` runs seed ``demo_seeds(job)[i]`` and is written as episode ``i`` of the dataset,
in order (episodes that finish early wait for those before them), so a rerun on the same folder
continues after the last complete episode and never writes one twice (platform/demos.py).
"""

from __future__ import annotations

import time
from collections import Counter
from pathlib import Path
from typing import Any

from urbanexp.pipelines.progress import Progress, SilentProgress
from urbanexp.pipelines.rollout import Trajectory
from urbanexp.pipelines.train import remote_workers
from urbanexp.platform.config import to_dict
from urbanexp.platform.demos import FILTERS, DemoEpisode, DemoWriter, collection_of, episode_summaries, kept_by
from urbanexp.platform.seeding import child_seeds
from urbanexp.suites.jobs import JobConfig, JobSpec, NamedParams
from urbanexp.suites.suite import SuiteConfig, resolve_suite

DEMOS_ARTIFACT = "demos"  # the dataset folder among a demos job's MLflow artifacts


def demos_job(
    agent: str,
    episodes: int,
    scenario: str = "town-grid",
    scenario_params: dict[str, Any] | None = None,
    seed: int = 0,
    workers: int = 2,
    envs_per_worker: int = 1,
) -> JobSpec:
    """The JobSpec of ``urbanexp demos collect``: a one-job suite, validated as a suite's ``demos`` job is."""
    job = JobConfig(name="demos", kind="demos", agent=NamedParams(agent), episodes=episodes, seed=seed)
    suite = SuiteConfig(
        name="demos",
        seed=seed,
        workers=workers,
        envs_per_worker=envs_per_worker,
        scenario=NamedParams(scenario, dict(scenario_params or {})),
        jobs=(job,),
    )
    return resolve_suite(suite, "urbanexp demos collect").jobs[0]


def demo_seeds(job: JobSpec) -> list[int]:
    """The episode seeds of a collection; the first n are the same whatever ``job.episodes`` is."""
    return child_seeds(job.seed, job.episodes, "demos")


def manifest(job: JobSpec) -> dict[str, Any]:
    """What makes two collections the same one (the episode count may grow between reruns)."""
    return {
        "agent": to_dict(job.agent),
        "scenario": to_dict(job.scenario),
        "seed": job.seed,
        "deterministic": job.deterministic,
    }


def run_demos_job(job, tracker, run_id, progress, workdir, resume, upstream, context) -> Path:
    """The demos kind's runner (job_actor.Runner): the job's episodes collected into ``workdir``, the dataset and
    its outcome shares logged to the run."""
    folder = workdir / DEMOS_ARTIFACT
    summary = collect_demos(job, folder, progress)
    metrics = {"demos/episodes": summary["episodes"], "demos/steps": summary["steps"]}
    metrics.update({f"demos/share_{k}": v for k, v in summary["terminations"].items()})
    metrics.update({f"demos/kept_{k}": v for k, v in summary["kept"].items()})
    tracker.log_metrics(run_id, metrics, step=0)
    tracker.log_artifact(run_id, folder, DEMOS_ARTIFACT)
    return folder


def collect_demos(job: JobSpec, out: str | Path, progress: Progress | None = None) -> dict[str, Any]:
    """Record the episodes of ``job`` (kind ``demos``) not yet in ``out``; returns ``summarize(out)``.

    Runs inside a Ray session (``ray_session``): ``job.workers`` actors with ``job.envs_per_worker`` envs each.
    """
    import ray

    progress = progress or SilentProgress()
    seeds = demo_seeds(job)
    workers = remote_workers(job, "demos", count=min(job.workers, max(1, job.episodes)))
    try:
        observation_space, action_space = ray.get(workers[0].spaces.remote())
        writer = DemoWriter(out, observation_space, action_space, manifest(job))
        start = writer.done
        if start:
            progress.message(f"{job.name}: {start} episodes already in {out}: resuming at episode {start}")
        progress.job_started(job.name, len(seeds), "episodes")
        progress.job_advanced(job.name, min(start, len(seeds)), 0.0)
        chunk = job.envs_per_worker
        pending = {}
        for i in range(start, len(seeds), chunk):
            worker = workers[((i - start) // chunk) % len(workers)]
            pending[worker.record.remote(seeds[i : i + chunk], job.deterministic)] = i
        ready: dict[int, Trajectory] = {}
        index = {s: i for i, s in enumerate(seeds)}
        next_index, began = start, time.perf_counter()
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                pending.pop(ref)
                for trajectory in ray.get(ref):
                    ready[index[trajectory.episode.seed]] = trajectory
            while next_index in ready:  # in seed order: episode i of the dataset is seed i
                writer.append(_episode(ready.pop(next_index)))
                next_index += 1
            rate = (next_index - start) / max(time.perf_counter() - began, 1e-9)
            progress.job_advanced(job.name, next_index, rate)
    finally:
        for w in workers:
            ray.kill(w)
    summary = summarize(out)
    progress.job_finished(
        job.name, f"{summary['episodes']} episodes, {summary['kept']['success']} successful without a collision"
    )
    return summary


def _episode(trajectory: Trajectory) -> DemoEpisode:
    e = trajectory.episode
    return DemoEpisode(
        seed=e.seed,
        observations=trajectory.observations,
        actions=trajectory.actions,
        rewards=trajectory.rewards,
        terminated=trajectory.terminated,
        truncated=trajectory.truncated,
        termination=e.termination,
        episode_return=e.episode_return,
        metrics={k: float(v) for k, v in e.metrics.items()},
        context=dict(e.context),
    )


def summarize(folder: str | Path) -> dict[str, Any]:
    """Counts and outcome shares of the demos at ``folder``: what ``urbanexp demos show`` prints."""
    rows = episode_summaries(folder)
    n = len(rows)
    terminations = Counter(r["termination"] for r in rows)
    return {
        "folder": str(folder),
        "collection": collection_of(folder),
        "episodes": n,
        "steps": sum(int(r["steps"]) for r in rows),
        "terminations": {k: v / n for k, v in sorted(terminations.items())} if n else {},
        "kept": {w: sum(kept_by(w, r["termination"], r["metrics"]) for r in rows) for w in FILTERS},
        "mean_return": sum(r["episode_return"] for r in rows) / n if n else 0.0,
    }


def format_summary(summary: dict[str, Any]) -> list[str]:
    """``summarize``'s result as the lines ``urbanexp demos show`` prints."""
    c = summary["collection"]
    lines = [
        f"{summary['folder']}: {summary['episodes']} episodes, {summary['steps']} steps",
        f"collected by {c.get('agent', {}).get('name', '?')} on {c.get('scenario', {}).get('name', '?')}, "
        f"seed {c.get('seed', '?')}",
        f"mean return {summary['mean_return']:.2f}",
    ]
    lines += [f"  {name}: {share:.0%}" for name, share in summary["terminations"].items()]
    lines.append(f"kept for training by the default filter (success, no collision): {summary['kept']['success']}")
    return lines
