"""Early stopping of training on held-out validation towns (a train job's ``validation`` block).

Every ``every`` env steps the current weights drive ``episodes`` seeded episodes per validation town on the
training actors (no extra CPUs); training stops once the mean success rate over the towns has not improved
by ``min_delta`` for ``patience`` validations in a row. The validation curves are logged as
``validation/success_rate``, ``validation/best_success_rate`` and ``validation/<town>/success_rate``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from urbanexp.platform.seeding import child_seeds
from urbanexp.suites.jobs import JobSpec, ValidationSpec


def validate(job: JobSpec, workers: list, weights: dict) -> dict[str, float]:
    """Success rate per validation town of ``weights``, its episodes spread over the training actors."""
    import ray

    v = job.validation
    if v is None:
        return {}
    refs, towns = [], []
    shared = ray.put(weights)
    chunk = job.envs_per_worker
    for town, scenario in v.scenarios.items():
        seeds = child_seeds(job.seed, v.episodes, f"validation:{town}")  # the same episodes every time
        for i in range(0, len(seeds), chunk):
            worker = workers[len(refs) % len(workers)]
            refs.append(worker.validate.remote(shared, scenario, seeds[i : i + chunk]))
            towns.append(town)
    success: dict[str, list[float]] = {t: [] for t in v.scenarios}
    for town, episodes in zip(towns, ray.get(refs), strict=True):
        success[town].extend(e.metrics["success"] for e in episodes)
    return {t: float(np.mean(s)) for t, s in success.items()}


class EarlyStopping:
    """When validation is due, and whether its results say training has converged."""

    def __init__(self, validation: ValidationSpec | None) -> None:
        self.config = validation
        self.best = -1.0
        self.stale = 0  # validations in a row without an improvement of min_delta
        self.next_at = validation.every if validation else 0  # [env steps]
        self.metrics: dict[str, float] = {}
        self.note = ""

    def due(self, steps: int) -> bool:
        return self.config is not None and steps >= self.next_at

    def record(self, success: dict[str, float], steps: int) -> bool:
        """Take one validation's success rate per town at ``steps``; True when training should stop."""
        c = self.config
        mean = float(np.mean(list(success.values())))
        while self.next_at <= steps:
            self.next_at += c.every
        if mean >= self.best + c.min_delta or self.best < 0:
            self.best, self.stale = max(mean, self.best), 0
        else:
            self.stale += 1
        self.metrics = {
            "validation/success_rate": mean,
            "validation/best_success_rate": self.best,
            **{f"validation/{t}/success_rate": s for t, s in success.items()},
        }
        self.note = (
            f"validation success {mean:.2f} (best {self.best:.2f}) has not improved by {c.min_delta} "
            f"for {self.stale} validations"
        )
        return self.stale >= c.patience

    def state(self) -> dict[str, Any]:
        return {"best": self.best, "stale": self.stale, "next_at": self.next_at}

    def load_state(self, state: dict[str, Any]) -> None:
        if state:
            self.best, self.stale, self.next_at = state["best"], state["stale"], state["next_at"]
