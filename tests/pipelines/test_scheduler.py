"""Jobs placed and run concurrently by Ray: placed whole or not at all, started as soon as what they need is done,
the same numbers at any concurrency, and a learner actor that dies restarted from its job's checkpoint.

One local Ray of 2 CPUs for the module; train jobs ask for one worker (a group of one CPU) unless they say
otherwise, so two fit at once. The actors are killed for real (SIGKILL), as the kernel's OOM killer would.
"""

import os
import signal
import time

import mlflow
import pandas as pd
import pytest
from ray_processes import actor_pids

from urbanexp.pipelines.progress import SilentProgress
from urbanexp.pipelines.run_suite import run_suite
from urbanexp.pipelines.scheduler import LEARNER_RESTARTS_METRIC, MAX_LEARNER_DEATHS, JobsFailedError
from urbanexp.platform.execution import ray_session
from urbanexp.suites.suite import load_suite

TRAIN = "kind: train, agent: {name: ppo-gnn, params: {epochs: 1}}, rollout_steps: 10"
SUITE = f"""
name: concurrent
workers: 1
scenario: {{name: straight-road, params: {{duration: 10.0}}}}
jobs:
  - {{name: short, {TRAIN}, total_steps: 40}}
  - {{name: long, {TRAIN}, total_steps: 1000}}
  - {{name: third, {TRAIN}, total_steps: 40, seed: 3, resources: {{worker_cpus: 2}}}}
  - {{name: eval-short, kind: evaluate, policy_from: short, episodes: 1}}
"""


@pytest.fixture(scope="module")
def ray_up():
    with ray_session(num_cpus=2):  # run_suite joins it
        yield


def load(tmp_path, text=SUITE, name="store"):
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    uri = f"sqlite:///{tmp_path / f'{name}.db'}"
    return load_suite(str(path)), uri


def job_runs(uri) -> dict:
    client = mlflow.tracking.MlflowClient(uri)
    experiment = client.get_experiment_by_name("urbanexp")
    runs = client.search_runs([experiment.experiment_id], "tags.`urbanexp.kind` != 'suite'")
    return {r.data.tags["urbanexp.job"]: r for r in runs}


def histories(uri, run) -> dict:
    client = mlflow.tracking.MlflowClient(uri)
    return {
        key: [(m.step, m.value) for m in sorted(client.get_metric_history(run.info.run_id, key), key=lambda m: m.step)]
        for key in run.data.metrics
        if not key.startswith("perf/")  # wall-clock speeds
    }


def episodes(uri, run, tmp_path) -> pd.DataFrame:
    client = mlflow.tracking.MlflowClient(uri)
    path = client.download_artifacts(run.info.run_id, "episodes.parquet", str(tmp_path))
    frame = pd.read_parquet(path)
    return frame.drop(columns=[c for c in frame.columns if c in ("suite_run_id", "wall_s")])


@pytest.mark.slow
def test_jobs_run_as_soon_as_they_fit_and_give_the_same_numbers_one_at_a_time(tmp_path, ray_up):
    suite, uri = load(tmp_path, name="all")
    run_suite(suite, uri)
    runs = job_runs(uri)
    assert {r.info.status for r in runs.values()} == {"FINISHED"}
    short, long, third, evaluation = (runs[n].info for n in ("short", "long", "third", "eval-short"))
    assert short.start_time < long.end_time and long.start_time < short.end_time  # two groups of one CPU at once
    assert third.start_time >= long.end_time  # its group of 2 CPUs waited to be placed whole, not on short's CPU
    # the evaluation of short's policy ran (its run is written when its episodes are in) while long still trained
    assert short.end_time <= evaluation.start_time < long.end_time

    one_at_a_time, uri_one = load(tmp_path, name="one")
    run_suite(one_at_a_time, uri_one, max_concurrent=1)
    serial = job_runs(uri_one)
    assert serial["long"].info.start_time >= serial["short"].info.end_time  # it did run one at a time
    for name in ("short", "long", "third"):
        assert histories(uri, runs[name]) == histories(uri_one, serial[name]), name
    pd.testing.assert_frame_equal(
        episodes(uri, runs["eval-short"], tmp_path / "a"), episodes(uri_one, serial["eval-short"], tmp_path / "b")
    )


