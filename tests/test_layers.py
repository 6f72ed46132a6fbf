"""The layers' imports: reports never import pipelines and pipelines never import reports (what both use lies
below them, in platform/), and platform/ imports neither."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "urbanexp"


def imported(path: Path) -> set[str]:
    """Every urbanexp module a file imports, at its top or inside a function."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
    return {m for m in out if m.startswith("urbanexp.")}


@pytest.mark.parametrize(
    "layer, forbidden",
    [("pipelines", ("reports",)), ("reports", ("pipelines",)), ("platform", ("pipelines", "reports"))],
)
def test_a_layer_does_not_import_the_ones_it_must_not(layer, forbidden):
    wrong = {
        f"{path.relative_to(PACKAGE)}: {module}"
        for path in sorted((PACKAGE / layer).rglob("*.py"))
        for module in imported(path)
        if module.split(".")[1] in forbidden
    }
    assert not wrong, sorted(wrong)
