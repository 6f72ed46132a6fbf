"""`urbanexp run-suite smoke` end to end: every stage, real Ray, a real MLflow store in a temporary directory."""

import json
from pathlib import Path

import matplotlib.pyplot as plt
import mlflow
import pytest
from typer.testing import CliRunner

from urbanexp.agents import AGENTS
from urbanexp.cli import app
from urbanexp.platform.records import EPISODE_COLUMNS
from urbanexp.reports.load import load_episodes, load_histories
from urbanexp.suites.stages import VARIANTS
from urbanexp.suites.suite import load_suite


@pytest.mark.slow
def test_smoke_suite_runs_every_stage_end_to_end_and_resumes(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    runner = CliRunner()
    open_figures = set(plt.get_fignums())
    result = runner.invoke(app, ["run-suite", "smoke", "--tracking-uri", uri, "--report-dir", "report"])
    assert result.exit_code == 0, result.output
    assert set(plt.get_fignums()) <= open_figures  # the report closes every figure it draws

    mlflow.set_tracking_uri(uri)
    runs = mlflow.search_runs(experiment_names=["urbanexp"], output_format="pandas")
    parents = runs[runs["tags.urbanexp.kind"] == "suite"]
    assert len(parents) == 1 and parents.iloc[0]["status"] == "FINISHED"
    parent_id = parents.iloc[0]["run_id"]
    children = runs[runs["tags.mlflow.parentRunId"] == parent_id]
    suite = load_suite("smoke")
    assert sorted(children["tags.urbanexp.job"]) == sorted(j.name for j in suite.jobs)
    assert set(children["status"]) == {"FINISHED"}
    train = children[children["tags.urbanexp.job"] == "train-ppo-gnn"].iloc[0]
    assert train["params.kind"] == "train" and float(train["metrics.perf/env_steps_per_s"]) > 0
    client = mlflow.tracking.MlflowClient(uri)
    assert [m.step for m in client.get_metric_history(train["run_id"], "losses/loss_critic")] == [128, 256]
    assert [m.step for m in client.get_metric_history(train["run_id"], "validation/success_rate")] == [128, 256]
    assert client.get_metric_history(train["run_id"], "charts/route_efficiency")
    assert "checkpoint" in [a.path for a in client.list_artifacts(train["run_id"])]

    episodes = load_episodes(client, client.get_run(parent_id))
    assert [c for c in episodes.columns if c in EPISODE_COLUMNS] == EPISODE_COLUMNS
    assert set(episodes.columns) - set(EPISODE_COLUMNS) <= {"run_id", "group", "condition_cell"}  # the loader's
    assert set(episodes["suite_run_id"]) == {parent_id}
    assert set(episodes["stage"]) == {"evaluate", "grid", "transfer", "ablation"}
    assert set(episodes.loc[episodes["stage"] == "ablation", "variant"]) == set(VARIANTS)
    # Fig. 6(a)'s curves: the ablation's base job is its `full` variant; a job outside the ablation is none.
    variants = load_histories(client, client.get_run(parent_id)).groupby("job")["variant"].first()
    assert (variants["train-ppo-gnn"], variants["ablation/no-gnn/train"], variants["train-hrl"]) == (
        "full",
        "no-gnn",
        "",
    )
    trained = episodes[episodes["agent"] == "ppo-gnn"]
    assert (
        set(trained["policy_job"]) >= {"train-ppo-gnn", "ablation/no-gnn/train"} and (trained["train_seed"] == 0).all()
    )
    assert set(episodes.loc[episodes["job"].str.startswith("conditions/"), "condition"]) == {
        "sunny",
        "rain",
        "fog",
        "night",
    }
    assert set(episodes.loc[episodes["stage"] == "transfer", "scenario"]) == {
        "roundabout-town",
        "bridge",
        "skewed-crossing",
        "five-way",
    }
    assert episodes["complexity_index"].between(0, 1).all()

    path = client.download_artifacts(parent_id, "missing_jobs.json", str(tmp_path))
    missing = json.loads(Path(path).read_text())
    unregistered = {a for a in ("hrl", "sota-drl") if a not in AGENTS}
    assert {m["agent"] for m in missing if m["agent"]} == unregistered

    page = tmp_path / "report" / "index.html"
    html = page.read_text()
    assert "Main comparison: every metric per agent" in html and "data:image/png;base64," in html
    assert "astar" in html and "ppo-gnn" in html
    assert html.count('<figure id="fig') == 15 and "Paper vs measured" in html
    report = tmp_path / "report"
    assert (report / "report.pdf").read_bytes().startswith(b"%PDF") and (report / "claims.csv").exists()
    assert (report / "figures" / "fig3a.csv").exists() and (report / "figures" / "trajectories.csv").exists()
    gifs = {p.name for p in (report / "figures").glob("episode-*.gif")}
    assert {"episode-astar.gif", "episode-ppo-gnn.gif"} <= gifs
    assert {"report", "replays"} <= {a.path for a in client.list_artifacts(parent_id)}

    again = runner.invoke(app, ["run-suite", "smoke", "--tracking-uri", uri, "--report-dir", "report2", "--no-report"])
    assert again.exit_code == 0, again.output
    assert f"report: not built (--no-report); build it with `urbanexp report {parent_id} --tracking-uri" in " ".join(
        again.output.split()
    )
    assert not (tmp_path / "report2").exists()
    assert "train-ppo-gnn: finished in an earlier run: skipped" in again.output
    assert "weather-noise: 16 jobs finished in an earlier run: skipped" in again.output
    after = mlflow.search_runs(experiment_names=["urbanexp"], output_format="pandas")
    assert len(after) == len(runs)  # nothing re-ran

    exported = runner.invoke(app, ["export-policy", train["run_id"], "--out", "policy.onnx", "--tracking-uri", uri])
    assert exported.exit_code == 0, exported.output
    assert (tmp_path / "policy.onnx").stat().st_size > 10_000 and "max |onnx - torch|" in exported.output
