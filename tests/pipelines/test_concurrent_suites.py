"""Suites started at the same moment on a new sqlite store all finish (MLflow's schema creation is serialized)."""

import os
import subprocess
import sys
from pathlib import Path

import mlflow
import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]

# The smallest train-and-evaluate suite; the seed tells the three apart (three suite runs, not one).
SUITE = """
name: concurrent-{seed}
seed: {seed}
workers: 1
scenario: {{name: straight-road}}
jobs:
  - {{name: train, kind: train, agent: {{name: ppo-gnn, params: {{epochs: 1}}}}, total_steps: 20, rollout_steps: 10}}
  - {{name: eval, kind: evaluate, policy_from: train, episodes: 1}}
"""


@pytest.mark.slow
def test_three_suites_started_at_once_on_an_empty_folder_all_finish(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    drivers = []
    for seed in range(3):
        path = tmp_path / f"suite-{seed}.yaml"
        path.write_text(SUITE.format(seed=seed))
        command = [sys.executable, "-m", "urbanexp.cli", "run-suite", str(path), "--tracking-uri", uri]
        # One builds its report while the others run; the others leave theirs to `urbanexp report`.
        command += ["--report-dir", str(tmp_path / f"report-{seed}")] if seed == 0 else ["--no-report"]
        out = subprocess.PIPE
        drivers.append(subprocess.Popen(command, cwd=tmp_path, env=env, stdout=out, stderr=subprocess.STDOUT))
    outputs = [d.communicate(timeout=400)[0].decode(errors="replace") for d in drivers]
    assert [d.returncode for d in drivers] == [0, 0, 0], "\n\n".join(outputs)
    mlflow.set_tracking_uri(uri)
    runs = mlflow.search_runs(experiment_names=["urbanexp"])
    assert len(runs) == 9 and set(runs["status"]) == {"FINISHED"}
