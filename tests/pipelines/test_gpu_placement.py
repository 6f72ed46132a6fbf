"""A learner that asks for a GPU gets one from Ray (a local Ray that declares one: this machine has no GPU), and a
suite asking for a GPU that the cluster lacks is refused before any job runs."""

import mlflow
import pytest
from typer.testing import CliRunner

from urbanexp.cli import app
from urbanexp.pipelines.job_actor import TAG_LEARNER_GPUS
from urbanexp.pipelines.run_suite import run_suite
from urbanexp.platform.execution import ray_session
from urbanexp.suites.suite import load_suite

SUITE = """
name: gpu
workers: 1
scenario: {name: straight-road, params: {duration: 10.0}}
jobs:
  - name: train-gpu
    kind: train
    agent: {name: ppo-gnn, params: {epochs: 1}}
    total_steps: 20
    rollout_steps: 10
    resources: {learner_gpus: 1, learner_cpus: 1}
  - {name: train-cpu, kind: train, agent: {name: ppo-gnn, params: {epochs: 1}}, total_steps: 20, rollout_steps: 10,
     seed: 1}
"""


@pytest.mark.slow
def test_a_learner_asking_for_a_gpu_is_placed_on_one(tmp_path):
    path = tmp_path / "suite.yaml"
    path.write_text(SUITE)
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    with ray_session(num_cpus=3, num_gpus=1):
        run_suite(load_suite(str(path)), uri)
    mlflow.set_tracking_uri(uri)
    runs = mlflow.search_runs(experiment_names=["urbanexp"], filter_string="tags.`urbanexp.kind` = 'train'")
    runs = runs.set_index("tags.urbanexp.job")
    assert set(runs["status"]) == {"FINISHED"}
    assert runs.loc["train-gpu", f"tags.{TAG_LEARNER_GPUS}"] == "0"  # Ray's GPU 0, the one declared
    assert runs.loc["train-cpu", f"tags.{TAG_LEARNER_GPUS}"] == ""


@pytest.mark.slow
def test_a_suite_asking_for_a_gpu_the_cluster_lacks_is_refused_before_any_job(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "suite.yaml"
    path.write_text(SUITE)
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    result = CliRunner().invoke(app, ["run-suite", str(path), "--tracking-uri", uri, "--no-report"])
    assert result.exit_code == 2, result.output
    mlflow.set_tracking_uri(uri)
    line = result.output.strip().splitlines()[-1]
    assert line.startswith("error: job 'train-gpu' asks for 1 GPU") and "the Ray cluster offers 0 GPU" in line, line
    runs = mlflow.search_runs(experiment_names=["urbanexp"], filter_string="tags.`urbanexp.kind` = 'train'")
    assert runs.empty  # no job ran
    planned = CliRunner().invoke(app, ["run-suite", str(path), "--plan", "--cluster-gpus", "0"])
    assert planned.exit_code == 2 and "asks for 2 CPUs and 1 GPUs, the planned cluster has 64 CPUs and 0 GPUs" in (
        planned.output
    )
    planned = CliRunner().invoke(app, ["run-suite", str(path), "--plan", "--cluster-gpus", "8"])
    assert planned.exit_code == 0 and "GPU learner speed: not measured" in planned.output
