"""Fig. 6, ablations: (a) route efficiency over training with and without the GNN, (b) safety score per
variant, (c) planning KPIs per variant."""

from __future__ import annotations

import numpy as np
import pandas as pd

from urbanexp.platform.stats import bootstrap_ci
from urbanexp.reports.aggregate import mean_ci
from urbanexp.reports.derived import PAPER_AGENT, efficiency, safety_score, smoothness, stage_rows
from urbanexp.reports.panels import PanelSpec
from urbanexp.reports.plotting import bars_with_ci, new_figure, radar

# Training curves: the stages' route efficiency where logged, else route completion (both fractions).
CURVE_METRICS = ("charts/route_efficiency", "charts/route_completion")
VARIANT_ORDER = ["full", "no-gnn", "no-multimodal", "no-aux", "no-shaping", "no-curriculum"]
PLANNING_KPIS = ["efficiency", "safety", "robustness", "generalization", "smoothness"]


def variant_color(name: str) -> str:
    """One colour per ablation variant in all three panels."""
    return f"C{VARIANT_ORDER.index(name) if name in VARIANT_ORDER else len(VARIANT_ORDER)}"


def variants(names) -> list[str]:
    names = list(dict.fromkeys(names))
    return [v for v in VARIANT_ORDER if v in names] + sorted(v for v in names if v not in VARIANT_ORDER)


def curve_data(histories: pd.DataFrame) -> pd.DataFrame:
    """Per variant and logged step: mean route efficiency over training seeds with a 95% bootstrap CI over
    seeds (``seeds`` counts them), from ppo-gnn's training runs of an ablation stage. Training jobs outside
    an ablation (trained for other budgets) never join a variant's curve; without an ablation they are drawn
    one curve per job, labelled by the job's name."""
    rows = histories[histories["agent"] == PAPER_AGENT]
    ablated = rows["variant"] != ""
    rows = rows[ablated] if ablated.any() else rows.assign(variant=rows["job"])
    metric = next((m for m in CURVE_METRICS if (rows["metric"] == m).any()), None)
    if metric is None:
        return pd.DataFrame(columns=["variant", "step", "mean", "low", "high", "seeds", "metric"])
    rows = rows[rows["metric"] == metric]
    out = []
    for (variant, step), group in rows.groupby(["variant", "step"], sort=True):
        mean, low, high = bootstrap_ci(group["value"])
        out.append(
            {
                "variant": variant,
                "step": int(step),
                "mean": mean,
                "low": low,
                "high": high,
                "seeds": group["run_id"].nunique(),
                "metric": metric,
            }
        )
    return pd.DataFrame(out)


def curve_plot(data: pd.DataFrame):
    fig, ax = new_figure("Fig. 6(a): route efficiency over training (mean and 95% CI over seeds)")
    for variant in variants(data["variant"]):
        rows, color = data[data["variant"] == variant], variant_color(variant)
        seeds = int(rows["seeds"].max())
        label = f"{variant} ({seeds} seed{'s' if seeds != 1 else ''})"
        # Markers: a run logged once (a short ablation) is a point, which a bare line would not show.
        ax.plot(rows["step"], rows["mean"], color=color, marker="o", markersize=3, label=label)
        ax.fill_between(rows["step"], rows["low"], rows["high"], color=color, alpha=0.2)
    ax.set_xlabel("environment steps")
    ax.set_ylabel(data["metric"].iloc[0].split("/")[-1].replace("_", " "))
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return fig


def safety_data(frame: pd.DataFrame) -> pd.DataFrame:
    """Per ablation variant: mean safety score (docs/report.md) with a 95% bootstrap CI over episodes."""
    rows = stage_rows(frame, "ablation")
    stats = mean_ci(rows.assign(safety=safety_score(rows)), ["variant"], "safety")
    return stats.set_index("variant").loc[variants(stats["variant"])].reset_index()


