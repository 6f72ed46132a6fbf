"""Training jobs: rollout actors on Ray sample with the current weights; the learner updates and broadcasts."""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import numpy as np

from urbanexp.agents import AGENTS, build_agent, load_agent
from urbanexp.agents.base import index_observations
from urbanexp.pipelines.progress import Progress
from urbanexp.pipelines.validation import EarlyStopping, validate
from urbanexp.pipelines.worker_pool import RESTARTS_METRIC, WorkerPool
from urbanexp.pipelines.workers import RolloutWorker, concat_rollouts
from urbanexp.platform.fingerprint import TAG_OBSERVATIONS, observation_digest
from urbanexp.platform.records import CURRICULUM_LEVEL
from urbanexp.platform.seeding import child_seeds
from urbanexp.platform.tracking import Tracker
from urbanexp.suites.jobs import JobSpec
from urbanexp.suites.resources import resources_of

TAG_STOPPED_EARLY = "urbanexp.stopped_early"  # on a train run that early stopping ended: the step it stopped at

CHECKPOINT = "checkpoint.pt"
PROGRESS = "progress.json"
CHECKPOINT_SHARE = 0.1  # a checkpoint every tenth of the iterations


def remote_workers(job: JobSpec, purpose: str, count: int | None = None, steps_done: int = 0):
    """``count`` (default ``job.workers``) rollout actors; ``steps_done`` of training already run, when resuming."""
    import ray

    actor = ray.remote(num_cpus=resources_of(job).worker_cpus)(RolloutWorker)
    seeds = child_seeds(job.seed, count or job.workers, purpose)
    per_env = steps_done // (job.workers * job.envs_per_worker)
    return [actor.remote(job.scenario, job.agent, job.envs_per_worker, s, per_env) for s in seeds]


def run_train_job(job, tracker, run_id, progress, workdir, resume, upstream, context) -> Path:
    """The train kind's runner (job_actor.Runner): online on the rollout workers, or (an agent that
    ``learns_from_demos``) on a demos dataset: the output of its ``demos_from`` job or the folder ``demos_dir``
    (``upstream``: the driver sends either). An online job that names demonstrations warm-starts from them first
    (``warm_starts_from_demos`` agents)."""
    demos = upstream if upstream is not None else (Path(job.demos_dir) if job.demos_dir else None)
    if AGENTS.get(job.agent.name).learns_from_demos:
        return train_from_demos(job, tracker, run_id, progress, workdir, demos)
    return train(job, tracker, run_id, progress, workdir, resume, demos)


