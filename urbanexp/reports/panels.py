"""A report panel: a pure data function (records -> aggregated table) and a pure plot function
(aggregated table -> matplotlib figure), with the caption that says what was measured, on how many
episodes, seeds and runs, and which MLflow runs the data came from.

A panel whose stage did not run, or whose records lack the columns it needs, is not drawn: it says
which stage would fill it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import pandas as pd

from urbanexp.reports.aggregate import training_seeds
from urbanexp.reports.derived import has_values, stage_rows

CAPTION_RUN_IDS = 6  # run ids named in a caption; the full list goes beside the figure's CSV


@dataclass(frozen=True)
class PanelSpec:
    key: str  # e.g. "3a"
    title: str
    chart: str  # the paper's chart type
    measured: str  # first sentence of the caption: what is plotted, in which units, with which interval
    stages: tuple[str, ...]  # the suite stages whose records the panel reads
    fills: str  # which stage (and options) would fill the panel when it is empty
    data: Callable[[pd.DataFrame], pd.DataFrame]
    plot: Callable[[pd.DataFrame], object]
    needs: tuple[str, ...] = ()  # record columns that must hold values
    source: str = "episodes"  # or "histories" (training curves)
    select: Callable[[pd.DataFrame], pd.DataFrame] | None = None  # the records it reads, when not whole stages


@dataclass
class Panel:
    spec: PanelSpec
    data: pd.DataFrame | None = None
    figure: object | None = None
    caption: str = ""
    missing: str = ""
    run_ids: list[str] = field(default_factory=list)
    rows: pd.DataFrame | None = None  # the records the data was aggregated from (claims' per-seed verdicts)

    @property
    def name(self) -> str:
        return f"fig{self.spec.key}"


def panel_rows(spec: PanelSpec, episodes: pd.DataFrame, histories: pd.DataFrame) -> pd.DataFrame:
    if spec.source == "histories":
        return histories
    if spec.select is not None:
        return spec.select(episodes).reset_index(drop=True)
    return pd.concat([stage_rows(episodes, s) for s in spec.stages], ignore_index=True)


def build_panel(spec: PanelSpec, episodes: pd.DataFrame, histories: pd.DataFrame) -> Panel:
    """Run the spec's data and plot functions over the records, or say what is missing."""
    rows = panel_rows(spec, episodes, histories)
    lacking = [c for c in spec.needs if not has_values(rows, c)]
    if rows.empty or lacking:
        why = f"records lack {', '.join(lacking)}" if (lacking and not rows.empty) else "no records of this stage"
        return Panel(spec, missing=f"not measured ({why}): {spec.fills}")
    data = spec.data(rows)
    if data.empty:
        return Panel(spec, missing=f"not measured (nothing to aggregate in {len(rows)} records): {spec.fills}")
    run_ids = sorted(set(rows["run_id"])) if "run_id" in rows.columns else []
    return Panel(spec, data, spec.plot(data), caption(spec, rows, run_ids), run_ids=run_ids, rows=rows)


def caption(spec: PanelSpec, rows: pd.DataFrame, run_ids: list[str]) -> str:
    """What was measured, how many episodes (or curve points), seeds and runs, and the run ids."""
    if spec.source == "histories":
        seeds = rows["train_seed"].nunique() if "train_seed" in rows.columns else 0
        amount = f"{len(rows)} logged points of {len(run_ids)} training runs ({seeds} training seeds)"
    else:
        train_seeds = training_seeds(rows)
        amount = (
            f"{len(rows)} episodes ({rows['seed'].nunique()} episode seeds"
            f"{f', {train_seeds} training seeds' if train_seeds else ''}) from {len(run_ids)} evaluation runs"
        )
    named = ", ".join(run_ids[:CAPTION_RUN_IDS])
    more = (
        f" and {len(run_ids) - CAPTION_RUN_IDS} more (all in fig{spec.key}.runs.txt)"
        if len(run_ids) > CAPTION_RUN_IDS
        else ""
    )
    return f"{spec.measured} Data: {amount}; MLflow run ids: {named or '(none)'}{more}."
