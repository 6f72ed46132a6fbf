"""``urbanexp run-suite --plan``: what each job costs in env steps and passes over demonstrations, and when it
runs here and on an N-CPU (and G-GPU) Ray cluster as the scheduler places it (suites/schedule_model.py),
from measured speeds: the wall time, the critical path and how busy the CPUs are. Nothing runs and nothing is
written. ``waves`` is the job graph level by level (what could run together)."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from urbanexp.agents import AGENTS
from urbanexp.envs import ScenarioSpec
from urbanexp.platform.config import from_dict
from urbanexp.platform.demos import episode_summaries
from urbanexp.platform.errors import ConfigError
from urbanexp.suites.jobs import JobSpec
from urbanexp.suites.kinds import runs_alone
from urbanexp.suites.resources import learner_threads, resources_of, total
from urbanexp.suites.schedule_model import Schedule, simulate

# Measured on the 2-core development machine (shared, load about 3) on 2026-12-15; per CPU where it says so.
# Training: ppo-gnn, 2 workers x 2 envs, 256-step rollouts, 10 epochs of 64 (quick's train job: 61,440 steps
# in 351 s with the Nature-DQN camera encoder), of which the learner took LEARNER_SHARE (bench/train_speed.py,
# 2026-12-20: 0.44 at 2 threads). Rollouts and learning run in series (no policy lag): a job's time per step
# is the learner's (fixed) plus the rollouts' over its workers, so more workers approach the learner's bound.
TRAIN_STEPS_PER_S = 175.0  # [env steps/s] with 2 workers
TRAIN_REFERENCE_WORKERS = 2
LEARNER_SHARE = 0.44
LEARN_S_PER_STEP = LEARNER_SHARE / TRAIN_STEPS_PER_S  # [s] per env step, on 2 threads
# The rollouts since the compiled loops (envs/kernels/): bench/train_speed.py with them on and off, 2026-12-22 on a
# quiet AMD EPYC, rollout time per env step (1 - learn_share) / steps/s: 0.56 / 127.8 off, 0.487 / 134.3 on; after
# the commands as one compiled call (session 13, two runs of the same command the same evening): 0.468 / 130.3 and
# 0.468 / 147.9, taken as their mean.
ROLLOUT_SPEEDUP = (0.56 / 127.8) / ((0.468 / 130.3 + 0.468 / 147.9) / 2)
# [s] per env step, 1 worker
ROLLOUT_S_PER_STEP = (1 - LEARNER_SHARE) / TRAIN_STEPS_PER_S * TRAIN_REFERENCE_WORKERS / ROLLOUT_SPEEDUP
# The learner at one torch thread against two (bench/onednn_isa.py, 2026-12-21: 6.25 s against 3.68 s per update);
# more threads than two are not measured and are taken as two.
ONE_THREAD_LEARNER_SLOWDOWN = 6.25 / 3.68
GPU_LEARN_S_PER_STEP: float | None = None  # not measured (no GPU here): a GPU learner is planned at the CPU figure
# Evaluation: env steps per second per CPU (two envs in lockstep, one agent), town-grid with 1.5 vehicles/km.
# Anchored at ppo-gnn's torch figure of 96 and scaled by one run's ratios (bench/sim_speed.py worker table,
# 2 envs, 300 steps x 2, 2026-12-22 04:06 on a quiet AMD EPYC): ppo-gnn acts through onnxruntime on the
# vector core in evaluation tasks, 159.8 against torch on the fast core's 126.7 env steps/s (1.26x); astar
# on the vector core 185.4 (1.46x). random's 170 is an older measurement that run does not repeat. Then the compiled
# loops (envs/kernels/; bench/sim_speed.py and the same A* run with them on and off, 2 envs, 2026-12-22 11:07-11:24,
# quiet AMD EPYC): ppo-gnn 259.0 against 172.3, astar 289.7 against 176.2. Then the per-vehicle Python of the same
# afternoon (docs/simulation.md; bench/sim_speed.py's worker table, 2 envs, 15:09 against 11:07): ppo-gnn 288.7
# against 259.0, astar 315.3 against 297.3. Then the commands as one compiled call and the regulation's conflict
# test compiled (the same table, 2026-12-22 16:59 against 15:09): ppo-gnn 354.6 against 288.7, astar 406.2 against
# 315.3.
EVAL_STEPS_PER_S = {
    "ppo-gnn": 96.0 * 159.8 / 126.7 * 259.0 / 172.3 * 288.7 / 259.0 * 354.6 / 288.7,
    "astar": 96.0 * 185.4 / 126.7 * 289.7 / 176.2 * 315.3 / 297.3 * 406.2 / 315.3,
    "random": 170.0,
}
EVAL_STEPS_PER_S_DEFAULT = 96.0  # for agents not measured: as fast as ppo-gnn acting through torch was
# The mean episode length as a share of the time limit (episodes end early at the goal or a failure).
EPISODE_SHARE = {"random": 0.15}
EPISODE_SHARE_DEFAULT = 0.7
# Fitting to demonstrations (a warm start's passes, an offline agent's epochs): seconds per pass per step of
# the demonstrations (all their episodes: the filters that keep fewer are in the figure). ppo-gnn: its warm
# start, 10 passes over 120 A* episodes (29,412 steps; the actor on the 83 kept, the critic on all) in
# 132-146 s on 2026-12-17. bc and resnet-sl: the baselines suite's fits to 100 A* episodes (25,039 steps) on
# 2026-12-21, beside one evaluation task: bc 23 epochs in 262 s, resnet-sl 5 in 163 s (at that suite's width 16,
# one block a stage: its ResNet-18 default costs more). The 2026-12-15 figures (bc 1.6e-4, resnet-sl 6.7e-4) were
# from before the Nature-DQN camera encoder and the larger observation; they put bc's fit at a third of what it
# took. Agents not measured are taken as ppo-gnn.
FIT_S_PER_STEP_PASS = {"ppo-gnn": 4.7e-4, "bc": 4.6e-4, "resnet-sl": 1.3e-3}
# The same machine's speed drifts from day to day (load, other tenants): the quick suite took 704 s on 2026-12-15
# and 1,580 s on 2026-12-17 (docs/learning.md), so the estimate here also gives this factor times its own.
SLOW_DAY_FACTOR = 2.2
JOB_OVERHEAD_S = 1.0  # [s] per job in the driver: its MLflow run, params and artifacts
ACTOR_START_S = 10.0  # [s] per train job: its actors import torch and build their envs


def waves(jobs: Iterable[JobSpec]) -> list[list[JobSpec]]:
    """The jobs in the order they run: a job that runs alone (train, adapt, demos) runs as soon as all it needs
    has finished (the first such in suite order); when none is ready, every ready evaluation runs at once."""
    remaining, done, out = list(jobs), set(), []
    while remaining:
        ready = [j for j in remaining if all(n in done for n in j.needs)]
        if not ready:  # needs name earlier jobs only (suite.resolve_suite), so this is a bug, not a user error
            raise ConfigError(f"jobs {', '.join(j.name for j in remaining)} wait on each other")
        alone = [j for j in ready if runs_alone(j)]
        wave = alone[:1] or ready
        out.append(wave)
        done.update(j.name for j in wave)
        remaining = [j for j in remaining if j.name not in done]
    return out


@dataclass(frozen=True)
class JobCost:
    steps: int  # env steps, at most (training: its budget, 0 offline; evaluation: episodes x the time limit)
    expected_steps: int  # evaluation: with episodes ending early on average (EPISODE_SHARE)
    cpu_seconds: float  # evaluation: CPU-seconds of episodes; training: wall seconds with its workers, fit included


def max_episode_steps(scenario: ScenarioSpec) -> int:
    config = scenario.resolve()
    return int(config.duration * config.policy_frequency)


def fit_passes(job: JobSpec) -> int | None:
    """Passes over its demonstrations a train job makes: an offline agent's ``max_epochs`` (at most: its early
    stopping may end it sooner), a warm start's ``warm_start_epochs``; 0 when it names none, None when its
    agent (a plugin) has no such field."""
    if job.kind != "train" or not (job.demos_from or job.demos_dir):
        return 0
    cls = AGENTS.get(job.agent.name)
    config = from_dict(cls.config_class, job.agent.params, f"agent {job.agent.name}")
    passes = getattr(config, "max_epochs" if cls.learns_from_demos else "warm_start_epochs", None)
    return None if passes is None else int(passes)


def demo_steps(jobs: Iterable[JobSpec]) -> dict[str, int | None]:
    """Per train job that names demonstrations, their expected steps: its demos job's (``expected_steps``), or
    those of the dataset at its ``demos_dir``; None when that folder holds none yet."""
    by_name = {j.name: j for j in jobs}
    out: dict[str, int | None] = {}
    for job in by_name.values():
        if job.demos_from in by_name:
            out[job.name] = job_cost(by_name[job.demos_from], 1).expected_steps
        elif job.demos_dir:
            try:
                out[job.name] = sum(e["steps"] for e in episode_summaries(job.demos_dir))
            except ConfigError:  # not collected yet
                out[job.name] = None
    return out


def job_cost(job: JobSpec, cpus: int, fit_steps: int | None = 0) -> JobCost:
    """``fit_steps``: the steps of the demonstrations a train job fits to (``demo_steps``; None or 0: none)."""
    per = FIT_S_PER_STEP_PASS.get(job.agent.name, FIT_S_PER_STEP_PASS["ppo-gnn"])
    fit_s = (fit_passes(job) or 0) * (fit_steps or 0) * per
    if job.kind == "train" and not job.total_steps:  # offline: only its fitting
        return JobCost(0, 0, fit_s)
    if job.kind == "train":
        steps = job.total_steps
        seconds = steps * train_s_per_step(job) + ACTOR_START_S + fit_s
        v = job.validation
        if v:  # validations at most every ``every`` steps, on the training actors
            episodes = (steps // v.every) * v.episodes * len(v.scenarios)
            per = max(max_episode_steps(s) for s in v.scenarios.values()) * EPISODE_SHARE_DEFAULT
            seconds += episodes * per / (EVAL_STEPS_PER_S_DEFAULT * job.workers)
            steps += int(episodes * per)
        return JobCost(steps, steps, seconds)
    name = job.agent.name
    # evaluate and demos: the episodes; adapt: its episodes before and after, and its new-town budget
    steps = job.episodes * max_episode_steps(job.scenario) * (2 if job.kind == "adapt" else 1)
    steps += int(job.adapt.get("budget", 0))
    expected = int(steps * EPISODE_SHARE.get(name, EPISODE_SHARE_DEFAULT))
    return JobCost(steps, expected, expected / EVAL_STEPS_PER_S.get(name, EVAL_STEPS_PER_S_DEFAULT))


def train_s_per_step(job: JobSpec) -> float:
    """Wall seconds per env step of an online train job: its learner's, then its rollouts over its workers; with
    ``policy_lag`` and a learner on resources of its own, the slower of the two (they overlap). Not measured:
    the model's guess from the two measured parts."""
    if resources_of(job).learner_gpus > 0 and GPU_LEARN_S_PER_STEP is not None:
        learn = GPU_LEARN_S_PER_STEP
    else:
        learn = LEARN_S_PER_STEP * (ONE_THREAD_LEARNER_SLOWDOWN if learner_threads(job) == 1 else 1.0)
    rollouts = ROLLOUT_S_PER_STEP / job.workers
    if job.policy_lag and resources_of(job).learner_bundle:  # rollouts during updates, on CPUs of their own
        return max(learn, rollouts)
    return learn + rollouts


