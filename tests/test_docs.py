"""The docs cover what the code offers: every CLI command, every registered scenario, every module."""

from pathlib import Path

import pytest
import typer

from urbanexp.cli import app
from urbanexp.envs import SCENARIOS

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "urbanexp"
DOCS = "\n".join(p.read_text() for p in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))])


def command_paths(group, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """Every registered command and group of the CLI, as its words after ``urbanexp``."""
    paths = []
    for name, command in group.commands.items():
        paths.append((*prefix, name))
        if hasattr(command, "commands"):  # a group (typer's groups need not subclass the installed click's)
            paths.extend(command_paths(command, (*prefix, name)))
    return paths


COMMANDS = command_paths(typer.main.get_command(app))


def test_the_walk_finds_the_groups_and_their_subcommands():
    assert {("run-suite",), ("scenarios",), ("scenarios", "import-nuscenes")} <= set(COMMANDS)


@pytest.mark.parametrize("words", COMMANDS, ids=" ".join)
def test_every_command_is_documented(words):
    assert f"urbanexp {' '.join(words)}" in DOCS


@pytest.mark.parametrize("name", SCENARIOS.names())
def test_every_scenario_is_documented(name):
    assert f"`{name}`" in DOCS


MODULES = sorted(str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*.py") if p.name != "__init__.py")


@pytest.mark.parametrize("module", MODULES)
def test_every_module_is_on_the_architecture_map(module):
    assert f"`{module}`" in (ROOT / "docs" / "architecture.md").read_text()
