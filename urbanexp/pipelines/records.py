"""Turning finished episodes into EpisodeRecord rows (schema: urbanexp.platform.records)."""

from __future__ import annotations

import pandas as pd

from urbanexp.pipelines.rollout import FinishedEpisode
from urbanexp.platform.records import CONTEXT_COLUMNS, ENV_CONTEXT_COLUMNS, EPISODE_COLUMNS, METRIC_UNITS


def episodes_frame(episodes: list[FinishedEpisode], context: dict, seed_index: dict[int, int]) -> pd.DataFrame:
    """One row per episode with every EPISODE_COLUMNS column, typed as the schema says.

    ``context`` holds the job's columns (JOB_CONTEXT_COLUMNS); each episode's ENV_CONTEXT_COLUMNS come
    from the env, so randomized episodes are recorded as they were. An empty ``condition`` becomes the
    episode's weather kind.
    """
    rows = [
        {
            **context,
            "condition": context.get("condition") or e.context["weather"],
            **{k: e.context[k] for k in ENV_CONTEXT_COLUMNS},
            "seed": e.seed,
            "episode_index": seed_index[e.seed],
            "termination": e.termination,
            "episode_return": e.episode_return,
            **{m: float(e.metrics[m]) for m in METRIC_UNITS},
        }
        for e in episodes
    ]
    frame = pd.DataFrame(rows, columns=EPISODE_COLUMNS)
    dtypes = {name: dtype for name, (dtype, _) in CONTEXT_COLUMNS.items()}
    dtypes.update({m: "float64" for m in METRIC_UNITS})
    return frame.astype(dtypes)
