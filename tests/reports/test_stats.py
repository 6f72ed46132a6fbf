"""The percentile-bootstrap interval covers the true mean about as often as its level says."""

import numpy as np
import pytest
from rliable import metrics as rly_metrics

from urbanexp.platform.stats import (
    bootstrap_ci,
    iqm,
    probability_of_improvement,
    ratio_ci,
    seed_bootstrap_ci,
    stratified_bootstrap,
)


@pytest.mark.parametrize(
    "draw, true_mean",
    [
        (lambda rng, n: rng.normal(3.0, 2.0, n), 3.0),
        (lambda rng, n: rng.exponential(1.0, n), 1.0),  # skewed, like episode returns and times
        (lambda rng, n: (rng.random(n) < 0.3).astype(float), 0.3),  # a success rate
    ],
    ids=["normal", "exponential", "bernoulli"],
)
def test_the_95_percent_interval_covers_the_true_mean_about_95_percent_of_the_time(draw, true_mean):
    rng = np.random.default_rng(0)
    hits, widths = [], []
    for i in range(400):
        sample = draw(rng, 60)
        mean, low, high = bootstrap_ci(sample, level=0.95, resamples=1000, seed=i)
        assert mean == pytest.approx(sample.mean()) and low <= mean <= high
        hits.append(low <= true_mean <= high)
        widths.append(high - low)
    # Percentile intervals run a little narrow at n = 60 (here 0.92 to 0.95); a 90% interval covers
    # 0.87 to 0.91 of the time, and a 99% one is some 25% wider than 2 × 1.96 standard errors.
    assert 0.91 <= np.mean(hits) <= 0.98
    assert np.mean(widths) == pytest.approx(2 * 1.96 * np.std(draw(rng, 100_000)) / np.sqrt(60), rel=0.1)


def test_a_higher_level_gives_a_wider_interval_and_more_data_a_narrower_one():
    rng = np.random.default_rng(1)
    sample = rng.normal(0.0, 1.0, 200)
    _, low90, high90 = bootstrap_ci(sample, level=0.9)
    _, low99, high99 = bootstrap_ci(sample, level=0.99)
    assert low99 < low90 and high90 < high99
    _, low, high = bootstrap_ci(sample[:50])
    _, low_all, high_all = bootstrap_ci(sample)
    assert high_all - low_all < high - low


def test_no_data_single_values_and_non_finite_entries():
    assert all(np.isnan(v) for v in bootstrap_ci([]))
    assert all(np.isnan(v) for v in bootstrap_ci([np.nan, np.inf]))
    assert bootstrap_ci([2.5]) == (2.5, 2.5, 2.5)
    assert bootstrap_ci([1.0, np.nan, 3.0])[0] == 2.0
    assert bootstrap_ci([1.0, 2.0, 4.0], seed=3) == bootstrap_ci([1.0, 2.0, 4.0], seed=3)


def test_ratio_interval_covers_the_ratio_of_means():
    ratio, low, high = ratio_ci([1.0, 2.0, 3.0] * 10, [2.0, 2.0, 2.0] * 10)
    assert ratio == 1.0 and low < 1.0 < high
    assert all(np.isnan(v) for v in ratio_ci([1.0], [0.0, 0.0]))


def test_iqm_drops_the_outer_quartiles_across_tasks():
    tasks = [np.array([0.0, 1.0, 1.0, 100.0]), np.array([1.0, 1.0, 1.0, -100.0])]
    assert iqm(tasks) == pytest.approx(1.0)


def test_probability_of_improvement_is_a_per_task_mann_whitney_average():
    better = [np.array([2.0, 3.0]), np.array([1.0, 1.0])]
    worse = [np.array([0.0, 1.0]), np.array([1.0, 1.0])]
    assert probability_of_improvement(better, worse) == pytest.approx((1.0 + 0.5) / 2)
    point, low, high = stratified_bootstrap(probability_of_improvement, better, worse, resamples=200)
    assert point == pytest.approx(0.75) and low <= point <= high


def test_stratified_bootstrap_resamples_within_tasks_only():
    # Each task's runs are constant, so resampling within a task can never change the statistic.
    tasks = [np.full(5, 0.2), np.full(3, 0.8)]
    pooled_mean = lambda t: np.concatenate(t, axis=-1).mean(axis=-1)  # noqa: E731  (batched over leading axes)
    assert stratified_bootstrap(pooled_mean, tasks, resamples=100) == pytest.approx((0.425, 0.425, 0.425))


