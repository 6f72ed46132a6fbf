"""A tracking server killed mid-suite: the driver says so within seconds, waits a bounded time, stops with one line
and exit code 1; once the server is back, the same command resumes and nothing is logged twice."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient
from test_cluster import BIN, LOOPBACK_ENV, free_port, server_answers, stop, wait_for  # tests/, beside this file

from urbanexp.platform.tracking import EXPERIMENT, TAG_JOB, child_runs

SUITE = """
name: server-faults
workers: 1
envs_per_worker: 1
scenario: {name: straight-road}
jobs:
  - {name: train, kind: train, agent: {name: ppo-gnn, params: {epochs: 1}}, total_steps: 1280, rollout_steps: 32}
"""
WAIT_S = 10  # URBANEXP_SERVER_WAIT_S for the driver: the shipped 60 s, shortened


def start_server(root: Path, port: int) -> subprocess.Popen:
    server = subprocess.Popen(
        [BIN / "mlflow", "server", "--host", "127.0.0.1", "--port", str(port), "--workers", "1",
         "--backend-store-uri", f"sqlite:///{root / 'mlflow.db'}",
         "--artifacts-destination", (root / "artifacts").as_uri(), "--serve-artifacts"],
        stdout=(root / "mlflow.log").open("a"), stderr=subprocess.STDOUT, start_new_session=True,
        env={**os.environ, **LOOPBACK_ENV},
    )  # fmt: skip
    wait_for(lambda: server_answers(f"http://127.0.0.1:{port}"), 180, "mlflow server", root / "mlflow.log")
    return server


def train_steps(uri: str) -> list[int]:
    """The steps the training run logged its iteration metric at ([] before it has one)."""
    client = MlflowClient(uri)
    experiment = client.get_experiment_by_name(EXPERIMENT)
    if experiment is None:
        return []
    for run in client.search_runs([experiment.experiment_id]):
        if run.data.tags.get(TAG_JOB) == "train":
            return [m.step for m in client.get_metric_history(run.info.run_id, "charts/iteration")]
    return []


@pytest.mark.slow
def test_a_server_killed_mid_suite_stops_the_driver_in_one_line_and_a_rerun_resumes(tmp_path):
    root = tmp_path
    (root / "suite.yaml").write_text(SUITE)
    port = free_port()
    uri = f"http://127.0.0.1:{port}"
    env = {**os.environ, **LOOPBACK_ENV, "URBANEXP_SERVER_WAIT_S": str(WAIT_S)}
    command = [sys.executable, "-m", "urbanexp.cli", "run-suite", "suite.yaml", "--tracking-uri", uri, "--no-report"]
    server = start_server(root, port)
    try:
        driver = subprocess.Popen(command, cwd=root, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        wait_for(lambda: len(train_steps(uri)) >= 2, 240, "the training job's metrics", root / "mlflow.log")
        os.killpg(server.pid, signal.SIGKILL)
        server.wait(10)
        killed_at = time.monotonic()
        _, stderr = driver.communicate(timeout=WAIT_S + 90)
        took = time.monotonic() - killed_at
        assert driver.returncode == 1, stderr[-3000:]
        assert "Traceback" not in stderr, stderr[-3000:]
        lines = stderr.strip().splitlines()
        assert lines[-1].startswith(f"error: the tracking server {uri} stopped answering"), lines[-3:]
        assert f"the tracking server {uri} does not answer" in stderr  # said while it waited
        assert took < WAIT_S + 60, took  # the requests' own bound (5 s, one retry) plus the wait

        server = start_server(root, port)
        rerun = subprocess.run(command, cwd=root, env=env, capture_output=True, text=True, timeout=600)
        assert rerun.returncode == 0, rerun.stderr[-3000:]
        steps = train_steps(uri)
        assert steps == sorted(set(steps)), steps  # each step once, in order
        assert steps == list(range(32, 1280 + 1, 32))  # every iteration logged, none twice, none lost
        client = MlflowClient(uri)
        experiment = client.get_experiment_by_name(EXPERIMENT).experiment_id
        suite_run = client.search_runs([experiment], "tags.`urbanexp.kind` = 'suite'")[0]
        assert all(
            r.info.status in ("FINISHED", "KILLED") for r in child_runs(client, experiment, suite_run.info.run_id)
        )
    finally:
        stop(server)
