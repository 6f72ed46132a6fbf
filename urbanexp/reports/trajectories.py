"""Trajectory overlay: every agent's path on the same seeded episode, drawn over the town.

The positions, the route and the town raster come from the replays that pipelines/replay.py logs to the
suite run (``replays/``); this module only draws them.
"""

from __future__ import annotations

import io

import numpy as np
import pandas as pd

from urbanexp.reports.plotting import agent_color, new_figure, ordered


def overlay_plot(trajectories: pd.DataFrame, town_png: bytes | None, extent: list[float] | None):
    """Each agent's ego path (``kind == "ego"``: x, y [m]) and the planned route over the town raster."""
    first = trajectories.iloc[0]
    fig, ax = new_figure(f"Trajectories on {first['scenario']}, seed {first['seed']}", size=(6.4, 6.4))
    if town_png is not None and extent is not None:
        from PIL import Image

        ax.imshow(np.asarray(Image.open(io.BytesIO(town_png)).convert("RGB")), extent=extent, interpolation="nearest")
    route = trajectories[trajectories["kind"] == "route"]
    ax.plot(route["x"], route["y"], color="#f5f5f5", lw=6, alpha=0.45, label="planned route")
    egos = trajectories[trajectories["kind"] == "ego"]
    for agent in ordered(egos["agent"]):
        path = egos[egos["agent"] == agent].sort_values("step")
        ending = path["termination"].iloc[-1]
        ax.plot(path["x"], path["y"], color=agent_color(agent), lw=1.8, label=f"{agent} ({ending})")
        ax.plot(path["x"].iloc[-1], path["y"].iloc[-1], marker="o", color=agent_color(agent), markeredgecolor="k")
    if extent is not None:
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
    else:
        ax.invert_yaxis()  # y grows downwards, as in highway-env
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7, loc="upper right")
    return fig