def job_actors() -> list[int]:
    return actor_pids("JobActor")


class KillLearners(SilentProgress):
    """SIGKILLs the job actor of ``once`` when it has passed 20 steps (once), and that of ``always`` each time it
    starts training (which is then the only job actor whose training started)."""

    def __init__(self):
        self.killed, self.messages = [], []

    def job_started(self, job, total, unit):
        if job == "always":
            self._kill_newest()

    def job_advanced(self, job, done, rate):
        if job == "once" and done >= 20 and not any(k[0] == "once" for k in self.killed):
            self._kill_newest("once")

    def _kill_newest(self, job="always"):
        pids = sorted(set(job_actors()) - {k[1] for k in self.killed})
        pid = pids[-1] if job == "always" else pids[0]
        self.killed.append((job, pid))
        os.kill(pid, signal.SIGKILL)

    def message(self, text):
        self.messages.append(text)


LEARNER_FAULTS = f"""
name: learner-faults
workers: 1
scenario: {{name: straight-road, params: {{duration: 10.0}}}}
jobs:
  - {{name: once, {TRAIN}, total_steps: 100}}
  - {{name: always, {TRAIN}, total_steps: 100, seed: 5}}
  - {{name: eval-always, kind: evaluate, policy_from: always, episodes: 1}}
  - {{name: eval-once, kind: evaluate, policy_from: once, episodes: 1}}
"""


@pytest.mark.slow
def test_a_dead_learner_restarts_from_its_checkpoint_and_one_that_keeps_dying_fails_alone(tmp_path, ray_up):
    suite, uri = load(tmp_path, LEARNER_FAULTS)
    progress = KillLearners()
    with pytest.raises(JobsFailedError, match=f"died {MAX_LEARNER_DEATHS} times in a row"):
        run_suite(suite, uri, progress=progress, max_concurrent=1)  # once first, then always: one actor at a time
    runs = job_runs(uri)
    assert runs["once"].info.status == "FINISHED" and runs["eval-once"].info.status == "FINISHED"
    assert runs["always"].info.status == "FAILED" and "eval-always" not in runs  # left out: its policy failed
    assert runs["once"].data.metrics[LEARNER_RESTARTS_METRIC] == 1
    steps = [s for s, _ in histories(uri, runs["once"])["losses/loss_critic"]]
    assert steps == list(range(10, 110, 10))  # every step once: resumed from a checkpoint, nothing doubled
    assert any("once: its actor died" in m and "restarted from its checkpoint at step" in m for m in progress.messages)
    assert [k[0] for k in progress.killed] == ["once"] + ["always"] * MAX_LEARNER_DEATHS


class StopWhenBothTrained(SilentProgress):
    """Interrupts the driver (as Ctrl-C would) once both train jobs have passed a checkpoint."""

    def __init__(self, armed=True):
        self.done, self.messages, self.armed = {}, [], armed

    def job_advanced(self, job, done, rate):
        self.done[job] = done
        if self.armed and min(self.done.get("short", 0), self.done.get("long", 0)) >= 30:
            raise KeyboardInterrupt

    def message(self, text):
        self.messages.append(text)


# 300 steps each, interrupted once both are 30 in: with 100 the first job placed finished before the second
# reached 30 on a loaded CI machine (its actor started a few seconds later), and the test had one job in flight.
TWO_STEPS = 300
TWO = f"""
name: two-in-flight
workers: 1
scenario: {{name: straight-road, params: {{duration: 10.0}}}}
jobs:
  - {{name: short, {TRAIN}, total_steps: {TWO_STEPS}}}
  - {{name: long, {TRAIN}, total_steps: {TWO_STEPS}, seed: 2}}
"""


