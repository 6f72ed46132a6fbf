"""Which `grid` records belong to which robustness grid.

A grid is one job of the suite file expanded into a job per cell; its records share the ``group`` that
reports/load.py adds. A group belongs to Fig. 7(a) when its cells vary weather severity or sensor noise, to
Fig. 7(b) when they vary obstacle or traffic density, and its records to Fig. 7(c) when their job set a
``condition`` (``condition_cell``). Records without those load-time columns (hand-made ones, older suites)
fall back to their values: a non-empty ``condition`` is Fig. 7(c)'s; the (obstacle, traffic) density
pair most records share is the base of Fig. 7(a), clear weather without noise is Fig. 7(b)'s.
"""

from __future__ import annotations

import pandas as pd

from urbanexp.reports.derived import stage_rows

WEATHER_NOISE_AXES = ("severity", "noise_level")
DENSITY_AXES = ("obstacle_density", "traffic_density")


def _unconditioned(frame: pd.DataFrame) -> pd.DataFrame:
    rows = stage_rows(frame, "grid")
    column = "condition_cell" if "condition_cell" in rows.columns else "condition"
    if column in rows.columns:
        rows = rows[rows[column].fillna("").astype(str) == ""]
    return rows


def _groups_varying(rows: pd.DataFrame, axes: tuple[str, ...]) -> pd.DataFrame:
    varying = [g for g, cells in rows.groupby("group") if any(cells[a].nunique() > 1 for a in axes)]
    return rows[rows["group"].isin(varying)]


def hazard_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """Grid records of groups that vary the scripted hazard (emergency handling for Fig. 4(c))."""
    rows = _unconditioned(frame)
    if "group" not in rows.columns or "hazard" not in rows.columns:
        return rows.iloc[0:0]
    return _groups_varying(rows, ("hazard",))


def base_densities(frame: pd.DataFrame) -> tuple[float, float] | None:
    """The (obstacle, traffic) density pair most unconditioned grid records share."""
    rows = _unconditioned(frame)
    if rows.empty:
        return None
    return tuple(float(v) for v in rows.groupby(list(DENSITY_AXES)).size().idxmax())


def weather_noise_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """Fig. 7(a)'s records: the severity × noise grid (weather kinds pooled)."""
    rows = _unconditioned(frame)
    if "group" in rows.columns:
        return _groups_varying(rows, WEATHER_NOISE_AXES)
    base = base_densities(frame)
    if base is None:
        return rows
    return rows[(rows["obstacle_density"] == base[0]) & (rows["traffic_density"] == base[1])]


def density_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """Fig. 7(b)'s records: the obstacle × traffic density grid."""
    rows = _unconditioned(frame)
    if "group" in rows.columns:
        return _groups_varying(rows, DENSITY_AXES)
    return rows[(rows["severity"] == 0) & (rows["noise_level"] == 0)]


def condition_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """Fig. 7(c)'s records: those whose job set an environment condition (sunny, rain, fog, night, ...)."""
    column = "condition_cell" if "condition_cell" in frame.columns else "condition"
    if column not in frame.columns:
        return frame.iloc[0:0]
    return frame[frame[column].fillna("").astype(str) != ""]
