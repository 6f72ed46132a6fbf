"""Fig. 7, the robustness grids: (a) success over weather severity per noise level, (b) collision rate over
obstacle × traffic density, (c) success per environment condition."""

from __future__ import annotations

import numpy as np
import pandas as pd

from urbanexp.reports.aggregate import mean_ci
from urbanexp.reports.derived import PAPER_AGENT, collided
from urbanexp.reports.grids import condition_rows, density_rows, weather_noise_rows
from urbanexp.reports.panels import PanelSpec
from urbanexp.reports.plotting import agent_color, new_figure, ordered


def _paper_agent_or_first(frame: pd.DataFrame) -> pd.DataFrame:
    agents = ordered(frame["agent"])
    return frame[frame["agent"] == (PAPER_AGENT if PAPER_AGENT in agents else agents[0])] if agents else frame


def severity_noise_data(frame: pd.DataFrame) -> pd.DataFrame:
    """Per agent, noise level and weather severity: success rate with a 95% bootstrap CI over episodes
    (weather kinds pooled)."""
    return mean_ci(weather_noise_rows(frame), ["agent", "noise_level", "severity"], "success")


def severity_noise_plot(data: pd.DataFrame):
    rows = _paper_agent_or_first(data)
    fig, ax = new_figure(f"Fig. 7(a): success over weather severity per noise level ({rows['agent'].iloc[0]})")
    levels = sorted(rows["noise_level"].unique())
    cmap = __import__("matplotlib").colormaps["viridis"]
    for i, level in enumerate(levels):
        line = rows[rows["noise_level"] == level].sort_values("severity")
        color = cmap(i / max(len(levels) - 1, 1))
        ax.plot(line["severity"], line["mean"], marker="o", markersize=3, color=color, label=f"noise {level}")
        ax.fill_between(line["severity"], line["low"], line["high"], color=color, alpha=0.08)
    ax.set_xlabel("weather severity")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize=6, ncol=2)
    ax.grid(alpha=0.3)
    return fig


def density_data(frame: pd.DataFrame) -> pd.DataFrame:
    """Per agent, obstacle density and traffic density [per km of lane]: the share of episodes with a
    collision, with a 95% bootstrap CI."""
    rows = density_rows(frame)
    return mean_ci(rows.assign(collided=collided(rows)), ["agent", "obstacle_density", "traffic_density"], "collided")


def density_plot(data: pd.DataFrame):
    rows = _paper_agent_or_first(data)
    grid = rows.pivot_table(index="obstacle_density", columns="traffic_density", values="mean")
    fig, ax = new_figure(f"Fig. 7(b): collision rate over densities ({rows['agent'].iloc[0]})", size=(6.0, 5.0))
    image = ax.imshow(grid.to_numpy(), origin="lower", cmap="magma_r", vmin=0.0, vmax=1.0, aspect="auto")
    ax.set_xticks(range(grid.shape[1]), [f"{v:g}" for v in grid.columns], fontsize=7)
    ax.set_yticks(range(grid.shape[0]), [f"{v:g}" for v in grid.index], fontsize=7)
    for (i, j), value in np.ndenumerate(grid.to_numpy()):
        if np.isfinite(value):
            ax.text(
                j, i, f"{value:.2f}", ha="center", va="center", fontsize=6, color="white" if value > 0.5 else "black"
            )
    ax.set_xlabel("traffic density [vehicles/km]")
    ax.set_ylabel("obstacle density [obstacles/km]")
    fig.colorbar(image, ax=ax, label="share of episodes with a collision")
    return fig


def condition_data(frame: pd.DataFrame) -> pd.DataFrame:
    """Per agent and environment condition: mean success with its 95% bootstrap CI and standard deviation."""
    rows = condition_rows(frame)
    stats = mean_ci(rows, ["agent", "condition"], "success")
    stats["std"] = [
        float(rows[(rows["agent"] == a) & (rows["condition"] == c)]["success"].std(ddof=0))
        for a, c in zip(stats["agent"], stats["condition"], strict=True)
    ]
    return stats


def condition_plot(data: pd.DataFrame):
    fig, ax = new_figure("Fig. 7(c): success per environment condition (95% CI)")
    conditions = list(dict.fromkeys(data["condition"]))
    agents = ordered(data["agent"])
    for i, agent in enumerate(agents):
        rows = data[data["agent"] == agent].set_index("condition").reindex(conditions)
        x = np.arange(len(conditions)) + (i - (len(agents) - 1) / 2) * 0.12
        ax.errorbar(
            x,
            rows["mean"],
            yerr=[rows["mean"] - rows["low"], rows["high"] - rows["mean"]],
            fmt="o",
            capsize=4,
            color=agent_color(agent),
            label=agent,
        )
    ax.set_xticks(range(len(conditions)), conditions)
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize=7)
    ax.grid(axis="y", alpha=0.3)
    return fig


PANELS = [
    PanelSpec(
        "7a",
        "Success over weather severity and sensor noise",
        "multiline",
        "Success rate against weather severity (0-7), one line per sensor-noise level (0-7), weather kinds "
        "pooled, bands: 95% bootstrap CI over episodes; other agents in the CSV.",
        ("grid",),
        "a `grid` stage over weather × severity × noise level",
        severity_noise_data,
        severity_noise_plot,
        select=weather_noise_rows,
    ),
    PanelSpec(
        "7b",
        "Collision rate over obstacle and traffic density",
        "heatmap",
        "Share of episodes with a collision per obstacle × traffic density cell; intervals and other agents "
        "in the CSV.",
        ("grid",),
        "a `grid` stage over obstacle density × traffic density (0-9 each)",
        density_data,
        density_plot,
        select=density_rows,
    ),
    PanelSpec(
        "7c",
        "Success per environment condition",
        "error bars",
        "Mean success per environment condition with a 95% bootstrap CI over episodes (std in the CSV).",
        ("grid", "evaluate"),
        "a `grid` stage over environment conditions (records with `condition`)",
        condition_data,
        condition_plot,
        needs=("condition",),
        select=condition_rows,
    ),
]
