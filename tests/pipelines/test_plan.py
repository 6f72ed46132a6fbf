"""`urbanexp run-suite SUITE --plan`: the job graph and its cost, with nothing run and nothing written."""

from typer.testing import CliRunner

from urbanexp.cli import app
from urbanexp.pipelines.plan import clock, job_cost
from urbanexp.pipelines.suite import load_suite


def test_the_paper_plan_prints_the_graph_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    result = CliRunner().invoke(app, ["run-suite", "paper", "--plan", "--tracking-uri", uri, "--cluster-cpus", "32"])
    assert result.exit_code == 0, result.output
    out = result.output
    assert "wave 1 (train, one at a time)" in out and "train-ppo-gnn-seed0 [train]: " in out
    assert "weather-noise [grid]: " in out and "density [grid]: " in out and "transfer [transfer]: " in out
    assert "estimated wall time: ~" in out and "on a 32-CPU Ray cluster" in out
    assert list(tmp_path.iterdir()) == []  # no store, no artifacts, no report


def test_a_plan_costs_jobs_from_their_budgets(tmp_path):
    suite = load_suite("smoke")
    train = next(j for j in suite.jobs if j.name == "train-ppo-gnn")
    assert job_cost(train, 2).steps >= train.total_steps
    main = next(j for j in suite.jobs if j.name == "main/astar")
    assert job_cost(main, 2).steps == main.episodes * 20 * 5  # episodes x 20 s x 5 Hz at most
    assert clock(3725) == "1:02:05"