def train(
    job: JobSpec,
    tracker: Tracker,
    run_id: str,
    progress: Progress,
    workdir: Path,
    resume: Path | None = None,
    demos: Path | None = None,
) -> Path:
    """Run ``job`` (kind train) and return the path of its final checkpoint (also logged to the run).

    A checkpoint and ``progress.json`` are logged every CHECKPOINT_SHARE of the iterations; with
    ``resume`` (a folder holding both, from an interrupted run) training goes on from there, with
    fresh episode seeds for the iterations still to come. With ``demos`` (a demonstration dataset) the agent
    warm-starts from it before the first iteration (``Agent.warm_start``, its ``warm_start/*`` losses logged
    with the pass as the step); a resumed run does not repeat it (``Agent.attach_demos`` instead).
    With ``job.policy_lag`` the workers collect each next rollout during the update (one version behind).
    """
    start_iteration, done = 0, 0
    stopper = EarlyStopping(job.validation)
    if resume is not None:
        state = json.loads((resume / PROGRESS).read_text())
        start_iteration, done = state["iteration"] + 1, state["steps"]
        stopper.load_state(state.get("validation", {}))
    pool = WorkerPool(job, "train" if start_iteration == 0 else f"train:{start_iteration}", steps_done=done)
    restarts_before = int(tracker.last_metric(run_id, RESTARTS_METRIC))  # of a resumed run
    observation_space, action_space = pool.run("spaces", [()])[0]
    agent = build_agent(job.agent, observation_space, action_space, seed=child_seeds(job.seed, 1, "agent")[0])
    if resume is not None:
        agent.load_state(load_agent(resume / CHECKPOINT).state())
        progress.message(f"{job.name}: resuming from step {done} (iteration {start_iteration} of {job.iterations})")
    if demos is not None and resume is None:
        _warm_start(agent, job, tracker, run_id, progress, demos)
    elif demos is not None:
        agent.attach_demos(demos)
    steps_per_iteration = job.rollout_steps * job.workers * job.envs_per_worker
    agent.plan_training(job.iterations * steps_per_iteration)
    every = max(1, round(job.iterations * CHECKPOINT_SHARE))
    progress.job_started(job.name, job.iterations * steps_per_iteration, "steps")
    started, done_at_start = time.perf_counter(), done
    batch = None  # with policy_lag, the rollout sent during the last update
    for iteration in range(start_iteration, job.iterations):
        t0 = time.perf_counter()
        results, batch = pool.gather(batch or _sample(pool, agent, job)), None
        t1 = time.perf_counter()
        last = iteration + 1 == job.iterations
        if job.policy_lag and not last:  # the next rollout, collected with these weights while the learner updates
            batch = _sample(pool, agent, job)
        rollout = concat_rollouts([r[0] for r in results])
        if iteration == 0:  # the first observation of the first worker's first env (a resumed run keeps its tag)
            first = index_observations(index_observations(rollout.observations, 0), 0)
            tracker.set_tag(run_id, TAG_OBSERVATIONS, observation_digest(first))
        stats = agent.learn(rollout)
        t2 = time.perf_counter()
        done += rollout.steps
        pool.steps_done = done
        episodes = [e for r in results for e in r[1]]
        metrics = {
            **stats,
            "perf/env_steps_per_s": rollout.steps / (t1 - t0),
            "perf/worker_steps_per_s": float(np.mean([r[2] for r in results])),
            "perf/learn_s": t2 - t1,
            "perf/steps_per_s": rollout.steps / (t2 - t0),
            "charts/iteration": iteration,
            "charts/reward_mean": float(rollout.rewards.mean()),
            RESTARTS_METRIC: restarts_before + pool.restarts,
        }
        if episodes:
            metrics.update(
                {
                    "charts/episode_return": float(np.mean([e.episode_return for e in episodes])),
                    "charts/success_rate": float(np.mean([e.metrics["success"] for e in episodes])),
                    "charts/route_completion": float(np.mean([e.metrics["route_completion"] for e in episodes])),
                    "charts/route_efficiency": float(np.mean([e.metrics["route_efficiency"] for e in episodes])),
                    "charts/episodes": len(episodes),
                }
            )
            levels = [e.context.get(CURRICULUM_LEVEL, -1) for e in episodes]
            if max(levels) >= 0:
                metrics["charts/curriculum_level"] = float(np.mean(levels))
        stop = False
        if stopper.due(done):
            stop = stopper.record(validate(job, pool.actors, agent.get_weights()), done)
            metrics.update(stopper.metrics)
        tracker.log_metrics(run_id, metrics, step=done)
        if stop:
            progress.message(f"{job.name}: stopped early at step {done}: {stopper.note}")
            tracker.set_tag(run_id, TAG_STOPPED_EARLY, str(done))
            break
        if (iteration + 1) % every == 0 and iteration + 1 < job.iterations:
            _checkpoint(agent, tracker, run_id, workdir, iteration, done, stopper.state())
        progress.job_advanced(job.name, done, (done - done_at_start) / (time.perf_counter() - started))
    pool.kill()
    path = _checkpoint(agent, tracker, run_id, workdir, job.iterations - 1, done, stopper.state())
    progress.job_finished(job.name, f"{done} steps")
    return path


def _sample(pool: WorkerPool, agent, job: JobSpec):
    """A rollout of ``job.rollout_steps`` per env from every worker, with the agent's current weights, sent."""
    import ray

    return pool.submit("sample", [(ray.put(agent.get_weights()), job.rollout_steps)] * pool.count)


