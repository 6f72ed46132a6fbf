"""Evaluation grids: the axes a suite's ``grid`` may sweep, and the cells (one evaluation job each) they make.

A grid maps axes to values; ``"a..b"`` stands for the integers a to b. Each cell is one combination, given as
scenario overrides (``GRID_AXES``) and a label like ``severity:3/noise_level:2`` that names its job.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Callable
from typing import Any

from urbanexp.envs.config import CONDITIONS
from urbanexp.platform.config import deep_merge, require
from urbanexp.platform.errors import ConfigError

# Grid axis -> the scenario overrides one value stands for (values are checked when each cell resolves).
GRID_AXES: dict[str, Callable[[Any], dict[str, Any]]] = {
    "weather": lambda v: {"weather": {"kind": v}},
    "severity": lambda v: {"weather": {"severity": v}},
    "noise_level": lambda v: {"noise": {"level": {"lidar": v, "camera": v, "telemetry": v}}},
    "condition": lambda v: {"weather": dict(CONDITIONS[v])},
    "traffic_level": lambda v: {"traffic_level": v},
    "obstacle_level": lambda v: {"obstacle_level": v},
    "traffic_density": lambda v: {"traffic_density": v},
    "obstacle_density": lambda v: {"obstacle_density": v},
    "hazard": lambda v: {"hazard": v},
}
RANGE = re.compile(r"^\s*(-?\d+)\s*\.\.\s*(-?\d+)\s*$")  # "0..7": the integers 0 to 7, both included


def grid_values(axis: str, raw: Any, where: str) -> list[Any]:
    """An axis' values: a list whose "a..b" strings expand to the integers a to b, or one such string."""
    items = raw if isinstance(raw, list) else [raw]
    values: list[Any] = []
    for item in items:
        match = RANGE.match(item) if isinstance(item, str) else None
        if match:
            low, high = int(match[1]), int(match[2])
            require(low <= high, where, f"range '{item}' is empty; write low..high with low <= high, e.g. 0..7")
            values.extend(range(low, high + 1))
        else:
            values.append(item)
    require(values, where, "has no values; give a list such as [0, 1] or a range such as 0..7")
    dupes = sorted({str(v) for v in values if values.count(v) > 1})
    require(not dupes, where, f"repeats {', '.join(dupes)}")
    if axis == "condition":
        bad = [str(v) for v in values if v not in CONDITIONS]
        require(not bad, where, f"unknown condition {', '.join(bad)}; conditions: {', '.join(CONDITIONS)}")
    return values


def grid_cells(grid: dict[str, Any], where: str) -> list[tuple[str, dict[str, Any], str]]:
    """Every cell of ``grid`` as (label like "severity:3/noise_level:2", scenario overrides, condition label)."""
    unknown = [a for a in grid if a not in GRID_AXES]
    if unknown:
        raise ConfigError(f"{where}: unknown grid axis '{unknown[0]}'; grid axes: {', '.join(GRID_AXES)}")
    require(
        not ("condition" in grid and ("weather" in grid or "severity" in grid)),
        where,
        "condition sets the weather: use it without the weather and severity axes",
    )
    axes = {a: grid_values(a, v, f"{where}.{a}") for a, v in grid.items()}
    cells = []
    for values in itertools.product(*axes.values()):
        overrides: dict[str, Any] = {}
        for axis, value in zip(axes, values, strict=True):
            overrides = deep_merge(overrides, GRID_AXES[axis](value))
        # MLflow allows ':' and '/' in names, not '=' or ','
        label = "/".join(f"{a}:{v}" for a, v in zip(axes, values, strict=True))
        condition = str(values[list(axes).index("condition")]) if "condition" in axes else ""
        cells.append((label, overrides, condition))
    return cells
