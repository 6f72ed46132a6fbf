"""The layers' imports: reports never import pipelines and pipelines never import reports (what both use lies
below them, in platform/), suites/ (resolving a suite) imports neither and no Ray or MLflow, and platform/
imports none of them."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "urbanexp"


def imported_modules(path: Path) -> set[str]:
    """Every absolute module a file imports, at its top or inside a function."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
    return out


def imported(path: Path) -> set[str]:
    """Every urbanexp module a file imports, at its top or inside a function."""
    return {m for m in imported_modules(path) if m.startswith("urbanexp.")}


def imported_packages(path: Path) -> set[str]:
    """The top-level package of every module a file imports (``ray`` for ``ray.util.placement_group``)."""
    return {m.split(".")[0] for m in imported_modules(path)}


@pytest.mark.parametrize(
    "layer, forbidden",
    [
        ("pipelines", ("reports",)),
        ("reports", ("pipelines",)),
        ("suites", ("pipelines", "reports")),
        ("platform", ("pipelines", "reports", "suites")),
    ],
)
def test_a_layer_does_not_import_the_ones_it_must_not(layer, forbidden):
    wrong = {
        f"{path.relative_to(PACKAGE)}: {module}"
        for path in sorted((PACKAGE / layer).rglob("*.py"))
        for module in imported(path)
        if module.split(".")[1] in forbidden
    }
    assert not wrong, sorted(wrong)


def test_resolving_a_suite_imports_no_ray_and_no_mlflow():
    wrong = {
        f"{path.relative_to(PACKAGE)}: {package}"
        for path in sorted((PACKAGE / "suites").rglob("*.py"))
        for package in imported_packages(path)
        if package in ("ray", "mlflow")
    }
    assert not wrong, sorted(wrong)
