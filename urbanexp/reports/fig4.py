"""Fig. 4, safety: (a) collisions per episode, (b) near misses against scenario complexity, (c) the safety KPIs."""

from __future__ import annotations

import numpy as np
import pandas as pd

from urbanexp.reports.aggregate import box_stats, mean_ci
from urbanexp.reports.derived import KPI_COLUMNS, stage_rows
from urbanexp.reports.grids import hazard_rows
from urbanexp.reports.panels import PanelSpec
from urbanexp.reports.plotting import agent_color, box_from_stats, new_figure, ordered, radar


def collisions_data(frame: pd.DataFrame) -> pd.DataFrame:
    """Per agent: box-plot statistics of collisions per episode (a count in the stages' collision-continues
    mode; at most 1 where a collision ends the episode), the mean's 95% CI."""
    stats = box_stats(frame, "agent", "collisions")
    return stats.set_index("agent").loc[ordered(stats["agent"])].reset_index()


def collisions_plot(data: pd.DataFrame):
    fig, ax = new_figure("Fig. 4(a): collisions per episode")
    box_from_stats(ax, data, "agent")
    ax.set_ylabel("collisions per episode [count]")
    return fig


def near_miss_data(frame: pd.DataFrame) -> pd.DataFrame:
    """Per episode: agent, complexity index and near misses; per agent the least-squares trend line
    (``slope`` near misses per unit of complexity, ``intercept``), NaN with fewer than two distinct x."""
    points = frame[["agent", "seed", "complexity_index", "near_misses"]].dropna().copy()
    for _, rows in points.groupby("agent"):
        if rows["complexity_index"].nunique() >= 2:
            slope, intercept = np.polyfit(rows["complexity_index"], rows["near_misses"], 1)
        else:
            slope, intercept = np.nan, np.nan
        points.loc[rows.index, "slope"] = slope
        points.loc[rows.index, "intercept"] = intercept
    return points.reset_index(drop=True)


def near_miss_plot(data: pd.DataFrame):
    fig, ax = new_figure("Fig. 4(b): near misses against scenario complexity")
    for agent in ordered(data["agent"]):
        rows = data[data["agent"] == agent]
        color = agent_color(agent)
        ax.scatter(rows["complexity_index"], rows["near_misses"], s=12, alpha=0.6, color=color, label=agent)
        slope, intercept = rows["slope"].iloc[0], rows["intercept"].iloc[0]
        if np.isfinite(slope):
            xs = np.linspace(rows["complexity_index"].min(), rows["complexity_index"].max(), 2)
            ax.plot(xs, intercept + slope * xs, color=color, lw=1.5)
    ax.set_xlabel("scenario complexity index")
    ax.set_ylabel("near misses per episode [count]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return fig


def kpi_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """The main comparison's records and those of hazard grids (where emergency handling gets its occasions)."""
    return pd.concat([stage_rows(frame, "evaluate"), hazard_rows(frame)], ignore_index=True)


def kpi_data(frame: pd.DataFrame) -> pd.DataFrame:
    """Per agent and KPI: the mean over episodes where it applies, with its 95% CI."""
    kpis = [c for c in KPI_COLUMNS if c in frame.columns]
    long = frame.melt(id_vars=["agent"], value_vars=kpis, var_name="kpi", value_name="value")
    stats = mean_ci(long, ["agent", "kpi"], "value")
    stats["kpi_name"] = stats["kpi"].map(KPI_COLUMNS)
    return stats


def kpi_plot(data: pd.DataFrame):
    fig, ax = new_figure("Fig. 4(c): safety KPIs", size=(5.6, 4.4), polar=True)
    kpis = [k for k in KPI_COLUMNS if k in set(data["kpi"])]
    series = {
        agent: [data[(data["agent"] == agent) & (data["kpi"] == k)]["mean"].mean() for k in kpis]
        for agent in ordered(data["agent"])
    }
    radar(ax, [KPI_COLUMNS[k] for k in kpis], series)
    return fig


PANELS = [
    PanelSpec(
        "4a",
        "Collisions per episode",
        "box plot",
        "Collisions per episode per agent; box: quartiles, whiskers 1.5 IQR, diamond: mean with 95% "
        "bootstrap CI over episodes.",
        ("evaluate",),
        "the suite's `evaluate` jobs (a count only in the stages' collision-continues mode)",
        collisions_data,
        collisions_plot,
    ),
    PanelSpec(
        "4b",
        "Near misses against complexity",
        "scatter with trend",
        "Near misses (time-to-collision below 1.5 s, counted on entry) per episode against the episode's "
        "complexity index, with each agent's least-squares trend.",
        ("evaluate",),
        "`evaluate` jobs whose records carry `complexity_index`",
        near_miss_data,
        near_miss_plot,
        needs=("complexity_index",),
    ),
    PanelSpec(
        "4c",
        "Safety KPIs",
        "radar",
        "Mean of each safety KPI (docs/records.md) over the main comparison's and the hazard grids' episodes "
        "where it applies; intervals in the CSV.",
        ("evaluate", "grid"),
        "`evaluate` jobs whose records carry the `kpi_*` metrics",
        kpi_data,
        kpi_plot,
        needs=("kpi_policy_compliance",),
        select=kpi_rows,
    ),
]
