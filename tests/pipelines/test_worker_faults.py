"""A rollout worker that dies is replaced and its rollout run again; one that keeps dying stops the job in one line.

The workers are killed for real (SIGKILL to the actor's process), as the kernel's OOM killer would.
"""

import os
import signal
import threading
import time

import mlflow
import pytest
from ray_processes import actor_pids

from urbanexp.pipelines.progress import SilentProgress
from urbanexp.pipelines.run_suite import run_suite
from urbanexp.pipelines.scheduler import JobsFailedError
from urbanexp.pipelines.worker_pool import MAX_FAILURES_IN_A_ROW, RESTARTS_METRIC
from urbanexp.platform.execution import ray_session
from urbanexp.suites.suite import load_suite

# 20 iterations of 2 workers x 10 steps: long enough that the driver sees step 40 while training goes on.
SUITE = """
name: worker-faults
workers: 2
scenario: {name: straight-road}
jobs:
  - {name: train, kind: train, agent: {name: ppo-gnn, params: {epochs: 1}}, total_steps: 400, rollout_steps: 10}
"""


@pytest.fixture(scope="module")
def ray_up():
    with ray_session(num_cpus=2):  # one local Ray for the module; run_suite joins it
        yield


def rollout_workers() -> list[int]:
    return actor_pids("RolloutWorker")


class KillOneWorker(SilentProgress):
    """SIGKILLs one rollout worker once training has passed ``steps``."""

    def __init__(self, steps):
        self.steps, self.killed = steps, []

    def job_advanced(self, job, done, rate):
        if done >= self.steps and not self.killed:
            self.killed = rollout_workers()[:1]
            os.kill(self.killed[0], signal.SIGKILL)


def store(tmp_path):
    path = tmp_path / "suite.yaml"
    path.write_text(SUITE)
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    mlflow.set_tracking_uri(uri)
    return load_suite(str(path)), uri


@pytest.mark.slow
def test_a_killed_worker_is_replaced_and_the_job_completes(tmp_path, ray_up):
    suite, uri = store(tmp_path)
    progress = KillOneWorker(steps=40)
    run_suite(suite, uri, progress=progress)
    assert len(progress.killed) == 1
    train = mlflow.search_runs(experiment_names=["urbanexp"], filter_string="tags.`urbanexp.job` = 'train'")
    assert list(train["status"]) == ["FINISHED"]
    client = mlflow.tracking.MlflowClient(uri)
    run_id = train.iloc[0]["run_id"]
    assert [m.step for m in client.get_metric_history(run_id, "charts/iteration")] == list(range(20, 420, 20))
    restarts = client.get_metric_history(run_id, RESTARTS_METRIC)
    assert restarts[-1].value == 1.0  # counted
    assert restarts[0].value == 0.0


@pytest.mark.slow
def test_a_worker_that_keeps_dying_fails_the_job_in_one_line(tmp_path, ray_up):
    suite, uri = store(tmp_path)
    stop = threading.Event()

    def kill_every_worker():
        while not stop.is_set():
            for pid in rollout_workers():
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            time.sleep(0.05)

    killer = threading.Thread(target=kill_every_worker, daemon=True)
    killer.start()
    try:
        with pytest.raises(JobsFailedError) as info:  # the job failed; a suite's other jobs would have gone on
            run_suite(suite, uri)
    finally:
        stop.set()
        killer.join()
    message = str(info.value)
    assert "\n" not in message and f"died {MAX_FAILURES_IN_A_ROW} times in a row" in message, message
    assert info.value.exit_code == 1
    train = mlflow.search_runs(experiment_names=["urbanexp"], filter_string="tags.`urbanexp.job` = 'train'")
    assert list(train["status"]) == ["FAILED"]
