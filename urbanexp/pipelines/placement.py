"""How a job's resources (suites/resources.py) are asked of Ray: its learner actor's options inside its placement
group, and the check that the cluster can ever place it."""

from __future__ import annotations

from typing import Any

from urbanexp.platform.errors import ConfigError
from urbanexp.suites.kinds import runs_alone
from urbanexp.suites.resources import bundles, dataset_learner_cpus, resources_of, rollout_workers, total


def learner_options(job) -> dict[str, Any]:
    """The learner actor's own resources inside bundle 0 of its group (none where it shares a worker's)."""
    res = resources_of(job)
    if res.learner_bundle:
        return {"num_cpus": res.learner_cpus, "num_gpus": res.learner_gpus}
    if rollout_workers(job) == 0:
        return {"num_cpus": dataset_learner_cpus(job)}
    return {"num_cpus": 0}


class ClusterTooSmallError(ConfigError):
    """A job asks for more of a resource than the cluster has: it would wait forever."""


def check_fits(jobs, cluster: dict[str, float], largest_node: dict[str, float]) -> None:
    """Refuse (one line, exit 2) a suite with a job that this cluster can never place: a group larger than the
    cluster's total, or one bundle larger than its largest node. Checked before any job runs."""
    for job in jobs:
        if not runs_alone(job):
            continue
        for resource, needed in sorted(total(job).items()):
            offered = cluster.get(resource, 0.0)
            if needed > offered:
                raise ClusterTooSmallError(
                    f"job '{job.name}' asks for {needed:g} {resource} (resources: {job.resources}), the Ray cluster "
                    f"offers {offered:g} {resource} in all; lower the job's resources or use a cluster that has them"
                )
        for bundle in bundles(job):
            for resource, needed in bundle.items():
                if needed > largest_node.get(resource, 0.0):
                    raise ClusterTooSmallError(
                        f"job '{job.name}' asks for {needed:g} {resource} on one node, the Ray cluster's largest "
                        f"node has {largest_node.get(resource, 0.0):g}; lower the job's resources"
                    )


def cluster_resources() -> tuple[dict[str, float], dict[str, float]]:
    """The joined Ray cluster's total resources and, per resource, its largest alive node's."""
    import ray

    largest: dict[str, float] = {}
    for node in ray.nodes():
        if not node.get("Alive"):
            continue
        for k, v in node.get("Resources", {}).items():
            largest[k] = max(largest.get(k, 0.0), float(v))
    return {k: float(v) for k, v in ray.cluster_resources().items()}, largest
