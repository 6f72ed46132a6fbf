"""Demonstrations end to end: `urbanexp demos collect/show` on Ray, resuming; a suite demos -> bc -> evaluate."""

import mlflow
import pandas as pd
import pytest
from mlflow.tracking import MlflowClient
from typer.testing import CliRunner

from urbanexp.cli import app
from urbanexp.pipelines.run_suite import run_suite
from urbanexp.platform.demos import episode_summaries
from urbanexp.suites.suite import load_suite

COLLECT = ["demos", "collect", "--agent", "astar", "--scenario", "straight-road", "--workers", "1", "--seed", "3"]


@pytest.mark.slow
def test_collect_show_and_resume_without_duplicates(tmp_path):
    out = str(tmp_path / "demos")
    runner = CliRunner()
    first = runner.invoke(app, [*COLLECT, "--episodes", "2", "--out", out])
    assert first.exit_code == 0, first.output
    seeds = [r["seed"] for r in episode_summaries(out)]
    assert len(seeds) == 2

    more = runner.invoke(app, [*COLLECT, "--episodes", "3", "--out", out])
    assert more.exit_code == 0, more.output
    assert "2 episodes already in" in more.output
    rows = episode_summaries(out)
    assert [r["index"] for r in rows] == [0, 1, 2] and [r["seed"] for r in rows][:2] == seeds

    shown = runner.invoke(app, ["demos", "show", out])
    assert shown.exit_code == 0, shown.output
    assert "3 episodes" in shown.output and "collected by astar on straight-road, seed 3" in shown.output
    assert "success: 100%" in shown.output

    other = runner.invoke(app, [*COLLECT[:-1], "4", "--episodes", "3", "--out", out])
    assert other.exit_code == 2 and "give another --out" in other.output


SUITE = """\
name: demos-bc
seed: 0
workers: 1
envs_per_worker: 1
scenario: {name: straight-road}
jobs:
  - {name: demos, kind: demos, agent: {name: astar}, episodes: 2}
  - {name: train-bc, kind: train, agent: {name: bc, params: {max_epochs: 2}}, demos_from: demos}
  - {name: eval-bc, kind: evaluate, policy_from: train-bc, episodes: 1}
"""


def _run(tmp_path, text):
    """Run the suite ``text`` into a fresh store: (its path, the store's uri, the result, a client, every run,
    the suite's job runs by job name)."""
    path = tmp_path / "suite.yaml"
    path.write_text(text)
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    result = run_suite(load_suite(str(path)), uri)
    mlflow.set_tracking_uri(uri)
    runs = mlflow.search_runs(experiment_names=["urbanexp"], output_format="pandas")
    jobs = runs[runs["tags.mlflow.parentRunId"] == result.run_id].set_index("tags.urbanexp.job")
    return path, uri, result, MlflowClient(uri), runs, jobs


@pytest.mark.slow
def test_a_suite_collects_demos_trains_bc_on_them_and_evaluates_it(tmp_path):
    path, uri, result, client, runs, jobs = _run(tmp_path, SUITE)
    assert set(jobs.index) == {"demos", "train-bc", "eval-bc"} and set(jobs["status"]) == {"FINISHED"}
    assert float(jobs.loc["demos", "metrics.demos/episodes"]) == 2
    assert "demos" in [a.path for a in client.list_artifacts(jobs.loc["demos", "run_id"])]
    train = jobs.loc["train-bc", "run_id"]
    assert [m.step for m in client.get_metric_history(train, "losses/validation_loss")] == [0, 1]
    assert float(jobs.loc["train-bc", "metrics.demos/episodes_kept"]) == 2
    assert "checkpoint" in [a.path for a in client.list_artifacts(train)]
    frame = pd.read_parquet(client.download_artifacts(jobs.loc["eval-bc", "run_id"], "episodes.parquet", str(tmp_path)))
    assert list(frame["agent"]) == ["bc"]

    again = run_suite(load_suite(str(path)), uri)  # finished jobs are skipped, the demos downloaded for none
    assert again.run_id == result.run_id
    assert len(mlflow.search_runs(experiment_names=["urbanexp"], output_format="pandas")) == len(runs)


WARM_SUITE = """\
name: demos-warm
seed: 0
workers: 1
envs_per_worker: 1
scenario: {name: straight-road}
jobs:
  - {name: demos, kind: demos, agent: {name: astar}, episodes: 2}
  - {name: train, kind: train, agent: {name: ppo-gnn, params: {use_camera: false, warm_start_epochs: 2}},
     total_steps: 32, rollout_steps: 16, demos_from: demos}
"""


@pytest.mark.slow
def test_a_ppo_gnn_train_job_warm_starts_from_its_demos_job_then_trains_online(tmp_path):
    _, _, _, client, _, jobs = _run(tmp_path, WARM_SUITE)
    assert set(jobs["status"]) == {"FINISHED"}
    train = jobs.loc["train", "run_id"]
    assert [m.step for m in client.get_metric_history(train, "warm_start/critic_loss")][:2] == [0, 1]
    assert float(jobs.loc["train", "metrics.warm_start/episodes_kept"]) == 2
    assert [m.step for m in client.get_metric_history(train, "charts/iteration")] == [16, 32]
    assert "checkpoint" in [a.path for a in client.list_artifacts(train)]
