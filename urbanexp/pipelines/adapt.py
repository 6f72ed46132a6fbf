"""Adaptation jobs (the paper's Eq. 12): a trained policy taken to a held-out town, monitored, fine-tuned.

1. **Before**: ``job.episodes`` seeded episodes in the town (the suite's evaluation seeds), success share
   with its bootstrap interval.
2. **Monitor and adapt**: Ray rollout actors drive the (stochastic) policy in the town, rounds of
   ``rollout_steps`` per env slot; the success of the last ``window`` finished episodes is monitored.
   Once it drops below ``threshold`` every later round goes into the prioritized replay buffer and is
   followed by ``updates`` importance-weighted PPO updates drawn by priority (agents/adaptation.py).
   It stops when ``budget`` new-town steps are spent, or when a full window reads at or above the
   threshold (after at least a window of episodes since the drop, when there was one).
3. **After**: the same seeded episodes with the fine-tuned policy.

Logged: ``adapt/success_before``/``_after`` with ``_low``/``_high`` (95% percentile bootstrap), the
new-town steps spent and where the drop and the recovery happened (-1: never), the per-round window
success and losses, both phases' episode records, and the fine-tuned checkpoint.
"""

from __future__ import annotations

import time
from collections import deque
from pathlib import Path

import numpy as np

from urbanexp.agents import AgentSpec, load_agent
from urbanexp.agents.adaptation import (
    AdaptConfig,
    PrioritizedReplay,
    failed_steps,
    fine_tune,
    replay_items,
    require_fine_tunable,
)
from urbanexp.pipelines.evaluate import episode_seeds, job_context
from urbanexp.pipelines.progress import Progress
from urbanexp.pipelines.records import episodes_frame
from urbanexp.pipelines.rollout import FinishedEpisode
from urbanexp.pipelines.train import CHECKPOINT, remote_workers
from urbanexp.pipelines.workers import concat_rollouts
from urbanexp.platform.config import from_dict
from urbanexp.platform.seeding import child_seeds
from urbanexp.platform.stats import bootstrap_ci
from urbanexp.platform.tracking import Tracker
from urbanexp.suites.jobs import JobSpec

NEVER = -1  # the steps logged for a drop or recovery that did not happen
FAILURES = ("collision", "off_road", "off_route")  # the env's terminations that count as failures


def run_adapt_job(job, tracker, run_id, progress, workdir, resume, upstream, context) -> Path:
    """The adapt kind's runner (job_actor.Runner): ``adapt`` from ``upstream``, its policy_from job's checkpoint."""
    return adapt(job, tracker, run_id, progress, workdir, upstream, context)[1]


def adapt(
    job: JobSpec, tracker: Tracker, run_id: str, progress: Progress, workdir: Path, checkpoint: Path, context: dict
) -> tuple[dict[str, float], Path]:
    """Run ``job`` (kind adapt) from the policy in ``checkpoint``; returns the summary metrics it logged and the
    fine-tuned policy's checkpoint."""
    import ray

    config = from_dict(AdaptConfig, job.adapt, f"{job.name}.adapt")
    agent = require_fine_tunable(load_agent(checkpoint), job.name)
    seeds = episode_seeds(job)
    order = {s: i for i, s in enumerate(seeds)}

    workers = remote_workers(job, "adapt")  # they evaluate before their first rollout and after their last

    def evaluate(phase: str) -> list[float]:
        finished = run_evaluation(job, agent.get_weights(), seeds, progress, f"{job.name} ({phase})", workers)
        frame = episodes_frame(finished, job_context(job, context), order)
        path = workdir / f"episodes_{phase}.parquet"
        frame.to_parquet(path, index=False)
        tracker.log_artifact(run_id, path, "adapt")
        return [float(e.metrics["success"]) for e in finished]

    before = evaluate("before")
    buffer = PrioritizedReplay(config.capacity, config.alpha)
    rng = np.random.default_rng(child_seeds(job.seed, 1, "adapt-replay")[0])
    window: deque[float] = deque(maxlen=config.window)
    steps, dropped_at, recovered_at, since_drop, updates = 0, NEVER, NEVER, 0, 0
    progress.job_started(job.name, config.budget, "steps")
    started = time.perf_counter()
    while steps < config.budget:
        weights = ray.put(agent.get_weights())
        results = ray.get([w.sample.remote(weights, config.rollout_steps) for w in workers])
        parts = [r[0] for r in results]
        failed = np.concatenate(
            [_failures(part, finished) for part, (_, finished, _) in zip(parts, results, strict=True)], axis=1
        )
        rollout = concat_rollouts(parts)
        steps += rollout.steps
        episodes = [e for r in results for e in r[1]]
        window.extend(float(e.metrics["success"]) for e in episodes)
        since_drop += len(episodes)
        full = len(window) == config.window
        rate = float(np.mean(window)) if window else float("nan")
        if dropped_at == NEVER and full and rate < config.threshold:
            dropped_at, since_drop = steps, 0
        metrics = {"adapt/window_success": rate, "adapt/episodes": float(len(episodes))}
        if dropped_at != NEVER:
            items, priorities = replay_items(agent, rollout, failed, config)
            buffer.add(items, priorities)
            metrics.update(fine_tune(agent, buffer, config, rng))
            metrics["adapt/buffer_size"] = float(len(buffer))
            updates += config.updates
        tracker.log_metrics(run_id, metrics, step=steps)
        progress.job_advanced(job.name, min(steps, config.budget), steps / (time.perf_counter() - started))
        if full and rate >= config.threshold and (dropped_at == NEVER or since_drop >= config.window):
            recovered_at = steps if dropped_at != NEVER else NEVER
            break
    after = evaluate("after")
    for w in workers:
        ray.kill(w)

    summary = {"adapt/new_town_steps": float(steps), "adapt/dropped_at_steps": float(dropped_at)}
    summary.update({"adapt/recovered_at_steps": float(recovered_at), "adapt/updates": float(updates)})
    for phase, values in (("before", before), ("after", after)):
        mean, low, high = bootstrap_ci(values)
        summary.update({f"adapt/success_{phase}": mean, f"adapt/success_{phase}_low": low})
        summary[f"adapt/success_{phase}_high"] = high
    tracker.log_metrics(run_id, summary, step=steps)
    path = agent.save(workdir / CHECKPOINT)
    tracker.log_artifact(run_id, path, "checkpoint")
    progress.job_finished(
        job.name,
        f"success {summary['adapt/success_before']:.2f} -> {summary['adapt/success_after']:.2f} "
        f"after {steps} new-town steps",
    )
    return summary, path