def _warm_start(agent, job: JobSpec, tracker: Tracker, run_id: str, progress: Progress, demos: Path) -> None:
    """``agent.warm_start`` on ``demos``: each pass's losses at the pass as the step, then the summary and
    ``perf/warm_start_s``."""
    passes = agent.config.warm_start_epochs
    progress.job_started(f"{job.name} (warm start)", passes, "passes")
    started = time.perf_counter()

    def log(metrics: dict[str, float], epoch: int) -> None:
        tracker.log_metrics(run_id, metrics, step=epoch)
        progress.job_advanced(f"{job.name} (warm start)", epoch + 1, (epoch + 1) / (time.perf_counter() - started))

    summary = agent.warm_start(demos, log)
    tracker.log_metrics(run_id, {**summary, "perf/warm_start_s": time.perf_counter() - started}, step=passes)
    progress.job_finished(
        f"{job.name} (warm start)",
        f"{summary['warm_start/episodes_kept']} of {summary['warm_start/episodes']} demonstration episodes cloned",
    )


def train_from_demos(
    job: JobSpec, tracker: Tracker, run_id: str, progress: Progress, workdir: Path, demos: Path
) -> Path:
    """Train an agent that learns from demonstrations (``learns_from_demos``) on the dataset at ``demos``.

    Epochs are the run's steps: each logs the training and validation loss. What the demo filter kept is
    logged (metrics ``demos/episodes``, ``demos/episodes_kept``) and said in the progress. Returns the
    final checkpoint (the best epoch's weights), logged to the run like any training job's.
    """
    from urbanexp.platform.demos import open_demos

    storage = open_demos(demos)
    seed = child_seeds(job.seed, 1, "agent")[0]
    agent = build_agent(job.agent, storage.observation_space, storage.action_space, seed=seed)
    progress.job_started(job.name, agent.config.max_epochs, "epochs")
    started = time.perf_counter()

    def log(metrics: dict[str, float], epoch: int) -> None:
        tracker.log_metrics(run_id, metrics, step=epoch)
        progress.job_advanced(job.name, epoch + 1, (epoch + 1) / (time.perf_counter() - started))

    summary = agent.fit(demos, log)
    progress.message(
        f"{job.name}: demo filter {agent.config.demo_filter!r} kept {summary['demos/episodes_kept']} "
        f"of {summary['demos/episodes']} episodes"
    )
    tracker.log_metrics(run_id, {**summary, "perf/train_s": time.perf_counter() - started}, step=0)
    path = _checkpoint(agent, tracker, run_id, workdir, int(summary["train/epochs_run"]) - 1, 0, {})
    progress.job_finished(job.name, f"best validation loss {summary['train/best_validation_loss']:.4f}")
    return path


def _checkpoint(
    agent, tracker: Tracker, run_id: str, workdir: Path, iteration: int, steps: int, validation: dict
) -> Path:
    """The agent and how far training got, as the run's ``checkpoint/`` artifacts (metrics flushed first,
    so the store holds every step up to the checkpoint). ``progress.json`` goes last and names the
    checkpoint's SHA-256, so a driver killed while writing them leaves a pair that ``checkpoint_is_whole``
    rejects."""
    tracker.flush(run_id)
    path = agent.save(workdir / CHECKPOINT)
    state = {"iteration": iteration, "steps": steps, "validation": validation, "sha256": _sha256(path)}
    (workdir / PROGRESS).write_text(json.dumps(state))
    tracker.log_artifact(run_id, path, "checkpoint")
    tracker.log_artifact(run_id, workdir / PROGRESS, "checkpoint")
    return path


def checkpoint_is_whole(folder: Path) -> bool:
    """Whether ``folder`` holds a checkpoint and the ``progress.json`` written with it (same SHA-256)."""
    try:
        state = json.loads((folder / PROGRESS).read_text())
        return _sha256(folder / CHECKPOINT) == state["sha256"]
    except (OSError, ValueError, KeyError, TypeError):
        return False


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()
