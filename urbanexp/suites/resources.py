"""What a job asks of a Ray cluster (``JobResources``) and the bundles of the placement group that holds it whole.

A job that learns or collects (train, adapt, demos) runs in one placement group: a bundle per rollout worker
(``worker_cpus`` each) and, where the job asks for CPUs or GPUs of its own for the learner, a bundle for the
learner first. Ray places a group whole or not at all, so a job never starts half-placed and holds CPUs while
it waits for the rest. With no learner resources (the default) the learner shares the first worker's bundle:
the two take turns (collect, then learn), as they did in one process on 2 cores.
"""

from __future__ import annotations

from dataclasses import dataclass

from urbanexp.agents import AGENTS
from urbanexp.platform.config import require

MAX_GPUS = 8  # GPUs one learner may ask for (a node's)
MAX_THREADS = 256


@dataclass(frozen=True)
class JobResources:
    """The Ray resources of one job's learner and of each of its rollout workers (suite ``resources:``, or a
    job's own ``resources:`` over the suite's). Where a job runs does not change what it computes (its learner's
    torch threads are set here, not taken from the node), so these are not part of the job's id."""

    learner_cpus: float = 0.0  # 0: the learner shares the first rollout worker's CPU (they take turns)
    learner_gpus: float = 0.0  # 1: the learner on a GPU that Ray assigns (torch's device follows)
    worker_cpus: float = 1.0  # per rollout worker (acting stays on CPU)
    learner_threads: int = 0  # torch threads of the learner; 0: its CPUs, or (sharing) the job's worker CPUs

    def validate(self, where: str) -> None:
        require(self.learner_cpus >= 0, where, f"learner_cpus must be >= 0, got {self.learner_cpus}")
        require(
            0 <= self.learner_gpus <= MAX_GPUS, where, f"learner_gpus must be 0-{MAX_GPUS}, got {self.learner_gpus}"
        )
        require(self.worker_cpus > 0, where, f"worker_cpus must be > 0, got {self.worker_cpus}")
        require(
            0 <= self.learner_threads <= MAX_THREADS,
            where,
            f"learner_threads must be an integer 0-{MAX_THREADS}, got {self.learner_threads}",
        )

    @property
    def learner_bundle(self) -> bool:
        """Whether the learner has a bundle of its own (it asks for CPUs or GPUs)."""
        return self.learner_cpus > 0 or self.learner_gpus > 0


def rollout_workers(job) -> int:
    """The rollout actors ``job`` runs at once (0 for one that learns from a dataset only)."""
    if job.kind == "train" and AGENTS.get(job.agent.name).learns_from_demos:
        return 0
    if job.kind == "demos":
        return min(job.workers, max(1, job.episodes))
    return job.workers


def resources_of(job) -> JobResources:
    return JobResources(**job.resources)


def bundles(job) -> list[dict[str, float]]:
    """The placement group's bundles of ``job``: the learner's own first (when it has one), then a worker's each."""
    res = resources_of(job)
    out: list[dict[str, float]] = []
    if res.learner_bundle:
        own = {"CPU": res.learner_cpus, "GPU": res.learner_gpus}
        out.append({k: v for k, v in own.items() if v > 0})
    out.extend({"CPU": res.worker_cpus} for _ in range(rollout_workers(job)))
    return out or [{"CPU": dataset_learner_cpus(job)}]


def dataset_learner_cpus(job) -> float:
    """The CPUs of a learner that learns from a dataset only (bc, resnet-sl) and asks for none: those its job's
    workers would have had, so it fits where the suite's other jobs fit and keeps their thread count."""
    return max(1.0, resources_of(job).worker_cpus * job.workers)


def learner_threads(job) -> int:
    """torch's threads for the learner: fixed by the job, so its numbers are the same on any node."""
    res = resources_of(job)
    if res.learner_threads:
        return res.learner_threads
    if res.learner_bundle:
        cpus = res.learner_cpus
    elif rollout_workers(job) == 0:
        cpus = dataset_learner_cpus(job)
    else:
        cpus = res.worker_cpus * rollout_workers(job)
    return max(1, int(cpus))


def total(job) -> dict[str, float]:
    """What the whole group of ``job`` holds, per resource."""
    out: dict[str, float] = {}
    for bundle in bundles(job):
        for k, v in bundle.items():
            out[k] = out.get(k, 0.0) + v
    return out
