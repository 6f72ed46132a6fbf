"""Bad input through the CLI: one line naming the value, exit code 2, no traceback, nothing written."""

import pytest
from typer.testing import CliRunner

from urbanexp.cli import app
from urbanexp.platform.tracking import TAG_KIND, TAG_SUITE, Tracker

GOOD = """
name: tiny
scenario: {name: town-grid}
jobs:
  - {name: eval, kind: evaluate, agent: {name: astar}, episodes: 1}
"""

BAD = {
    "unknown_agent": (GOOD.replace("{name: astar}", "{name: a-star}"), "unknown agent 'a-star'"),
    "unknown_scenario": (GOOD.replace("{name: town-grid}", "{name: city}"), "unknown scenario 'city'"),
    "unknown_key": (GOOD.replace("episodes: 1", "episodes: 1, epsiodes: 2"), "unknown config key"),
    "zero_budget": (GOOD.replace("episodes: 1", "episodes: 0"), "episodes must be an integer 1-1,000,000, got 0"),
    "negative_budget": (GOOD.replace("episodes: 1", "episodes: -1"), "got -1"),
    "malformed_yaml": ("name: tiny\njobs: [\n", "not valid YAML"),
    "bridge_on_the_stock_core": (
        GOOD.replace("{name: town-grid}", "{name: bridge, params: {simulation_core: stock}}"),
        "the bridge layout cannot run with simulation_core: stock",
    ),
}


def invoke(args, cwd):
    return CliRunner().invoke(app, args, catch_exceptions=False, env={"MLFLOW_TRACKING_URI": ""})


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_suite_files(case, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text, message = BAD[case]
    (tmp_path / "suite.yaml").write_text(text)
    result = invoke(["run-suite", "suite.yaml"], tmp_path)
    assert result.exit_code == 2
    assert message in result.output
    assert "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["suite.yaml"]  # no mlflow.db, no report


def test_unknown_suite_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = invoke(["run-suite", "smok"], tmp_path)
    assert result.exit_code == 2 and "unknown suite 'smok'" in result.output and "Did you mean 'smoke'" in result.output
    assert list(tmp_path.iterdir()) == []


def test_missing_suite_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = invoke(["run-suite", "nowhere.yaml"], tmp_path)
    assert result.exit_code == 2 and "does not exist" in result.output


def test_report_without_a_store(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = invoke(["report", "smoke"], tmp_path)
    assert result.exit_code == 2 and "no tracking store" in result.output
    assert list(tmp_path.iterdir()) == []


def test_help_lists_the_commands():
    result = CliRunner().invoke(app, ["--help"])
    assert result.exit_code == 0
    for command in ("run-suite", "report", "ui", "suites", "agents"):
        assert command in result.output


def test_agents_lists_the_paper_agent_and_its_five_baselines_with_one_line_each():
    result = CliRunner().invoke(app, ["agents"])
    assert result.exit_code == 0, result.output
    lines = {line.split(" ", 1)[0]: line for line in result.output.strip().splitlines()}
    assert {"ppo-gnn", "astar", "bc", "resnet-sl", "hrl", "sota-drl", "random"} <= set(lines)
    assert lines["bc"].startswith("bc (trained on demonstrations): Behaviour cloning")
    warm = "trained online, may warm-start from demonstrations"
    assert lines["sota-drl"].startswith(f"sota-drl ({warm}): PPO over ego-attention")
    assert lines["astar"].startswith("astar (not trained): A* route planning")
    assert len({line.split(": ", 1)[1] for line in lines.values()}) == len(lines)  # no inherited summaries


def assert_one_line_error(result, message):
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) == 1


@pytest.fixture
def store(tmp_path, monkeypatch):
    """A real MLflow store with one suite run named 'quick' and no episodes."""
    monkeypatch.chdir(tmp_path)
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    tracker = Tracker(uri)
    tracker.start_run("suite:quick", {TAG_SUITE: "quick", TAG_KIND: "suite"})
    return tracker


def test_report_of_an_unknown_run_id(store, tmp_path):
    result = invoke(["report", "0123456789abcdef" * 2, "--tracking-uri", store.uri], tmp_path)
    assert_one_line_error(result, "no run with id 0123456789abcdef0123456789abcdef and no suite run of that name")
    assert "suites with runs: quick" in result.output


def test_a_suite_name_cannot_rewrite_the_mlflow_filter(store, tmp_path):
    name = "nothing' or tags.`urbanexp.kind` = 'suite"  # pasted unquoted, this would match the 'quick' run
    result = invoke(["report", name, "--tracking-uri", store.uri], tmp_path)
    assert_one_line_error(result, f"no suite run named '{name}'")


def test_suite_names_with_quotes_are_found(store, tmp_path):
    run_id = store.start_run("suite:it's", {TAG_SUITE: "it's", TAG_KIND: "suite"})
    result = invoke(["report", "it's", "--tracking-uri", store.uri], tmp_path)
    assert_one_line_error(result, f"suite run {run_id} has no finished evaluation jobs")
    result = invoke(["report", 'it\'s "both"', "--tracking-uri", store.uri], tmp_path)
    assert_one_line_error(result, "holds both ' and \"")


def test_ui_without_a_store_or_on_a_server_says_so_in_one_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert_one_line_error(invoke(["ui"], tmp_path), "no tracking store")
    assert_one_line_error(
        invoke(["ui", "--tracking-uri", "http://127.0.0.1:5000"], tmp_path), "is a tracking server: open it"
    )
    assert list(tmp_path.iterdir()) == []


def test_the_resume_hint_names_the_options_that_locate_the_run():
    import shlex

    from urbanexp.cli import _resume_command

    hint = _resume_command(
        "my suite.yaml",
        {"--tracking-uri": "sqlite:////tmp/a b/mlflow.db", "--address": None, "--no-report": True, "--fresh": False},
    )
    assert hint == "urbanexp run-suite 'my suite.yaml' --tracking-uri 'sqlite:////tmp/a b/mlflow.db' --no-report"
    assert shlex.split(hint)[2:] == ["my suite.yaml", "--tracking-uri", "sqlite:////tmp/a b/mlflow.db", "--no-report"]
    assert _resume_command("quick", {"--tracking-uri": None, "--max-concurrent": None}) == "urbanexp run-suite quick"


def test_adapt_offers_to_join_a_cluster():
    result = CliRunner().invoke(app, ["adapt", "--help"])
    assert result.exit_code == 0 and "--address" in result.output
