"""Fig. 3, route efficiency: (a) completion time, (b) normalized path length, (c) energy on the 15 most
complex episodes."""

from __future__ import annotations

import numpy as np
import pandas as pd

from urbanexp.reports.aggregate import box_stats, mean_ci
from urbanexp.reports.derived import normalized_path_length
from urbanexp.reports.panels import PanelSpec
from urbanexp.reports.plotting import agent_color, bars_with_ci, box_from_stats, new_figure, ordered

COMPLEX_EPISODES = 15  # the paper's "15 representative high-complexity scenarios"


def completion_time_data(frame: pd.DataFrame) -> pd.DataFrame:
    """Per agent: mean completion time [s] of successful episodes with its 95% CI, successes and episodes."""
    ok = frame[frame["success"] > 0.5]
    stats = mean_ci(ok, ["agent"], "completion_time").set_index("agent")
    out = pd.DataFrame({"agent": ordered(frame["agent"])})
    out["episodes"] = out["agent"].map(frame.groupby("agent").size())
    out["successes"] = out["agent"].map(ok.groupby("agent").size()).fillna(0).astype(int)
    for col in ("mean", "low", "high"):
        out[col] = out["agent"].map(stats[col]) if len(stats) else np.nan
    return out


def completion_time_plot(data: pd.DataFrame):
    fig, ax = new_figure("Fig. 3(a): route completion time (successful episodes, 95% CI)")
    notes = [
        f"{m:.1f} s\n{s}/{n} ok" if np.isfinite(m) else f"0/{n} ok"
        for m, s, n in zip(data["mean"], data["successes"], data["episodes"], strict=True)
    ]
    bars_with_ci(
        ax, list(data["agent"]), data["mean"], data["low"], data["high"], [agent_color(a) for a in data["agent"]], notes
    )
    ax.set_ylabel("completion time [s]")
    ax.set_ylim(bottom=0.0, top=max(ax.get_ylim()[1] * 1.25, 1.0))
    return fig


def path_length_data(frame: pd.DataFrame) -> pd.DataFrame:
    """Per agent: box-plot statistics of the normalized path length (path per metre of route covered) over
    every episode, with the mean's 95% CI; and the path length [m] of the successful episodes (mean, CI,
    std, median; NaN for an agent without one), which the paper's 540 ± 13 m is about."""
    stats = box_stats(frame.assign(normalized_path_length=normalized_path_length), "agent", "normalized_path_length")
    metres = box_stats(frame[frame["success"] > 0.5], "agent", "path_length").set_index("agent")
    metres = metres.reindex(stats["agent"])
    stats["path_length_mean_m"] = stats["agent"].map(metres["mean"])
    stats["path_length_low_m"] = stats["agent"].map(metres["low"])
    stats["path_length_high_m"] = stats["agent"].map(metres["high"])
    stats["path_length_std_m"] = stats["agent"].map(metres["std"])
    stats["path_length_median_m"] = stats["agent"].map(metres["median"])
    return stats.set_index("agent").loc[ordered(stats["agent"])].reset_index()


def path_length_plot(data: pd.DataFrame):
    fig, ax = new_figure("Fig. 3(b): normalized path length")
    box_from_stats(ax, data, "agent")
    ax.axhline(1.0, color="grey", lw=0.8, ls="--")
    ax.set_ylabel("path per metre of route covered [-]")
    return fig


def energy_data(frame: pd.DataFrame) -> pd.DataFrame:
    """Energy [kJ] of each agent on the 15 most complex episodes (by ``complexity_index``) that every agent
    drove; each agent's mean over them with its 95% CI in ``agent_mean``/``agent_low``/``agent_high``."""
    per_seed = frame.groupby(["seed", "agent"], as_index=False).agg(
        energy=("energy", "mean"), complexity_index=("complexity_index", "mean")
    )
    agents = per_seed["agent"].nunique()
    shared = per_seed.groupby("seed").filter(lambda g: g["agent"].nunique() == agents)
    complexity = shared.groupby("seed")["complexity_index"].mean().sort_values(ascending=False)
    top = complexity.index[:COMPLEX_EPISODES]
    out = shared[shared["seed"].isin(top)].copy()
    out["rank"] = out["seed"].map({s: i for i, s in enumerate(top)})
    means = mean_ci(out, ["agent"], "energy").set_index("agent")
    for col in ("mean", "low", "high"):
        out[f"agent_{col}"] = out["agent"].map(means[col])
    return out.sort_values(["rank", "agent"]).reset_index(drop=True)


def energy_plot(data: pd.DataFrame):
    fig, ax = new_figure("Fig. 3(c): energy on the most complex episodes", size=(8.0, 3.8))
    agents = ordered(data["agent"])
    width = 0.8 / len(agents)
    ranks = sorted(data["rank"].unique())
    for i, agent in enumerate(agents):
        rows = data[data["agent"] == agent].set_index("rank").reindex(ranks)
        m, lo, hi = rows[["agent_mean", "agent_low", "agent_high"]].iloc[0]
        ax.bar(
            np.arange(len(ranks)) + (i - (len(agents) - 1) / 2) * width,
            rows["energy"],
            width,
            color=agent_color(agent),
            label=f"{agent}: {m:.1f} kJ [{lo:.1f}, {hi:.1f}]",
        )
    ax.set_xticks(range(len(ranks)), [f"#{r + 1}" for r in ranks], fontsize=7)
    ax.set_xlabel("episode, most complex first")
    ax.set_ylabel("energy [kJ]")
    ax.legend(fontsize=7, title="mean over these episodes, 95% CI", title_fontsize=7)
    ax.grid(axis="y", alpha=0.3)
    return fig


PANELS = [
    PanelSpec(
        "3a",
        "Average route completion time",
        "bars",
        "Mean route completion time [s] of successful episodes per agent, 95% bootstrap CI over episodes.",
        ("evaluate",),
        "the suite's `evaluate` jobs (one per agent)",
        completion_time_data,
        completion_time_plot,
    ),
    PanelSpec(
        "3b",
        "Normalized path length",
        "box plot",
        "Distance driven over the planned route's length for successful episodes; box: quartiles, "
        "whiskers 1.5 IQR, diamond: mean with 95% bootstrap CI over episodes.",
        ("evaluate",),
        "the suite's `evaluate` jobs (one per agent)",
        path_length_data,
        path_length_plot,
    ),
    PanelSpec(
        "3c",
        "Energy on the 15 most complex episodes",
        "grouped bars",
        "Energy [kJ] per episode on the 15 shared episode seeds with the highest complexity index; "
        "the legend gives each agent's mean with 95% bootstrap CI over these episodes.",
        ("evaluate",),
        "`evaluate` jobs whose records carry `complexity_index` (the stages' env context)",
        energy_data,
        energy_plot,
        needs=("complexity_index",),
    ),
]
