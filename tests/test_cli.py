"""Bad input through the CLI: one line naming the value, exit code 2, no traceback, nothing written."""

import pytest
from typer.testing import CliRunner

from urbanexp.cli import app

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
    "zero_budget": (GOOD.replace("episodes: 1", "episodes: 0"), "episodes must be a positive integer, got 0"),
    "negative_budget": (GOOD.replace("episodes: 1", "episodes: -1"), "got -1"),
    "malformed_yaml": ("name: tiny\njobs: [\n", "not valid YAML"),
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
    for command in ("run-suite", "report", "suites", "agents"):
        assert command in result.output