def _failures(rollout, finished) -> np.ndarray:
    """(T, N) failed-episode flags of one worker's rollout, from the episodes it finished (in time order)."""
    per_slot: list[list[bool]] = [[] for _ in range(rollout.rewards.shape[1])]
    for episode in finished:
        per_slot[episode.slot].append(episode.termination in FAILURES)
    return failed_steps(rollout.terminated | rollout.truncated, per_slot)


def adapt_run(
    run_id: str,
    scenarios: list[str],
    settings: dict,
    episodes: int = 20,
    workers: int = 2,
    envs_per_worker: int = 1,
    seed: int = 0,
    tracking_uri: str | None = None,
    address: str | None = None,
    progress: Progress | None = None,
) -> list[tuple[str, str, dict[str, float]]]:
    """``urbanexp adapt``: the final policy of training run ``run_id`` adapted to each of ``scenarios`` in
    turn (each from the trained policy), one MLflow run per town; returns (town, run id, summary) each."""
    import tempfile

    from mlflow.exceptions import MlflowException

    from urbanexp.envs import ScenarioSpec
    from urbanexp.pipelines.fingerprint import installation_fingerprint
    from urbanexp.pipelines.progress import SilentProgress
    from urbanexp.pipelines.run_suite import SPLIT
    from urbanexp.platform.config import require, to_dict
    from urbanexp.platform.errors import UrbanexpError
    from urbanexp.platform.execution import available_cpus, ray_session
    from urbanexp.platform.tracking import TAG_JOB, TAG_JOB_ID, TAG_KIND, find_policy_run
    from urbanexp.suites.jobs import job_scenario

    progress = progress or SilentProgress()
    require(episodes > 0 and workers > 0 and envs_per_worker > 0, "adapt", "episodes and workers must be positive")
    config = to_dict(from_dict(AdaptConfig, settings, "adapt"))
    towns = {name: job_scenario(ScenarioSpec(name), f"adapt --scenario {name}") for name in scenarios}
    tracker = Tracker(tracking_uri)
    find_policy_run(tracker.client, run_id, tracker.uri)
    results = []
    with tempfile.TemporaryDirectory(prefix="urbanexp-adapt-") as tmp:
        try:
            checkpoint = tracker.download(run_id, f"checkpoint/{CHECKPOINT}", tmp)
        except (MlflowException, OSError):
            raise UrbanexpError(
                f"run '{run_id}' has no checkpoint/{CHECKPOINT}; pass the run id of a finished training job"
            ) from None
        agent = require_fine_tunable(load_agent(checkpoint), f"run '{run_id}'")
        with ray_session(address, num_cpus=max(available_cpus(), workers)):
            for town, scenario in towns.items():
                job = JobSpec(
                    name=f"adapt-{town}",
                    kind="adapt",
                    agent=AgentSpec(agent.name, to_dict(agent.config)),
                    scenario=scenario,
                    seed=seed,
                    workers=workers,
                    envs_per_worker=envs_per_worker,
                    episodes=episodes,
                    adapt=config,
                )
                tags = {TAG_JOB: job.name, TAG_JOB_ID: job.job_id, TAG_KIND: "adapt", "urbanexp.source_run": run_id}
                tags.update(installation_fingerprint())
                child = tracker.start_run(job.name, tags)
                tracker.log_params(child, {**to_dict(job), "source_run": run_id, "split": SPLIT})
                workdir = Path(tmp) / job.job_id
                workdir.mkdir(parents=True, exist_ok=True)
                try:
                    summary, _ = adapt(
                        job, tracker, child, progress, workdir, checkpoint, {"suite": "adapt", "suite_run_id": child}
                    )
                except BaseException:
                    tracker.end_run(child, "FAILED")
                    raise
                tracker.end_run(child)
                results.append((town, child, summary))
    return results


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
