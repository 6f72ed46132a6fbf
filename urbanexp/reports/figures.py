"""Figures of the paper, drawn from episode records. Fig. 3(a): average route completion time per method."""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from urbanexp.reports.stats import bootstrap_ci  # noqa: E402


def completion_time_figure(frame: pd.DataFrame) -> bytes:
    """PNG of mean completion time [s] of *successful* episodes per agent, with 95% bootstrap intervals."""
    agents = sorted(frame["agent"].unique())
    fig, ax = plt.subplots(figsize=(6.4, 3.8), dpi=120)
    for i, agent in enumerate(agents):
        rows = frame[frame["agent"] == agent]
        ok = rows[rows["success"] > 0.5]
        mean, lo, hi = bootstrap_ci(ok["completion_time"])
        if np.isfinite(mean):
            ax.bar(i, mean, color=f"C{i}", yerr=[[mean - lo], [hi - mean]], capsize=6)
            ax.text(i, hi, f"{mean:.1f} s\n({len(ok)}/{len(rows)} succeeded)", ha="center", va="bottom", fontsize=8)
        else:
            ax.text(i, 0.0, f"no successful\nepisode (0/{len(rows)})", ha="center", va="bottom", fontsize=8)
    ax.set_xticks(range(len(agents)), agents)
    ax.set_ylabel("route completion time [s]")
    ax.set_title("Fig. 3(a): average route completion time (successful episodes, 95% CI)")
    ax.set_xlim(-0.6, len(agents) - 0.4)
    ax.set_ylim(bottom=0.0, top=max(ax.get_ylim()[1] * 1.25, 1.0))
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()