@pytest.mark.slow
def test_a_driver_stopped_with_two_jobs_in_flight_resumes_both(tmp_path, ray_up):
    suite, uri = load(tmp_path, TWO)
    with pytest.raises(KeyboardInterrupt):
        run_suite(suite, uri, progress=StopWhenBothTrained())
    assert {r.info.status for r in job_runs(uri).values()} == {"KILLED"}
    progress = StopWhenBothTrained(armed=False)
    run_suite(suite, uri, progress=progress)
    runs = job_runs(uri)
    assert len(runs) == 2 and {r.info.status for r in runs.values()} == {"FINISHED"}  # the same two runs
    assert sum("resuming run" in m for m in progress.messages) == 2
    for run in runs.values():
        steps = [s for s, _ in histories(uri, run)["losses/loss_critic"]]
        assert steps == list(range(10, TWO_STEPS + 10, 10))  # nothing logged twice


LAG = f"""
name: lag
workers: 1
scenario: {{name: straight-road, params: {{duration: 10.0}}}}
jobs:
  - {{name: in-series, {TRAIN}, total_steps: 60}}
  - {{name: lagged, {TRAIN}, total_steps: 60, policy_lag: 1}}
"""


@pytest.mark.slow
def test_a_policy_lag_collects_each_next_rollout_with_the_weights_before_the_update(tmp_path, ray_up):
    suite, uri = load(tmp_path, LAG)
    assert suite.jobs[0].job_id != suite.jobs[1].job_id and "policy_lag" not in suite.jobs[0].identity()
    run_suite(suite, uri)
    runs = job_runs(uri)
    series, lagged = histories(uri, runs["in-series"]), histories(uri, runs["lagged"])
    assert [s for s, _ in lagged["losses/loss_critic"]] == list(range(10, 70, 10))  # every update, as many steps
    assert lagged["losses/loss_critic"][0] == series["losses/loss_critic"][0]  # the first rollout: the same weights
    assert lagged["losses/loss_critic"][1] != series["losses/loss_critic"][1]  # the second: one version behind


ORDER = f"""
name: order
workers: 1
envs_per_worker: 1
scenario: {{name: straight-road, params: {{duration: 10.0}}}}
jobs:
  - {{name: a, {TRAIN}, total_steps: 1500}}
  - {{name: b, {TRAIN}, total_steps: 20, seed: 1}}
  - {{name: c, {TRAIN}, total_steps: 20, seed: 2}}
  - {{name: eval-b, kind: evaluate, policy_from: b, episodes: 6}}
"""


class Timeline(SilentProgress):
    """When the driver starts each evaluation (its chunks submitted)."""

    def __init__(self):
        self.started = {}

    def job_started(self, job, total, unit):
        if job.startswith("eval"):
            self.started[job] = time.time() * 1000


@pytest.mark.slow
def test_a_cpu_freed_goes_to_the_first_ready_job_in_suite_order(tmp_path, ray_up):
    """Two CPUs: a and b train, c waits for a CPU. When b ends, both c and b's evaluation (six one-CPU chunks) are
    ready: c, earlier in the suite, gets the CPU, as the plan models it, and the evaluation starts on the CPU c
    frees while a still trains, instead of its chunks queueing in Ray ahead of c's group."""
    suite, uri = load(tmp_path, ORDER)
    timeline = Timeline()
    run_suite(suite, uri, progress=timeline)
    runs = {name: run.info for name, run in job_runs(uri).items()}
    assert {r.status for r in runs.values()} == {"FINISHED"}
    assert runs["b"].end_time <= runs["c"].start_time < timeline.started["eval-b"]
    assert runs["c"].end_time <= timeline.started["eval-b"] < runs["a"].end_time
