"""The report's rliable table statistics: reports/stats.py's batched form against rliable called once per resample.

The input is shaped like a suite's main comparison: per agent, success (0/1) and route completion over five
scenarios of 40, 20, 12, 5 and 4 episodes. Both sides draw the same resamples; the bench checks they give the
same intervals and prints the time of each.

    python bench/report_stats.py --json      # {"batched_s": ..., "per_resample_s": ..., "ratio": ..., ...}
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from rliable import metrics as rly_metrics

from urbanexp.platform.stats import iqm, probability_of_improvement, stratified_bootstrap
from urbanexp.reports.tables import RELIABLE_RESAMPLES

EPISODES = (40, 20, 12, 5, 4)


def per_resample(statistic, *samples, resamples: int, seed: int = 0) -> tuple[float, float]:
    """The interval as the report computed it before: one rliable call per resample, the same draws."""
    rng = np.random.default_rng(seed)
    draws = np.empty(resamples)
    for r in range(resamples):
        picks = [[task[rng.integers(0, len(task), len(task))] for task in sample] for sample in samples]
        draws[r] = statistic(*picks)
    return float(np.quantile(draws, 0.025)), float(np.quantile(draws, 0.975))


def rliable_iqm(tasks) -> float:
    return float(rly_metrics.aggregate_iqm(np.concatenate(tasks)))


def rliable_poi(x_tasks, y_tasks) -> float:
    return float(
        np.mean(
            [
                rly_metrics.probability_of_improvement(x[:, None], y[:, None])
                for x, y in zip(x_tasks, y_tasks, strict=True)
            ]
        )
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    scores = {
        kind: [
            [(rng.random(n) < p).astype(float) if kind == "success" else rng.random(n) for n in EPISODES]
            for p in (0.8, 0.6)
        ]
        for kind in ("success", "route_completion")
    }
    jobs = [(iqm, rliable_iqm, [s[0]]) for s in scores.values()]
    jobs += [(probability_of_improvement, rliable_poi, s) for s in scores.values()]
    seconds = {"batched": 0.0, "per_resample": 0.0}
    worst = 0.0
    for ours, theirs, samples in jobs:
        start = time.perf_counter()
        _, low, high = stratified_bootstrap(ours, *samples, resamples=RELIABLE_RESAMPLES)
        seconds["batched"] += time.perf_counter() - start
        start = time.perf_counter()
        want = per_resample(theirs, *samples, resamples=RELIABLE_RESAMPLES)
        seconds["per_resample"] += time.perf_counter() - start
        worst = max(worst, abs(low - want[0]), abs(high - want[1]))
    result = {
        "batched_s": round(seconds["batched"], 3),
        "per_resample_s": round(seconds["per_resample"], 3),
        "ratio": round(seconds["per_resample"] / seconds["batched"], 1),
        "max_interval_difference": worst,
        "intervals": len(jobs),
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"{len(jobs)} intervals of {RELIABLE_RESAMPLES} resamples: batched {result['batched_s']} s, "
            f"rliable per resample {result['per_resample_s']} s ({result['ratio']}x); "
            f"largest difference of an interval end {worst:.1e}"
        )


if __name__ == "__main__":
    main()
