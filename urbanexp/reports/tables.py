"""The report's tables: every metric per agent, the ablations, robustness, and rliable's aggregate statistics
(IQM and probability of improvement of ppo-gnn over each baseline, stratified bootstrap intervals)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from urbanexp.platform.records import METRIC_UNITS
from urbanexp.platform.stats import bootstrap_ci, iqm, probability_of_improvement, stratified_bootstrap
from urbanexp.reports.derived import (
    KPI_COLUMNS,
    PAPER_AGENT,
    normalized_path_length,
    safety_score,
    spl,
    stage_rows,
)
from urbanexp.reports.fig5 import stability_data
from urbanexp.reports.plotting import ordered

TABLE_METRICS = [m for m in METRIC_UNITS if m not in ("steps", "route_length")]
DERIVED = {
    "normalized_path_length": ("-", normalized_path_length),
    "spl": ("success weighted by path length, 0-1", spl),
    "safety_score": ("0-1", safety_score),
}
RELIABLE_SCORES = ("route_completion", "success")  # fractions in [0, 1], comparable across tasks
RELIABLE_RESAMPLES = 1000


def _cell(values) -> str:
    mean, low, high = bootstrap_ci(values)
    return f"{mean:.3g} [{low:.3g}, {high:.3g}]" if np.isfinite(mean) else "-"


def metric_columns(frame: pd.DataFrame) -> dict[str, pd.Series]:
    """Every record metric and KPI present, plus the derived ones, keyed 'name [unit]'."""
    columns = {f"{m} [{METRIC_UNITS[m]}]": frame[m] for m in TABLE_METRICS if m in frame}
    columns.update({f"{k} [0-1]": frame[k] for k in KPI_COLUMNS if k in frame})
    columns.update({f"{name} [{unit}]": fn(frame) for name, (unit, fn) in DERIVED.items()})
    return columns


def comparison_table(frame: pd.DataFrame, by: str = "agent") -> pd.DataFrame:
    """Rows: metrics; columns: the groups (agents, or variants); cells 'mean [low, high]', 95% bootstrap CI
    over episodes. A group pools all its runs, so the interval is over episodes, not training seeds."""
    cells = {}
    names = ordered(frame[by]) if by == "agent" else list(dict.fromkeys(frame[by]))
    for name in names:
        rows = frame[frame[by] == name]
        column = {label: _cell(values) for label, values in metric_columns(rows).items()}
        column["episodes"] = str(len(rows))
        cells[name] = column
    return pd.DataFrame(cells)


def main_table(frame: pd.DataFrame) -> pd.DataFrame:
    return comparison_table(stage_rows(frame, "evaluate"))


def ablation_table(frame: pd.DataFrame) -> pd.DataFrame:
    rows = stage_rows(frame, "ablation")
    return comparison_table(rows, "variant") if "variant" in rows and not rows.empty else pd.DataFrame()


def robustness_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Rows: perturbation types; columns: agents; cells the stability index with its 95% CI (Fig. 5(c))."""
    data = stability_data(frame)
    if data.empty:
        return pd.DataFrame()
    data["cell"] = [
        f"{m:.3g} [{lo:.3g}, {hi:.3g}] (n={n})"
        for m, lo, hi, n in zip(data["mean"], data["low"], data["high"], data["n"], strict=True)
    ]
    table = data.pivot(index="perturbation", columns="agent", values="cell")
    return table[ordered(table.columns)].fillna("-")


def job_table(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per evaluation job: success and route completion with 95% bootstrap CIs over its episodes."""
    rows = {}
    for (agent, job), episodes in frame.groupby(["agent", "job"]):
        rows[job] = {
            "agent": agent,
            "stage": episodes["stage"].iloc[0] if "stage" in episodes else "evaluate",
            "episodes": len(episodes),
            "success": _cell(episodes["success"]),
            "route_completion": _cell(episodes["route_completion"]),
        }
    return pd.DataFrame.from_dict(rows, orient="index")


def termination_table(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.groupby(["agent", "termination"]).size().unstack(fill_value=0)


AFTER_VIOLATION = "after a yield violation"  # the collision table's column


def collision_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Episodes with a collision per agent, by where and how the first one happened (``first_collision``), and of
    them those with a collision in a junction the ego entered without giving way (``violation_collisions``, where
    recorded); empty for records written before that column existed or without a collision."""
    if "first_collision" not in frame:
        return pd.DataFrame()
    hit = frame[frame["first_collision"].fillna("") != ""]
    if hit.empty:
        return pd.DataFrame()
    table = hit.groupby(["agent", "first_collision"]).size().unstack(fill_value=0)
    if "violation_collisions" in hit:
        table[AFTER_VIOLATION] = (hit["violation_collisions"] > 0).groupby(hit["agent"]).sum().astype(int)
    return table


def _tasks(rows: pd.DataFrame, score: str) -> dict[str, np.ndarray]:
    return {town: g[score].to_numpy(dtype=np.float64) for town, g in rows.groupby("scenario")}


def reliable_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Per agent and score: IQM over episodes, stratified by scenario, with its 95% stratified-bootstrap CI;
    and P(ppo-gnn > agent) on the scenarios both drove, with its CI (rliable's definitions)."""
    rows_all = stage_rows(frame, "evaluate")
    out = []
    for score in RELIABLE_SCORES:
        tasks = {a: _tasks(r, score) for a, r in rows_all.groupby("agent")}
        for agent in ordered(tasks):
            point, low, high = stratified_bootstrap(iqm, list(tasks[agent].values()), resamples=RELIABLE_RESAMPLES)
            row = {
                "score": score,
                "agent": agent,
                "IQM [95% CI]": f"{point:.3g} [{low:.3g}, {high:.3g}]",
                "episodes": int(sum(len(v) for v in tasks[agent].values())),
            }
            shared = sorted(set(tasks.get(PAPER_AGENT, {})) & set(tasks[agent]))
            if agent != PAPER_AGENT and shared:
                x = [tasks[PAPER_AGENT][t] for t in shared]
                y = [tasks[agent][t] for t in shared]
                p, plow, phigh = stratified_bootstrap(probability_of_improvement, x, y, resamples=RELIABLE_RESAMPLES)
                row[f"P({PAPER_AGENT} > agent) [95% CI]"] = f"{p:.2f} [{plow:.2f}, {phigh:.2f}]"
            out.append(row)
    return pd.DataFrame(out).fillna("-")
