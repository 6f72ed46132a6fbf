"""An interrupted training job resumes from its last checkpoint when the suite is run again."""

import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import mlflow
import pytest

from urbanexp.pipelines.progress import SilentProgress
from urbanexp.pipelines.run_suite import run_suite
from urbanexp.suites.suite import load_suite

# 20 iterations of 10 steps, a checkpoint every second one (steps 20, 40, ...); the learning rate falls linearly
# over the 200 steps.
SUITE = """
name: resume
workers: 1
scenario: {name: straight-road}
jobs:
  - {name: train, kind: train, agent: {name: ppo-gnn, params: {epochs: 1, learning_rate_schedule: linear}},
     total_steps: 200, rollout_steps: 10}
  - {name: eval, kind: evaluate, policy_from: train, episodes: 1}
"""


class StopAfter(SilentProgress):
    """Interrupts the run (as Ctrl-C would) once training has reached ``steps``."""

    def __init__(self, steps):
        self.steps = steps
        self.messages = []

    def job_advanced(self, job, done, rate):
        if job == "train" and done >= self.steps:
            raise KeyboardInterrupt

    def message(self, text):
        self.messages.append(text)


@pytest.mark.slow
def test_an_interrupted_training_resumes_where_it_stopped(tmp_path):
    path = tmp_path / "suite.yaml"
    path.write_text(SUITE)
    suite = load_suite(str(path))
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    with pytest.raises(KeyboardInterrupt):
        run_suite(suite, uri, progress=StopAfter(70))  # three iterations after a checkpoint
    mlflow.set_tracking_uri(uri)
    runs = mlflow.search_runs(experiment_names=["urbanexp"])
    train = runs[runs["tags.urbanexp.job"] == "train"]
    assert list(train["status"]) == ["KILLED"]

    progress = StopAfter(10**9)
    result = run_suite(suite, uri, progress=progress)
    assert any("resuming from step 60 (iteration 6 of 20)" in m for m in progress.messages)
    runs = mlflow.search_runs(experiment_names=["urbanexp"])
    train = runs[runs["tags.urbanexp.job"] == "train"]
    assert list(train["status"]) == ["FINISHED"]  # the same run, finished, not a second one
    client = mlflow.tracking.MlflowClient(uri)
    steps = [m.step for m in client.get_metric_history(train.iloc[0]["run_id"], "losses/loss_critic")]
    assert steps == list(range(10, 210, 10))  # step 70, logged before the stop, is not there twice
    rates = {m.step: m.value for m in client.get_metric_history(train.iloc[0]["run_id"], "charts/learning_rate")}
    # each update's rate from the steps learned before it, across the resume too (the schedule is checkpointed)
    assert rates == pytest.approx({step: 3e-4 * (1 - (step - 10) / 200) for step in steps})
    assert set(runs[runs["tags.mlflow.parentRunId"] == result.run_id]["status"]) == {"FINISHED"}


REPO_ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_sigterm_stops_a_suite_like_ctrl_c_and_a_rerun_resumes_it(tmp_path):
    path = tmp_path / "suite.yaml"
    path.write_text(SUITE)
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    command = [sys.executable, "-m", "urbanexp.cli", "run-suite", str(path), "--tracking-uri", uri, "--no-report"]
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}  # the subprocess imports this checkout
    with open(tmp_path / "out.txt", "w") as out:
        suite = subprocess.Popen(command, cwd=tmp_path, env=env, stdout=out, stderr=subprocess.STDOUT, text=True)
        deadline = time.monotonic() + 240
        while not list(tmp_path.glob("mlartifacts/**/checkpoint/progress.json")):  # training has begun
            assert suite.poll() is None, (tmp_path / "out.txt").read_text()
            assert time.monotonic() < deadline, "no checkpoint within 240 s"
            time.sleep(0.05)
        suite.send_signal(signal.SIGTERM)
        suite.wait(timeout=120)
    output = (tmp_path / "out.txt").read_text()
    assert suite.returncode == 143, output
    hints = [line for line in output.splitlines() if "again to resume" in line]
    # the hint names the store it was given (and --no-report), so that running it resumes this run
    assert hints == [
        f"terminated: run `urbanexp run-suite {path} --tracking-uri {uri} --no-report` again to resume "
        "(finished jobs are skipped, training goes on from its last checkpoint)"
    ]
    hinted = shlex.split(hints[0].split("`")[1])
    mlflow.set_tracking_uri(uri)
    runs = mlflow.search_runs(experiment_names=["urbanexp"])
    assert sorted(runs["tags.mlflow.runName"]) == ["suite:resume", "train"]  # stopped before the evaluation
    assert set(runs["status"]) == {"KILLED"}

    again = subprocess.run(  # the hinted command, as a user would paste it
        [sys.executable, "-m", "urbanexp.cli", *hinted[1:]],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert again.returncode == 0, again.stdout + again.stderr
    assert "resuming from step" in again.stderr
    runs = mlflow.search_runs(experiment_names=["urbanexp"])
    assert sorted(runs["tags.mlflow.runName"]) == ["eval", "suite:resume", "train"]  # the same train run
    assert set(runs["status"]) == {"FINISHED"}
    train_id = runs[runs["tags.urbanexp.job"] == "train"].iloc[0]["run_id"]
    steps = [m.step for m in mlflow.tracking.MlflowClient(uri).get_metric_history(train_id, "losses/loss_critic")]
    assert steps == list(range(10, 210, 10))
