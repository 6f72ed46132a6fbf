"""Turning finished episodes into EpisodeRecord rows (schema: urbanexp.platform.records)."""

from __future__ import annotations

import pandas as pd

from urbanexp.pipelines.rollout import FinishedEpisode
from urbanexp.platform.records import CONTEXT_COLUMNS, EPISODE_COLUMNS, METRIC_UNITS


def town_label(town: dict) -> str:
    if town["layout"] == "grid":
        return f"grid-{town['rows']}x{town['cols']}"
    return town["layout"]


def episodes_frame(episodes: list[FinishedEpisode], context: dict, scenario: dict,
                   seed_index: dict[int, int]) -> pd.DataFrame:
    """One row per episode with every EPISODE_COLUMNS column, typed as the schema says."""
    params = scenario["params"]
    noise_level = max(int(v) for v in params["noise"]["level"].values())
    base = {**context, "scenario": scenario["name"], "town": town_label(params["town"]),
            "weather": params["weather"]["kind"], "severity": int(params["weather"]["severity"]),
            "noise_level": noise_level, "traffic_density": float(params["traffic_density"]),
            "obstacle_density": float(params["obstacle_density"]), "hazard": params["hazard"]}
    rows = [{**base, "seed": e.seed, "episode_index": seed_index[e.seed], "termination": e.termination,
             "episode_return": e.episode_return, **{m: float(e.metrics[m]) for m in METRIC_UNITS}} for e in episodes]
    frame = pd.DataFrame(rows, columns=EPISODE_COLUMNS)
    dtypes = {name: dtype for name, (dtype, _) in CONTEXT_COLUMNS.items()}
    dtypes.update({m: "float64" for m in METRIC_UNITS})
    return frame.astype(dtypes)
