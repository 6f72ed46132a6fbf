"""Per-episode quantities the figures share, defined once from EpisodeRecord columns, and stage selection.

Columns added by the suite stages (``stage``, ``variant``, ``condition``, ``complexity_index``, the
``kpi_*`` metrics) may be missing from older records: a missing column means its stage did not run.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

# The four safety KPIs of Fig. 4(c), as the stages write them (fractions in [0, 1], NaN where not applicable).
KPI_COLUMNS = {
    "kpi_policy_compliance": "policy compliance",
    "kpi_mitigation": "mitigation",
    "kpi_emergency_handling": "emergency handling",
    "kpi_early_response": "early response",
}
# The agent that stands for the paper's method, compared against every other agent.
PAPER_AGENT = "ppo-gnn"
# Records without a `stage` column come from suites before the stages existed: plain evaluation jobs.
DEFAULT_STAGE = "evaluate"


def stage_rows(frame: pd.DataFrame, stage: str) -> pd.DataFrame:
    """The records of one suite stage (evaluate, grid, transfer, ablation, adapt)."""
    if "stage" not in frame.columns:
        return frame if stage == DEFAULT_STAGE else frame.iloc[0:0]
    return frame[frame["stage"] == stage]


def has_values(frame: pd.DataFrame, column: str) -> bool:
    """Whether ``column`` exists and holds at least one finite (or non-empty) value."""
    if column not in frame.columns or frame.empty:
        return False
    values = frame[column]
    if pd.api.types.is_numeric_dtype(values):
        return bool(np.isfinite(values.to_numpy(dtype=np.float64)).any())
    return bool((values.fillna("").astype(str) != "").any())


# Episodes that covered less of their route than this have no meaningful path length per metre of route.
MIN_ROUTE_COVERED = 0.05


def normalized_path_length(frame: pd.DataFrame) -> pd.Series:
    """Distance driven per metre of planned route covered, path / (route length × route completion) [-]:
    1 for driving exactly the route, for a finished episode or one cut short; NaN below 5% covered."""
    covered = frame["route_length"] * frame["route_completion"]
    return frame["path_length"] / covered.where(frame["route_completion"] >= MIN_ROUTE_COVERED)


def spl(frame: pd.DataFrame) -> pd.Series:
    """Success weighted by path length (SPL, Anderson et al. 2018): success × route / max(path, route), in [0, 1]."""
    longest = np.maximum(frame["path_length"], frame["route_length"])
    return (frame["success"] * frame["route_length"] / longest.where(longest > 0)).fillna(0.0)


def efficiency(frame: pd.DataFrame) -> pd.Series:
    """The records' ``route_efficiency`` (the env's, docs/records.md) where they have it, else SPL."""
    return frame["route_efficiency"] if "route_efficiency" in frame.columns else spl(frame)


def safety_score(frame: pd.DataFrame) -> pd.Series:
    """Mean of the safety KPIs an episode has; where it has none, 1 for a collision-free episode, else 0."""
    kpis = [c for c in KPI_COLUMNS if c in frame.columns]
    clean = (frame["collisions"] <= 0).astype(np.float64)
    if not kpis:
        return clean
    return frame[kpis].mean(axis=1, skipna=True).fillna(clean)


def smoothness(frame: pd.DataFrame) -> pd.Series:
    """1 / (1 + mean |jerk| [m/s³]), in (0, 1]: 1 for constant acceleration."""
    return 1.0 / (1.0 + frame["mean_abs_jerk"].abs())


def collided(frame: pd.DataFrame) -> pd.Series:
    """1 for an episode with at least one collision, else 0."""
    return (frame["collisions"] > 0).astype(np.float64)