def plan_schedule(jobs: list[JobSpec], cpus: int, gpus: int = 0) -> Schedule:
    """When each job runs on ``cpus`` CPUs and ``gpus`` GPUs. A local Ray declares at least the largest job's CPUs
    (run_suite), so there the schedule is made for those and its times stretched by the real cores' share."""
    fit_steps = demo_steps(jobs)
    largest = max((total(j).get("CPU", 1.0) for j in jobs if runs_alone(j)), default=1.0)
    declared = max(float(cpus), largest)
    stretch = declared / cpus

    def seconds(job: JobSpec) -> float:
        return (job_cost(job, cpus, fit_steps.get(job.name)).cpu_seconds + JOB_OVERHEAD_S) * stretch

    def chunks(job: JobSpec) -> int:
        return max(1, -(-job.episodes // job.envs_per_worker))

    return simulate(jobs, declared, gpus, seconds, chunks)


def planned_seconds(jobs: list[JobSpec], cpus: int, gpus: int = 0) -> float:
    """The plan's estimate of the suite's wall time on ``cpus`` CPUs (and ``gpus`` GPUs)."""
    return plan_schedule(jobs, cpus, gpus).seconds


def run_estimate(jobs: list[JobSpec], cpus: int) -> float:
    """The estimate run-suite shows beside its progress: here, with the GPUs its jobs ask for (whether the cluster
    has them is run_suite's check, not the plan's)."""
    gpus = max((total(j).get("GPU", 0.0) for j in jobs if runs_alone(j)), default=0.0)
    return planned_seconds(jobs, cpus, math.ceil(gpus))


def progress_units(jobs: list[JobSpec]) -> set[str]:
    """The names the progress hooks report a suite under: each job that runs alone by its name, the evaluations
    by their suite-file job (``group``), as run_suite reports them."""
    return {j.name if runs_alone(j) else j.group for j in jobs}


def clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def _alone_work(job: JobSpec, steps: int, fit_steps: int | None) -> str:
    """What a job that runs alone does, as in "71,680 env steps"; after a warm start "5 passes over ~25,200
    demonstration steps, then 71,680 env steps"; an offline fit "up to 20 passes over ~6,300 demonstration steps"."""
    passes = fit_passes(job)
    fit = []
    if passes != 0:
        count = f"{passes} passes" if passes is not None else "passes (how many: its agent does not say)"
        over = (
            f"~{fit_steps:,} demonstration steps" if fit_steps is not None else f"{job.demos_dir} (not collected yet)"
        )
        fit = [f"{'' if job.total_steps else 'up to '}{count} over {over}"]
    return ", then ".join(fit + ([f"{steps:,} env steps"] if steps or not fit else []))


def format_plan(suite, here: int, cluster: int, gpus: int = 0) -> str:
    """One line per suite-file job (its resolved jobs together) with its steps and when it runs on a
    ``cluster``-CPU (``gpus``-GPU) Ray cluster; then the critical path, the CPUs' use and the wall times."""
    lines = [f"suite {suite.name}: {len(suite.jobs)} jobs from {suite.source}"]
    for m in suite.missing:
        lines.append(f"  missing: {m.job} ({m.stage}): {m.reason}")
    jobs = list(suite.jobs)
    fit_steps = demo_steps(jobs)
    theirs = plan_schedule(jobs, cluster, gpus)
    asking = [j.name for j in jobs if runs_alone(j) and total(j).get("GPU", 0.0) > 0]
    mine = None if asking else plan_schedule(jobs, here)  # this machine has no GPU
    when = {s.job.name: s for s in theirs.slots}
    groups: dict[str, list[JobSpec]] = {}
    for job in jobs:
        groups.setdefault(job.group or job.name, []).append(job)
    lines.append(f"jobs, with when they run on {cluster} CPUs{f' and {gpus} GPUs' if gpus else ''} (start-end):")
    for group, members in groups.items():
        costs = [job_cost(j, here, fit_steps.get(j.name)) for j in members]
        needs = sorted({n for j in members for n in j.needs})
        what = (
            _alone_work(members[0], sum(c.steps for c in costs), fit_steps.get(members[0].name))
            if runs_alone(members[0])
            else f"{sum(j.episodes for j in members):,} episodes, <= {sum(c.steps for c in costs):,} steps "
            f"(~{sum(c.expected_steps for c in costs):,})"
        )
        n = len(members)
        count = f"{n} job{'s' if n > 1 else ''}, " if n > 1 or members[0].name != group else ""
        after = f"; after {', '.join(needs[:4])}{' ...' if len(needs) > 4 else ''}" if needs else ""
        start = min(when[j.name].start for j in members)
        end = max(when[j.name].end for j in members)
        lines.append(f"  {group} [{members[0].stage}]: {count}{what}{after} ({clock(start)}-{clock(end)})")
    path = theirs.critical_path()
    lines.append(f"critical path on {cluster} CPUs: {' -> '.join(s.job.name for s in path)} (~{clock(theirs.seconds)})")
    training = theirs.utilisation(lambda j: j.kind == "train")
    lines.append(
        f"CPUs busy on {cluster} CPUs: {theirs.utilisation():.0%} over the run, {training:.0%} while a job trains"
    )
    if any(resources_of(j).learner_gpus > 0 for j in jobs) and GPU_LEARN_S_PER_STEP is None:
        lines.append("GPU learner speed: not measured; its jobs are planned at the CPU learner's speed")
    local = (
        f"~{clock(mine.seconds)} on this machine ({here} CPUs; up to ~{clock(mine.seconds * SLOW_DAY_FACTOR)} on a "
        f"day as slow as the slowest measured, {SLOW_DAY_FACTOR:g}x)"
        if mine is not None
        else f"none on this machine (no GPU; {len(asking)} jobs ask for one, the first {asking[0]})"
    )
    lines.append(
        f"estimated wall time: {local}, "
        f"~{clock(theirs.seconds)} on a {cluster}-CPU Ray cluster{f' with {gpus} GPUs' if gpus else ''} (jobs "
        "placed as their resources fit, rollouts and learning in series; speeds: urbanexp/suites/plan.py)"
    )
    return "\n".join(lines)
