"""Shared drawing: one colour per agent across every figure, bars with intervals, box plots from
precomputed statistics, radar charts, and figures as PNG or SVG bytes."""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

# Fixed so an agent keeps its colour in every panel, whichever agents a suite has.
AGENT_ORDER = ["ppo-gnn", "astar", "bc", "resnet-sl", "hrl", "sota-drl", "random"]


def agent_color(name: str) -> str:
    index = AGENT_ORDER.index(name) if name in AGENT_ORDER else len(AGENT_ORDER) + (hash(name) % 3)
    return f"C{index % 10}"


def ordered(names) -> list:
    """Agents (or variants) in the fixed order, unknown ones after it alphabetically."""
    names = list(dict.fromkeys(names))
    known = [n for n in AGENT_ORDER if n in names]
    return known + sorted(n for n in names if n not in AGENT_ORDER)


def new_figure(title: str, size=(6.4, 3.8), polar: bool = False):
    fig = plt.figure(figsize=size, dpi=110)
    ax = fig.add_subplot(111, polar=polar)
    ax.set_title(title, fontsize=10)
    return fig, ax


def bars_with_ci(ax, labels, means, lows, highs, colors=None, notes=None) -> None:
    """Bars with 95% interval whiskers; a NaN mean leaves a gap labelled 'no data'."""
    for i, (mean, low, high) in enumerate(zip(means, lows, highs, strict=True)):
        if not np.isfinite(mean):
            ax.text(i, 0.0, "no data", ha="center", va="bottom", fontsize=8)
            continue
        err = [[max(mean - low, 0.0)], [max(high - mean, 0.0)]] if np.isfinite(low) else None
        ax.bar(i, mean, color=(colors[i] if colors else f"C{i}"), yerr=err, capsize=5)
        if notes:
            ax.text(i, high if np.isfinite(high) else mean, notes[i], ha="center", va="bottom", fontsize=7)
    ax.set_xticks(range(len(labels)), labels, rotation=15 if len(labels) > 4 else 0)
    ax.set_xlim(-0.6, len(labels) - 0.4)
    ax.grid(axis="y", alpha=0.3)


def box_from_stats(ax, stats: pd.DataFrame, by: str) -> None:
    """A box plot drawn from ``aggregate.box_stats`` rows, with the mean and its 95% CI as a marker."""
    boxes = [
        {
            "label": row[by],
            "med": row["median"],
            "q1": row["q1"],
            "q3": row["q3"],
            "whislo": row["whisker_low"],
            "whishi": row["whisker_high"],
            "fliers": [],
        }
        for _, row in stats.iterrows()
    ]
    if not boxes:
        ax.text(0.5, 0.5, "no data", ha="center", transform=ax.transAxes)
        return
    parts = ax.bxp(boxes, showfliers=False, patch_artist=True)
    for patch, name in zip(parts["boxes"], stats[by], strict=True):
        patch.set_facecolor(agent_color(str(name)))
        patch.set_alpha(0.6)
    x = np.arange(1, len(boxes) + 1)
    ax.errorbar(
        x,
        stats["mean"],
        yerr=[stats["mean"] - stats["low"], stats["high"] - stats["mean"]],
        fmt="D",
        color="k",
        markersize=4,
        capsize=4,
        label="mean, 95% CI",
    )
    ax.legend(fontsize=7, loc="best")
    ax.grid(axis="y", alpha=0.3)


def radar(ax, axes_labels: list[str], series: dict[str, list[float]], colors: dict[str, str] | None = None) -> None:
    """One closed polygon per series over ``axes_labels`` (values in [0, 1]; NaN drawn at 0, marked n/a);
    colours by agent unless ``colors`` names them."""
    angles = np.linspace(0, 2 * np.pi, len(axes_labels), endpoint=False)
    closed = np.append(angles, angles[0])
    for name, values in series.items():
        v = np.nan_to_num(np.asarray(values, dtype=np.float64), nan=0.0)
        color = (colors or {}).get(name) or agent_color(name)
        ax.plot(closed, np.append(v, v[0]), color=color, lw=1.5, label=name)
        ax.fill(closed, np.append(v, v[0]), color=color, alpha=0.12)
    labels = [
        label + (" (n/a)" if all(not np.isfinite(s[i]) for s in series.values()) else "")
        for i, label in enumerate(axes_labels)
    ]
    ax.set_xticks(angles, labels, fontsize=8)
    ax.set_ylim(0.0, 1.0)
    ax.legend(fontsize=7, loc="upper right", bbox_to_anchor=(1.35, 1.1))


def figure_bytes(fig, fmt: str = "png") -> bytes:
    """The figure as PNG or SVG bytes; the figure is closed."""
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt)
    plt.close(fig)
    return buf.getvalue()
