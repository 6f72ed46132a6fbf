"""`urbanexp run-suite smoke` end to end: real Ray, a real MLflow store in a temporary directory."""

import mlflow
import pandas as pd
import pytest
from typer.testing import CliRunner

from urbanexp.cli import app
from urbanexp.platform.records import EPISODE_COLUMNS


@pytest.mark.slow
def test_smoke_suite_runs_end_to_end_and_resumes(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    runner = CliRunner()
    result = runner.invoke(app, ["run-suite", "smoke", "--tracking-uri", uri, "--report-dir", "report"])
    assert result.exit_code == 0, result.output

    mlflow.set_tracking_uri(uri)
    runs = mlflow.search_runs(experiment_names=["urbanexp"], output_format="pandas")
    parents = runs[runs["tags.urbanexp.kind"] == "suite"]
    assert len(parents) == 1 and parents.iloc[0]["status"] == "FINISHED"
    parent_id = parents.iloc[0]["run_id"]
    children = runs[runs["tags.mlflow.parentRunId"] == parent_id]
    assert sorted(children["tags.urbanexp.job"]) == ["eval-astar", "eval-ppo-gnn", "train-ppo-gnn"]
    assert set(children["status"]) == {"FINISHED"}
    train = children[children["tags.urbanexp.job"] == "train-ppo-gnn"].iloc[0]
    assert train["params.kind"] == "train" and float(train["metrics.perf/env_steps_per_s"]) > 0
    client = mlflow.tracking.MlflowClient(uri)
    assert [m.step for m in client.get_metric_history(train["run_id"], "losses/loss_critic")] == [128, 256]
    assert "checkpoint" in [a.path for a in client.list_artifacts(train["run_id"])]

    evaluation = children[children["tags.urbanexp.job"] == "eval-astar"].iloc[0]
    episodes = pd.read_parquet(client.download_artifacts(evaluation["run_id"], "episodes.parquet", str(tmp_path)))
    assert list(episodes.columns) == EPISODE_COLUMNS and len(episodes) == 2
    assert set(episodes["agent"]) == {"astar"} and set(episodes["suite_run_id"]) == {parent_id}

    page = tmp_path / "report" / "index.html"
    html = page.read_text()
    assert "Main comparison: every metric per agent" in html and "data:image/png;base64," in html
    assert "astar" in html and "ppo-gnn" in html
    assert html.count('<figure id="fig') == 15 and "Paper vs measured" in html
    assert "not measured (no records of this stage): a `transfer` stage" in html  # smoke has no transfer stage
    report = tmp_path / "report"
    assert (report / "report.pdf").read_bytes().startswith(b"%PDF") and (report / "claims.csv").exists()
    assert (report / "figures" / "fig3a.csv").exists() and (report / "figures" / "trajectories.csv").exists()
    assert sorted(p.name for p in (report / "figures").glob("episode-*.gif")) == [
        "episode-astar.gif",
        "episode-ppo-gnn.gif",
    ]
    assert {"report", "replays"} <= {a.path for a in client.list_artifacts(parent_id)}

    again = runner.invoke(app, ["run-suite", "smoke", "--tracking-uri", uri, "--report-dir", "report2"])
    assert again.exit_code == 0, again.output
    assert again.output.count("finished in an earlier run: skipped") == 3
    after = mlflow.search_runs(experiment_names=["urbanexp"], output_format="pandas")
    assert len(after) == len(runs)  # nothing re-ran

    report = runner.invoke(app, ["report", "smoke", "--tracking-uri", uri, "--out", "report3"])
    assert report.exit_code == 0 and (tmp_path / "report3" / "index.html").exists()

    exported = runner.invoke(app, ["export-policy", train["run_id"], "--out", "policy.onnx", "--tracking-uri", uri])
    assert exported.exit_code == 0, exported.output
    assert (tmp_path / "policy.onnx").stat().st_size > 10_000 and "max |onnx - torch|" in exported.output
