"""Fig. 5, robustness: (a) transfer success on unseen towns, (b) reward share per unseen town, (c) stability
under each perturbation."""

from __future__ import annotations

import numpy as np
import pandas as pd

from urbanexp.reports.aggregate import box_stats, ratio_row
from urbanexp.reports.derived import PAPER_AGENT, stage_rows
from urbanexp.reports.grids import base_densities, condition_rows, density_rows, weather_noise_rows
from urbanexp.reports.panels import PanelSpec
from urbanexp.reports.plotting import agent_color, box_from_stats, new_figure, ordered

# Performance in the stability index: route completion, a fraction that still moves at small budgets.
STABILITY_METRIC = "route_completion"


def transfer_data(frame: pd.DataFrame) -> pd.DataFrame:
    """Per agent: box-plot statistics of the success rate of each (held-out town, evaluation run) cell."""
    rows = stage_rows(frame, "transfer")
    cells = rows.groupby(["agent", "town", "run_id" if "run_id" in rows else "job"], as_index=False)["success"].mean()
    stats = box_stats(cells, "agent", "success")
    return stats.set_index("agent").loc[ordered(stats["agent"])].reset_index()


def transfer_plot(data: pd.DataFrame):
    fig, ax = new_figure("Fig. 5(a): transfer success on unseen towns")
    box_from_stats(ax, data, "agent")
    ax.set_ylabel("success rate per town [-]")
    ax.set_ylim(-0.05, 1.05)
    return fig


def reward_share_data(frame: pd.DataFrame) -> pd.DataFrame:
    """Per agent and unseen town: the mean episode return, min-max normalized over that agent's transfer
    episodes, as a share of the sum over towns (``share``, fractions summing to 1 per agent)."""
    rows = stage_rows(frame, "transfer")
    out = []
    for agent, episodes in rows.groupby("agent"):
        low, high = episodes["episode_return"].min(), episodes["episode_return"].max()
        span = high - low if high > low else 1.0
        norm = ((episodes["episode_return"] - low) / span).groupby(episodes["town"]).mean()
        total = norm.sum()
        for town, value in norm.items():
            share = value / total if total > 0 else 1.0 / len(norm)
            out.append(
                {
                    "agent": agent,
                    "town": town,
                    "normalized_reward": value,
                    "share": share,
                    "n": int((episodes["town"] == town).sum()),
                }
            )
    return pd.DataFrame(out, columns=["agent", "town", "normalized_reward", "share", "n"])


def reward_share_plot(data: pd.DataFrame):
    agents = ordered(data["agent"])
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(agents), figsize=(3.0 * len(agents), 3.2), dpi=110, squeeze=False)
    towns = sorted(data["town"].unique())
    colors = {t: f"C{i % 10}" for i, t in enumerate(towns)}
    for ax, agent in zip(axes[0], agents, strict=True):
        rows = data[data["agent"] == agent].set_index("town").reindex(towns).dropna(subset=["share"])
        ax.pie(
            rows["share"],
            labels=[f"{t}\n{s:.0%}" for t, s in rows["share"].items()],
            colors=[colors[t] for t in rows.index],
            textprops={"fontsize": 7},
        )
        ax.set_title(agent, fontsize=9)
    fig.suptitle("Fig. 5(b): normalized reward share per unseen town", fontsize=10)
    return fig


def perturbation_rows(frame: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """The records of each perturbation type the stability index compares against clean driving."""
    weather_noise = weather_noise_rows(frame)
    density = density_rows(frame)
    base = base_densities(frame)
    if base is not None:
        density = density[(density["obstacle_density"] > base[0]) | (density["traffic_density"] > base[1])]
    conditions = condition_rows(frame)
    return {
        "sensor noise": weather_noise[(weather_noise["severity"] == 0) & (weather_noise["noise_level"] > 0)],
        "weather": weather_noise[(weather_noise["severity"] > 0) & (weather_noise["noise_level"] == 0)],
        "density": density,
        "unseen towns": stage_rows(frame, "transfer"),
        "conditions": conditions[conditions["condition"] != "sunny"] if not conditions.empty else conditions,
    }


def stability_data(frame: pd.DataFrame) -> pd.DataFrame:
    """Per agent and perturbation type: stability index = mean route completion under the perturbation over
    mean route completion of the agent's clean `evaluate` episodes, with a 95% bootstrap CI."""
    clean = stage_rows(frame, "evaluate")
    if "noise_level" in clean.columns:
        clean = clean[(clean["noise_level"] == 0) & (clean["severity"] == 0)]
    out = []
    for kind, rows in perturbation_rows(frame).items():
        for agent, perturbed in rows.groupby("agent"):
            reference = clean[clean["agent"] == agent][STABILITY_METRIC]
            if len(reference):
                out.append({"agent": agent, "perturbation": kind, **ratio_row(perturbed[STABILITY_METRIC], reference)})
    return pd.DataFrame(out, columns=["agent", "perturbation", "mean", "low", "high", "n", "n_clean"])


def stability_plot(data: pd.DataFrame):
    fig, ax = new_figure("Fig. 5(c): stability index per perturbation", size=(7.2, 3.8))
    kinds = list(dict.fromkeys(data["perturbation"]))
    agents = ordered(data["agent"])
    width = 0.8 / len(agents)
    for i, agent in enumerate(agents):
        rows = data[data["agent"] == agent].set_index("perturbation").reindex(kinds)
        x = np.arange(len(kinds)) + (i - (len(agents) - 1) / 2) * width
        err = [(rows["mean"] - rows["low"]).clip(lower=0), (rows["high"] - rows["mean"]).clip(lower=0)]
        ax.bar(x, rows["mean"], width, yerr=err, capsize=3, color=agent_color(agent), alpha=0.75, label=agent)
        ax.plot(
            np.arange(len(kinds)),
            rows["mean"].expanding().mean(),
            color=agent_color(agent),
            marker="o",
            lw=1.2,
            markersize=3,
        )
    ax.axhline(1.0, color="grey", lw=0.8, ls="--")
    ax.set_xticks(range(len(kinds)), kinds, fontsize=8)
    ax.set_ylabel("perturbed / clean route completion")
    ax.legend(fontsize=7, title="bars: index, line: running mean", title_fontsize=7)
    ax.grid(axis="y", alpha=0.3)
    return fig


PANELS = [
    PanelSpec(
        "5a",
        "Transfer success on unseen towns",
        "box plot",
        "Success rate per held-out town and evaluation run; box: quartiles, diamond: mean with 95% "
        "bootstrap CI over those cells.",
        ("transfer",),
        "a `transfer` stage (trained policies on the held-out towns)",
        transfer_data,
        transfer_plot,
    ),
    PanelSpec(
        "5b",
        "Reward share per unseen town",
        "pie",
        "Each unseen town's share of the agent's min-max normalized mean episode return.",
        ("transfer",),
        "a `transfer` stage (trained policies on the held-out towns)",
        reward_share_data,
        reward_share_plot,
    ),
    PanelSpec(
        "5c",
        "Stability under perturbations",
        "bars and line",
        f"Stability index: mean {STABILITY_METRIC} under each perturbation over the agent's clean "
        f"`evaluate` episodes, 95% bootstrap CI; {PAPER_AGENT} is the paper's method.",
        ("evaluate", "grid", "transfer"),
        "`grid` stages (noise, weather, density, conditions) and a `transfer` stage beside the clean `evaluate` jobs",
        stability_data,
        stability_plot,
    ),
]
