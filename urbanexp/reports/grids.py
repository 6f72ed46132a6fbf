"""Which `grid` records belong to which robustness grid, read from the values the records carry.

Fig. 7(a)'s grid varies weather severity and sensor noise at fixed densities; Fig. 7(b)'s varies obstacle
and traffic density in clear weather without noise; Fig. 7(c)'s rows name an environment `condition`.
A record is placed by its values, not by its job, so a cell that two grids share (clear, no noise, base
densities) counts in both: it is the same condition.
"""

from __future__ import annotations

import pandas as pd

from urbanexp.reports.derived import stage_rows


def _unconditioned(frame: pd.DataFrame) -> pd.DataFrame:
    rows = stage_rows(frame, "grid")
    if "condition" in rows.columns:
        rows = rows[rows["condition"].fillna("").astype(str) == ""]
    return rows


def base_densities(frame: pd.DataFrame) -> tuple[float, float] | None:
    """The (obstacle, traffic) density pair most grid records share: the weather × noise grid's."""
    rows = _unconditioned(frame)
    if rows.empty:
        return None
    pairs = rows.groupby(["obstacle_density", "traffic_density"]).size()
    return tuple(float(v) for v in pairs.idxmax())


def weather_noise_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """Grid records at the base densities: Fig. 7(a)'s severity × noise grid (weather kinds pooled)."""
    rows, base = _unconditioned(frame), base_densities(frame)
    if base is None:
        return rows
    return rows[(rows["obstacle_density"] == base[0]) & (rows["traffic_density"] == base[1])]


def density_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """Grid records in clear weather without sensor noise: Fig. 7(b)'s obstacle × traffic density grid."""
    rows = _unconditioned(frame)
    return rows[(rows["severity"] == 0) & (rows["noise_level"] == 0)]


def condition_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """Records that name an environment condition (sunny, rain, fog, night, ...), any stage: Fig. 7(c)."""
    if "condition" not in frame.columns:
        return frame.iloc[0:0]
    return frame[frame["condition"].fillna("").astype(str) != ""]
