"""Statistics over episode records: percentile-bootstrap intervals, and rliable's IQM and probability of
improvement with stratified bootstrap intervals.

rliable (Agarwal et al., 2021) gives the statistics themselves (``rliable.metrics``); its interval helper
(``rliable.library``) imports ``arch``, whose releases that rliable accepts (< 8) do not import beside
pandas 3, so the stratified bootstrap that library would run is done here: runs are resampled within
each task, as rliable's ``StratifiedBootstrap`` does, and the percentile interval is taken.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from rliable import metrics as rly_metrics


def bootstrap_ci(values, level: float = 0.95, resamples: int = 2000, seed: int = 0) -> tuple[float, float, float]:
    """Mean and the ``level`` percentile-bootstrap interval over episodes; NaNs for no data."""
    x = _finite(values)
    if len(x) == 0:
        return (np.nan, np.nan, np.nan)
    if len(x) == 1:
        return (float(x[0]), float(x[0]), float(x[0]))
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, len(x), (resamples, len(x)))].mean(axis=1)
    alpha = (1.0 - level) / 2.0
    return float(x.mean()), float(np.quantile(means, alpha)), float(np.quantile(means, 1.0 - alpha))


def ratio_ci(numerator, denominator, level: float = 0.95, resamples: int = 2000, seed: int = 0):
    """mean(numerator) / mean(denominator) and its percentile-bootstrap interval (both samples resampled
    independently); NaNs for no data or a zero denominator mean."""
    a, b = _finite(numerator), _finite(denominator)
    if len(a) == 0 or len(b) == 0 or b.mean() == 0:
        return (np.nan, np.nan, np.nan)
    rng = np.random.default_rng(seed)
    num = a[rng.integers(0, len(a), (resamples, len(a)))].mean(axis=1)
    den = b[rng.integers(0, len(b), (resamples, len(b)))].mean(axis=1)
    ratios = np.divide(num, den, out=np.full(resamples, np.nan), where=den != 0)
    ratios = ratios[np.isfinite(ratios)]
    alpha = (1.0 - level) / 2.0
    point = float(a.mean() / b.mean())
    if len(ratios) == 0:
        return (point, np.nan, np.nan)
    return point, float(np.quantile(ratios, alpha)), float(np.quantile(ratios, 1.0 - alpha))


def stratified_bootstrap(
    statistic: Callable[..., float],
    *samples: Sequence[np.ndarray],
    level: float = 0.95,
    resamples: int = 2000,
    seed: int = 0,
) -> tuple[float, float, float]:
    """``statistic(*samples)`` and its percentile interval, each sample a list of per-task score arrays
    (runs of one task may differ in number); runs are resampled with replacement within each task."""
    point = float(statistic(*samples))
    rng = np.random.default_rng(seed)
    draws = np.empty(resamples)
    for r in range(resamples):
        resampled = [[task[rng.integers(0, len(task), len(task))] for task in sample] for sample in samples]
        draws[r] = statistic(*resampled)
    alpha = (1.0 - level) / 2.0
    return point, float(np.quantile(draws, alpha)), float(np.quantile(draws, 1.0 - alpha))


def iqm(tasks: Sequence[np.ndarray]) -> float:
    """Interquartile mean over all runs of all tasks (rliable's ``aggregate_iqm``)."""
    return float(rly_metrics.aggregate_iqm(np.concatenate([np.asarray(t, dtype=np.float64) for t in tasks])))


def probability_of_improvement(x_tasks: Sequence[np.ndarray], y_tasks: Sequence[np.ndarray]) -> float:
    """P(X > Y) per task (Mann-Whitney U over runs, ties half), averaged over tasks (rliable's definition)."""
    per_task = [
        rly_metrics.probability_of_improvement(
            np.asarray(x, dtype=np.float64)[:, None], np.asarray(y, dtype=np.float64)[:, None]
        )
        for x, y in zip(x_tasks, y_tasks, strict=True)
    ]
    return float(np.mean(per_task))


def _finite(values) -> np.ndarray:
    x = np.asarray(values, dtype=np.float64)
    return x[np.isfinite(x)]