def safety_plot(data: pd.DataFrame):
    fig, ax = new_figure("Fig. 6(b): safety score per ablation (95% CI)")
    bars_with_ci(
        ax,
        list(data["variant"]),
        data["mean"],
        data["low"],
        data["high"],
        [variant_color(v) for v in data["variant"]],
        [f"{m:.2f}" for m in data["mean"]],
    )
    ax.set_ylabel("safety score [0-1]")
    ax.set_ylim(0.0, 1.1)
    return fig


def planning_kpi_data(frame: pd.DataFrame) -> pd.DataFrame:
    """Per variant, five planning KPIs in [0, 1] with 95% CIs: efficiency (route efficiency, else SPL), safety
    score, robustness (route completion with noise or weather over without, capped at 1), generalization
    (route completion in `transfer` records of that variant) and smoothness (1 / (1 + mean |jerk|))."""
    rows = stage_rows(frame, "ablation")
    transfer = stage_rows(frame, "transfer")
    out = []
    for variant, episodes in rows.groupby("variant"):
        perturbed = (episodes["noise_level"] > 0) | (episodes["severity"] > 0)
        clean_rc, pert_rc = episodes[~perturbed]["route_completion"], episodes[perturbed]["route_completion"]
        robust = (
            (min(pert_rc.mean() / clean_rc.mean(), 1.0), np.nan, np.nan)
            if len(pert_rc) and len(clean_rc) and clean_rc.mean() > 0
            else (np.nan, np.nan, np.nan)
        )
        general = transfer[transfer["variant"] == variant]["route_completion"] if "variant" in transfer else []
        values = {
            "efficiency": bootstrap_ci(efficiency(episodes)),
            "safety": bootstrap_ci(safety_score(episodes)),
            "robustness": robust,
            "generalization": bootstrap_ci(general),
            "smoothness": bootstrap_ci(smoothness(episodes)),
        }
        for kpi, (mean, low, high) in values.items():
            out.append({"variant": variant, "kpi": kpi, "mean": mean, "low": low, "high": high, "n": len(episodes)})
    return pd.DataFrame(out, columns=["variant", "kpi", "mean", "low", "high", "n"])


def planning_kpi_plot(data: pd.DataFrame):
    fig, ax = new_figure("Fig. 6(c): planning KPIs per ablation", size=(5.6, 4.4), polar=True)
    series = {
        v: [data[(data["variant"] == v) & (data["kpi"] == k)]["mean"].mean() for k in PLANNING_KPIS]
        for v in variants(data["variant"])
    }
    radar(ax, PLANNING_KPIS, series, {v: variant_color(v) for v in series})
    return fig


PANELS = [
    PanelSpec(
        "6a",
        "Route efficiency over training, with and without the GNN",
        "lines with bands",
        "Route efficiency logged during ppo-gnn training per ablation variant: mean over training seeds "
        "with a 95% bootstrap CI over seeds.",
        ("train",),
        "an `ablation` stage training the `full` and `no-gnn` variants over several seeds",
        curve_data,
        curve_plot,
        source="histories",
    ),
    PanelSpec(
        "6b",
        "Safety score per ablation",
        "bars",
        "Safety score (mean of the safety KPIs, or collision-free where an episode has none) per "
        "ablation variant, 95% bootstrap CI over episodes.",
        ("ablation",),
        "an `ablation` stage (variants of ppo-gnn trained and evaluated)",
        safety_data,
        safety_plot,
        needs=("variant",),
    ),
    PanelSpec(
        "6c",
        "Planning KPIs per ablation",
        "radar",
        "Efficiency, safety, robustness, generalization and smoothness per ablation variant, each in "
        "[0, 1] (definitions in docs/report.md); intervals in the CSV.",
        ("ablation",),
        "an `ablation` stage (variants of ppo-gnn trained and evaluated)",
        planning_kpi_data,
        planning_kpi_plot,
        needs=("variant",),
    ),
]