def test_the_batched_statistics_are_rliables_on_every_resample():
    rng = np.random.default_rng(4)
    sizes = (30, 7, 1)
    x = [np.round(rng.random((50, n)), 1) for n in sizes]  # rounded, so that ties occur
    y = [np.round(rng.random((50, n)), 1) for n in sizes]
    y[1][3] = x[1][3]  # a resample where X's runs equal Y's: rliable's 0.5
    want_iqm = [rly_metrics.aggregate_iqm(np.concatenate([t[r] for t in x])) for r in range(50)]
    want_poi = [
        np.mean(
            [rly_metrics.probability_of_improvement(a[r][:, None], b[r][:, None]) for a, b in zip(x, y, strict=True)]
        )
        for r in range(50)
    ]
    assert np.allclose(iqm(x), want_iqm, rtol=0, atol=1e-12)
    assert np.allclose(probability_of_improvement(x, y), want_poi, rtol=0, atol=1e-12)
    assert probability_of_improvement([x[0][0]], [x[0][0]]) == 0.5


def test_the_interval_is_the_one_a_loop_over_resamples_gives():
    rng = np.random.default_rng(5)
    x = [(rng.random(n) < 0.6).astype(float) for n in (20, 5)]
    y = [(rng.random(n) < 0.4).astype(float) for n in (20, 5)]
    draws_rng, draws = np.random.default_rng(0), []
    for _ in range(300):
        pick = [[t[draws_rng.integers(0, len(t), len(t))] for t in sample] for sample in (x, y)]
        draws.append(probability_of_improvement(*pick))
    point, low, high = stratified_bootstrap(probability_of_improvement, x, y, resamples=300, seed=0)
    assert (low, high) == pytest.approx((np.quantile(draws, 0.025), np.quantile(draws, 0.975)), abs=1e-12)


def test_one_training_seed_gives_the_episode_interval_exactly():
    rng = np.random.default_rng(4)
    values = rng.random(80)
    assert seed_bootstrap_ci(values, np.full(80, 2)) == bootstrap_ci(values)
    assert seed_bootstrap_ci(values, np.full(80, -1)) == bootstrap_ci(values)  # no trained policy


def test_the_seed_interval_covers_the_next_seed_s_population_where_the_episode_interval_does_not():
    """Each training seed's policy succeeds with its own rate (drawn from 0.2-0.9, as quick's ppo-gnn went
    0.975 to 0.20 between draws); 3 seeds x 100 episodes. The interval over episodes alone is about the
    three policies drawn and misses the mean over policies most of the time; the one over seeds and
    episodes is wider and covers it far more often (a percentile bootstrap over 3 seeds still runs narrow)."""
    rng = np.random.default_rng(5)
    seed_hits, episode_hits, ratio = [], [], []
    for i in range(200):
        rates = rng.uniform(0.2, 0.9, 3)
        values = np.concatenate([(rng.random(100) < r).astype(float) for r in rates])
        seeds = np.repeat(np.arange(3), 100)
        mean, low, high = seed_bootstrap_ci(values, seeds, resamples=1000, seed=i)
        _, e_low, e_high = bootstrap_ci(values, resamples=1000, seed=i)
        assert mean == pytest.approx(values.mean()) and low <= mean <= high
        seed_hits.append(low <= 0.55 <= high)
        episode_hits.append(e_low <= 0.55 <= e_high)
        ratio.append((high - low) / (e_high - e_low))
    assert np.mean(episode_hits) < 0.5 and np.mean(seed_hits) > 0.7  # measured: 0.42 and 0.79
    assert np.median(ratio) > 2.0  # measured: 3.2


def test_with_no_spread_inside_a_seed_it_is_the_bootstrap_over_seed_means():
    """The limiting case that ties it to rliable's scheme: runs (seeds) resampled, each contributing its score."""
    means = np.array([0.2, 0.5, 0.6, 0.9, 0.4])
    values, seeds = np.repeat(means, 50), np.repeat(np.arange(5), 50)
    _, low, high = seed_bootstrap_ci(values, seeds, resamples=4000)
    _, ref_low, ref_high = bootstrap_ci(means, resamples=4000)
    assert low == pytest.approx(ref_low, abs=0.02) and high == pytest.approx(ref_high, abs=0.02)
