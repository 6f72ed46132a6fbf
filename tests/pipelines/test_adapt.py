"""hrl and sota-drl train through the real suite path (Ray, MLflow) and act; an adapt job fine-tunes the
sota-drl policy in a held-out town at a tiny budget; `urbanexp adapt` does the same from a run id."""

import pandas as pd
import pytest
from mlflow.tracking import MlflowClient
from typer.testing import CliRunner

from urbanexp.agents import load_agent
from urbanexp.cli import app
from urbanexp.pipelines.progress import SilentProgress
from urbanexp.pipelines.run_suite import run_suite
from urbanexp.platform.errors import ConfigError
from urbanexp.platform.execution import ray_session
from urbanexp.platform.tracking import TAG_JOB
from urbanexp.suites.suite import load_suite

SUITE = """
name: baselines-tiny
workers: 1
envs_per_worker: 2
scenario: {name: straight-road}
jobs:
  - {name: train-hrl, kind: train, agent: {name: hrl, params: {epochs: 1}}, total_steps: 192, rollout_steps: 48}
  - {name: train-sota, kind: train, agent: {name: sota-drl, params: {epochs: 1}}, total_steps: 192, rollout_steps: 48}
  - name: adapt-sota
    kind: adapt
    policy_from: train-sota
    scenario: {town: {layout: skewed, stub_length: 60.0}, duration: 8.0}
    episodes: 2
    adapt: {window: 1, threshold: 1.0, budget: 128, rollout_steps: 32, updates: 2, minibatch_size: 16}
"""


@pytest.mark.slow
def test_hrl_and_sota_drl_train_and_act_and_adapt_runs_end_to_end(tmp_path):
    path = tmp_path / "suite.yaml"
    path.write_text(SUITE)
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    with ray_session(num_cpus=2):  # one Ray for the suite and the command
        result = run_suite(load_suite(str(path)), uri, progress=SilentProgress())
        client = MlflowClient(uri)
        children = client.search_runs(
            [client.get_experiment_by_name("urbanexp").experiment_id], f"tags.`mlflow.parentRunId` = '{result.run_id}'"
        )
        runs = {r.data.tags[TAG_JOB]: r for r in children}
        command = ["adapt", runs["train-sota"].info.run_id, "--scenario", "skewed-crossing", "--episodes", "1"]
        by_command = CliRunner().invoke(app, [*command, "--budget", "32", "--workers", "1", "--tracking-uri", uri])
    assert {r.info.status for r in children} == {"FINISHED"} and len(runs) == 3
    for job in ("train-hrl", "train-sota"):
        assert runs[job].data.metrics["losses/loss_critic"] > 0
    assert "charts/option_stop" in runs["train-hrl"].data.metrics
    hrl = load_agent(
        client.download_artifacts(runs["train-hrl"].info.run_id, "checkpoint/checkpoint.pt", str(tmp_path))
    )
    assert hrl.name == "hrl"

    adapted = runs["adapt-sota"].data.metrics
    assert adapted["adapt/dropped_at_steps"] > 0  # threshold 1: the first failure triggers fine-tuning
    assert adapted["adapt/updates"] >= 2 and adapted["adapt/new_town_steps"] >= 64
    for phase in ("before", "after"):
        low, mean, high = (adapted[f"adapt/success_{phase}{s}"] for s in ("_low", "", "_high"))
        assert 0.0 <= low <= mean <= high <= 1.0
    adapt_id = runs["adapt-sota"].info.run_id
    episodes = pd.read_parquet(client.download_artifacts(adapt_id, "adapt/episodes_after.parquet", str(tmp_path)))
    assert len(episodes) == 2 and set(episodes["town"]) == {"skewed"}
    tuned = load_agent(client.download_artifacts(adapt_id, "checkpoint/checkpoint.pt", str(tmp_path)))
    trained = load_agent(
        client.download_artifacts(runs["train-sota"].info.run_id, "checkpoint/checkpoint.pt", str(tmp_path / "t"))
    )
    assert any((tuned.get_weights()[k] != v).any() for k, v in trained.get_weights().items())

    assert by_command.exit_code == 0, by_command.output
    assert "skewed-crossing: success" in by_command.output and "new-town steps" in by_command.output
    hrl_run = runs["train-hrl"].info.run_id
    refused = CliRunner().invoke(app, ["adapt", hrl_run, "--scenario", "bridge", "--tracking-uri", uri])
    assert refused.exit_code == 2 and "cannot be fine-tuned with the PPO loss" in refused.output


def test_an_adapt_job_needs_a_fine_tunable_policy(tmp_path):
    path = tmp_path / "suite.yaml"
    path.write_text(SUITE.replace("policy_from: train-sota\n", "policy_from: train-hrl\n"))
    with pytest.raises(ConfigError, match="trains 'hrl', which cannot be fine-tuned"):
        load_suite(str(path))
    path.write_text(SUITE.replace("rollout_steps: 48}", "rollout_steps: 48, adapt: {window: 3}}", 1))
    with pytest.raises(ConfigError, match="'adapt' is not a field of train jobs"):
        load_suite(str(path))
