"""An interrupted training job resumes from its last checkpoint when the suite is run again."""

import mlflow
import pytest

from urbanexp.pipelines.progress import SilentProgress
from urbanexp.pipelines.run_suite import run_suite
from urbanexp.pipelines.suite import load_suite

SUITE = """
name: resume
workers: 1
scenario: {name: straight-road}
jobs:
  - {name: train, kind: train, agent: {name: ppo-gnn, params: {epochs: 1}}, total_steps: 30, rollout_steps: 10}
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
        run_suite(suite, uri, progress=StopAfter(20))
    mlflow.set_tracking_uri(uri)
    runs = mlflow.search_runs(experiment_names=["urbanexp"])
    train = runs[runs["tags.urbanexp.job"] == "train"]
    assert list(train["status"]) == ["FAILED"]

    progress = StopAfter(10**9)
    result = run_suite(suite, uri, progress=progress)
    assert any("resuming from step 20 (iteration 2 of 3)" in m for m in progress.messages)
    runs = mlflow.search_runs(experiment_names=["urbanexp"])
    train = runs[runs["tags.urbanexp.job"] == "train"]
    assert list(train["status"]) == ["FINISHED"]  # the same run, finished, not a second one
    client = mlflow.tracking.MlflowClient(uri)
    steps = [m.step for m in client.get_metric_history(train.iloc[0]["run_id"], "losses/loss_critic")]
    assert steps == [10, 20, 30]
    assert set(runs[runs["tags.mlflow.parentRunId"] == result.run_id]["status"]) == {"FINISHED"}
