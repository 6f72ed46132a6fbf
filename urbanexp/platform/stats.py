"""Statistics over episode records: percentile-bootstrap intervals (over episodes, or over training seeds and
their episodes), and rliable's IQM and probability of improvement with stratified bootstrap intervals.

The statistics are rliable's (Agarwal et al., 2021; ``rliable.metrics``), written here over a batch of
resamples at once: calling rliable once per resample took about a quarter of the smoke suite's report build
(tests check the two agree). rliable's interval helper (``rliable.library``) imports ``arch``, whose releases
that rliable accepts (< 8) do not import beside pandas 3, so the stratified bootstrap that library would run is
done here: runs are resampled within each task, as rliable's ``StratifiedBootstrap`` does, and the percentile
interval is taken.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np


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


def seed_bootstrap_ci(
    values, seeds, level: float = 0.95, resamples: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """Mean over every episode and its ``level`` interval when the episodes come from several training seeds:
    each resample draws the training seeds with replacement and then, within each seed drawn, its episodes with
    replacement (a two-stage bootstrap), so the interval widens with the spread between seeds and not only
    with that between episodes. One seed (or none: ``seeds`` < 0) gives ``bootstrap_ci`` exactly.

    The episodes of one seed are one stratum, as rliable's ``StratifiedBootstrap`` keeps each task's runs
    apart; unlike it, the strata (seeds) are resampled too, because here they are the draws in question."""
    x = np.asarray(values, dtype=np.float64)
    groups = np.asarray(seeds, dtype=np.float64)
    groups = np.where(np.isfinite(groups), groups, -1.0)  # records without a training seed
    keep = np.isfinite(x)
    x, groups = x[keep], groups[keep]
    distinct = np.unique(groups[groups >= 0])
    if len(distinct) < 2 or (groups < 0).any():
        return bootstrap_ci(x, level, resamples, seed)
    rng = np.random.default_rng(seed)
    strata = [x[groups == g] for g in distinct]
    k = len(strata)
    drawn = rng.integers(0, k, (resamples, k))  # which seed fills each of the k places of a resample
    sums, counts = np.zeros(resamples), np.zeros(resamples)
    for place in range(k):
        for index, stratum in enumerate(strata):
            picks = stratum[rng.integers(0, len(stratum), (resamples, len(stratum)))].sum(axis=1)
            chosen = drawn[:, place] == index
            sums[chosen] += picks[chosen]
            counts[chosen] += len(stratum)
    means = sums / counts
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
    statistic: Callable[..., float | np.ndarray],
    *samples: Sequence[np.ndarray],
    level: float = 0.95,
    resamples: int = 2000,
    seed: int = 0,
) -> tuple[float, float, float]:
    """``statistic(*samples)`` and its percentile interval, each sample a list of per-task score arrays
    (runs of one task may differ in number); runs are resampled with replacement within each task.

    ``statistic`` reads the runs from each array's last axis and treats any leading axes as a batch (as
    ``iqm`` and ``probability_of_improvement`` do): it is called once on the samples and once on all the
    resamples together, each task array then of shape (resamples, runs). The draws are those of one resample
    after another, so the interval is the one a loop over the resamples would give."""
    point = float(statistic(*samples))
    rng = np.random.default_rng(seed)
    tasks = [[np.asarray(task) for task in sample] for sample in samples]
    picks = [[np.empty((resamples, len(task)), dtype=np.intp) for task in sample] for sample in tasks]
    for r in range(resamples):
        for sample, sample_picks in zip(tasks, picks, strict=True):
            for task, task_picks in zip(sample, sample_picks, strict=True):
                task_picks[r] = rng.integers(0, len(task), len(task))
    resampled = [
        [task[p] for task, p in zip(sample, sample_picks, strict=True)]
        for sample, sample_picks in zip(tasks, picks, strict=True)
    ]
    draws = np.asarray(statistic(*resampled), dtype=np.float64)
    alpha = (1.0 - level) / 2.0
    return point, float(np.quantile(draws, alpha)), float(np.quantile(draws, 1.0 - alpha))


def iqm(tasks: Sequence[np.ndarray]) -> float | np.ndarray:
    """Interquartile mean over all runs of all tasks (rliable's ``aggregate_iqm``: the 25% trimmed mean);
    leading axes are a batch."""
    import scipy.stats  # here, not at the top: 0.8 s that every job actor and evaluation worker would pay

    runs = np.concatenate([np.asarray(t, dtype=np.float64) for t in tasks], axis=-1)
    return scipy.stats.trim_mean(runs, proportiontocut=0.25, axis=-1)


def probability_of_improvement(x_tasks: Sequence[np.ndarray], y_tasks: Sequence[np.ndarray]) -> float | np.ndarray:
    """P(X > Y) per task, averaged over tasks (rliable's definition): the Mann-Whitney U of X's runs against Y's
    over n_x · n_y, ties counting half, so runs equal to Y's give 0.5; leading axes are a batch."""
    import scipy.stats

    per_task = []
    for x, y in zip(x_tasks, y_tasks, strict=True):
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        nx, ny = x.shape[-1], y.shape[-1]
        ranks = scipy.stats.rankdata(np.concatenate([x, y], axis=-1), axis=-1)  # ties share their mean rank
        u = ranks[..., :nx].sum(axis=-1) - nx * (nx + 1) / 2.0
        per_task.append(u / (nx * ny))
    return np.mean(per_task, axis=0)


def _finite(values) -> np.ndarray:
    x = np.asarray(values, dtype=np.float64)
    return x[np.isfinite(x)]
