"""Aggregates the panels share: means with bootstrap intervals per group, box-plot statistics, ratios.

A group whose episodes come from several training seeds (``train_seed``) gets the two-stage interval over
seeds and episodes (platform/stats.py ``seed_bootstrap_ci``): one seed is a draw, and an interval over its
episodes alone would say nothing about the next one."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib import cbook

from urbanexp.platform.stats import ratio_ci, seed_bootstrap_ci


def group_ci(group: pd.DataFrame, value: str) -> tuple[float, float, float]:
    """Mean of ``value`` over the group's rows and its 95% interval, over training seeds where it has several."""
    values = group[value].to_numpy(dtype=np.float64)
    seeds = group["train_seed"].to_numpy() if "train_seed" in group.columns else np.full(len(values), -1)
    return seed_bootstrap_ci(values, seeds)


def training_seeds(group: pd.DataFrame) -> int:
    """How many training seeds the group's rows come from (0: no trained policy)."""
    if "train_seed" not in group.columns:
        return 0
    seeds = group["train_seed"].to_numpy()
    return int(len(np.unique(seeds[seeds >= 0])))


def mean_ci(frame: pd.DataFrame, by: list[str], value: str) -> pd.DataFrame:
    """One row per group: ``mean``, ``low``, ``high`` (95% bootstrap over the group's rows, and over its
    training seeds where there are several), ``n`` finite values, ``seeds`` training seeds."""
    rows = []
    for key, group in frame.groupby(by, sort=True):
        key = key if isinstance(key, tuple) else (key,)
        values = group[value].to_numpy(dtype=np.float64)
        mean, low, high = group_ci(group, value)
        rows.append(
            {
                **dict(zip(by, key, strict=True)),
                "mean": mean,
                "low": low,
                "high": high,
                "n": int(np.isfinite(values).sum()),
                "seeds": training_seeds(group),
            }
        )
    return pd.DataFrame(rows, columns=[*by, "mean", "low", "high", "n", "seeds"])


def box_stats(frame: pd.DataFrame, by: str, value: str) -> pd.DataFrame:
    """Per group the box plot's numbers (matplotlib's: median, quartiles, 1.5 IQR whiskers) and the mean's 95% CI."""
    rows = []
    for key, group in frame.groupby(by, sort=True):
        values = group[value].to_numpy(dtype=np.float64)
        values = values[np.isfinite(values)]
        if len(values) == 0:
            continue
        stats = cbook.boxplot_stats(values)[0]
        mean, low, high = group_ci(group, value)
        rows.append(
            {
                by: key,
                "median": stats["med"],
                "q1": stats["q1"],
                "q3": stats["q3"],
                "whisker_low": stats["whislo"],
                "whisker_high": stats["whishi"],
                "mean": mean,
                "low": low,
                "high": high,
                "std": float(np.std(values)),
                "n": len(values),
            }
        )
    return pd.DataFrame(
        rows, columns=[by, "median", "q1", "q3", "whisker_low", "whisker_high", "mean", "low", "high", "std", "n"]
    )


def ratio_row(perturbed, clean) -> dict[str, float]:
    """mean(perturbed) / mean(clean) with its 95% bootstrap interval, and both sample sizes."""
    ratio, low, high = ratio_ci(perturbed, clean)
    return {
        "mean": ratio,
        "low": low,
        "high": high,
        "n": int(np.isfinite(np.asarray(perturbed, dtype=np.float64)).sum()),
        "n_clean": int(np.isfinite(np.asarray(clean, dtype=np.float64)).sum()),
    }
