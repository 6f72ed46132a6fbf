"""A third-party agent package (tests/plugin_pkg), pip-installed into the test venv, round-trips:
``urbanexp agents`` lists it, a suite trains it on real Ray, evaluates it through ``policy_from`` from
its checkpoint in a real MLflow store, and resumes its interrupted training."""

import importlib
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from mlflow.tracking import MlflowClient
from typer.testing import CliRunner

from urbanexp.agents import load_agent
from urbanexp.cli import app
from urbanexp.pipelines.progress import SilentProgress
from urbanexp.pipelines.run_suite import run_suite
from urbanexp.platform.records import EPISODES_ARTIFACT
from urbanexp.platform.tracking import TAG_JOB
from urbanexp.suites.suite import load_suite

PACKAGE = Path(__file__).parent / "plugin_pkg"
DISTRIBUTION = "urbanexp-test-plugin"

SUITE = """
name: plugins
workers: 1
scenario: {name: straight-road}
jobs:
  - {name: train-mean, kind: train, agent: {name: test-mean-learner}, total_steps: 30, rollout_steps: 10}
  - name: train-ppo
    kind: train
    agent: {name: test-ppo-plugin, params: {epochs: 1, action_cap: 0.4}}
    total_steps: 10
    rollout_steps: 10
  - {name: eval-mean, kind: evaluate, policy_from: train-mean, episodes: 1}
  - {name: eval-ppo, kind: evaluate, policy_from: train-ppo, episodes: 1}
"""


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    """The package installed into this interpreter's environment (so Ray's workers find it), then removed."""
    source = tmp_path_factory.mktemp("plugin") / "src"  # a copy: setuptools writes build files beside the sources
    shutil.copytree(PACKAGE, source, ignore=shutil.ignore_patterns("__pycache__", "build", "*.egg-info"))
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--quiet"]
    subprocess.run([*pip, "install", "--no-deps", "--no-build-isolation", str(source)], check=True)
    importlib.invalidate_caches()
    try:
        yield importlib.import_module("urbanexp_test_plugin.agents")
    finally:
        subprocess.run([*pip, "uninstall", "--yes", DISTRIBUTION], check=True)
        importlib.invalidate_caches()


class StopAfter(SilentProgress):
    """Interrupts the run (as Ctrl-C would) once job ``job`` has reached ``steps``."""

    def __init__(self, job=None, steps=0):
        self.job, self.steps = job, steps
        self.messages = []

    def job_advanced(self, job, done, rate):
        if job == self.job and done >= self.steps:
            raise KeyboardInterrupt

    def message(self, text):
        self.messages.append(text)


@pytest.mark.slow
def test_a_plugin_agent_is_listed_trained_evaluated_and_resumed(plugin, tmp_path):
    listed = CliRunner().invoke(app, ["agents"])
    assert listed.exit_code == 0, listed.output
    assert "test-mean-learner (trained online): One action for every observation" in listed.output
    warm = "trained online, may warm-start from demonstrations"
    assert f"test-ppo-plugin ({warm}): ppo-gnn whose actions are capped" in listed.output

    path = tmp_path / "suite.yaml"
    path.write_text(SUITE)
    suite = load_suite(str(path))
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    with pytest.raises(KeyboardInterrupt):
        run_suite(suite, uri, progress=StopAfter("train-mean", 20), max_concurrent=1)  # train-ppo not started yet
    progress = StopAfter()
    result = run_suite(suite, uri, progress=progress)
    assert any("train-mean: resuming from step 20 (iteration 2 of 3)" in m for m in progress.messages)

    client = MlflowClient(uri)
    children = client.search_runs(
        [client.get_experiment_by_name("urbanexp").experiment_id], f"tags.`mlflow.parentRunId` = '{result.run_id}'"
    )
    runs = {r.data.tags[TAG_JOB]: r.info.run_id for r in children}
    assert len(children) == 4 and {r.info.status for r in children} == {"FINISHED"}  # resumed in the same run

    def checkpoint(job):
        return load_agent(client.download_artifacts(runs[job], "checkpoint/checkpoint.pt", str(tmp_path)))

    mean = checkpoint("train-mean")
    assert type(mean) is plugin.MeanLearner and mean.name == "test-mean-learner"
    assert mean.updates == 3  # two before the interruption, one after: the resumed state was loaded
    ppo = checkpoint("train-ppo")
    assert type(ppo) is plugin.CappedPPO and ppo.name == "test-ppo-plugin" and ppo.config.action_cap == 0.4

    for job, agent in (("eval-mean", "test-mean-learner"), ("eval-ppo", "test-ppo-plugin")):
        episodes = pd.read_parquet(client.download_artifacts(runs[job], EPISODES_ARTIFACT, str(tmp_path)))
        assert list(episodes["agent"]) == [agent]
