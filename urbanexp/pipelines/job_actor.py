"""A job that learns or collects (train, adapt, demos), run in a Ray actor of its own: the learner off the driver.

The actor is created in the job's placement group (pipelines/placement.py) with its child tasks captured,
so the rollout actors it starts land in the group's other bundles. Its runner (``RUNNERS``: kind -> how
the job runs) writes through a RelayTracker and a RelayProgress (pipelines/relay.py); the actor is threaded,
so the driver's ``drain`` calls take the events while ``run`` is still going.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from urbanexp.agents import AGENTS
from urbanexp.pipelines.adapt import adapt
from urbanexp.pipelines.demos import DEMOS_ARTIFACT, collect_demos
from urbanexp.pipelines.progress import Progress
from urbanexp.pipelines.relay import EventLog, Files, RelayProgress, RelayTracker, unpack
from urbanexp.pipelines.train import train, train_from_demos
from urbanexp.suites.jobs import JobSpec

# runner(job, tracker, run_id, progress, workdir, resume, upstream, context) -> the path of the job's output (a
# checkpoint, a dataset folder), logged as an artifact. ``resume``: the interrupted run's checkpoint folder (or
# None); ``upstream``: the output of the job's policy_from or demos_from job (or None); ``context``: the records'
# suite columns.
Runner = Callable[[JobSpec, object, str, Progress, Path, Path | None, Path | None, dict], Path]


def _train(job, tracker, run_id, progress, workdir, resume, upstream, context) -> Path:
    """A train job: online on the rollout workers, or (an agent that ``learns_from_demos``) on a demos dataset:
    the output of its ``demos_from`` job or the folder ``demos_dir`` (``upstream``: the driver sends either).
    An online job that names demonstrations warm-starts from them first (``warm_starts_from_demos`` agents)."""
    demos = upstream if upstream is not None else (Path(job.demos_dir) if job.demos_dir else None)
    if AGENTS.get(job.agent["name"]).learns_from_demos:
        return train_from_demos(job, tracker, run_id, progress, workdir, demos)
    return train(job, tracker, run_id, progress, workdir, resume, demos)


def _demos(job, tracker, run_id, progress, workdir, resume, upstream, context) -> Path:
    """Collect the demos job's episodes into ``workdir``, log the dataset and its outcome shares to the run."""
    folder = workdir / DEMOS_ARTIFACT
    summary = collect_demos(job, folder, progress)
    metrics = {"demos/episodes": summary["episodes"], "demos/steps": summary["steps"]}
    metrics.update({f"demos/share_{k}": v for k, v in summary["terminations"].items()})
    metrics.update({f"demos/kept_{k}": v for k, v in summary["kept"].items()})
    tracker.log_metrics(run_id, metrics, step=0)
    tracker.log_artifact(run_id, folder, DEMOS_ARTIFACT)
    return folder


def _adapt(job, tracker, run_id, progress, workdir, resume, upstream, context) -> Path:
    return adapt(job, tracker, run_id, progress, workdir, upstream, context)[1]


RUNNERS: dict[str, Runner] = {"train": _train, "demos": _demos, "adapt": _adapt}
TAG_LEARNER_GPUS = "urbanexp.learner.gpu_ids"  # the GPUs Ray gave the job's learner ("" for none): torch's "auto"
# device takes the first (Ray sets CUDA_VISIBLE_DEVICES to them)


class JobActor:
    """Runs one job where Ray placed it; ``drain`` hands over what it logged since the last call."""

    def __init__(self, threads: int) -> None:
        self.threads = threads
        self.log = EventLog()
        self.workdir = Path(tempfile.mkdtemp(prefix="urbanexp-job-"))

    def run(
        self,
        job: JobSpec,
        run_id: str,
        metrics: dict[str, float],
        context: dict,
        resume: Files | None,
        upstream: Files | None,
        upstream_name: str,
    ) -> str:
        """Run ``job`` from the files it needs (the interrupted run's checkpoint, the upstream job's output under
        its name); returns the path of its output here, which the driver maps to its own copy."""
        import ray
        import torch

        # the job's own count (placement.learner_threads), not the node's; set in the thread that runs the job,
        # as OpenMP's thread count is a setting of each thread (a threaded actor runs calls in a pool of its own)
        torch.set_num_threads(self.threads)
        resume_dir = unpack(resume, self.workdir / "resume") if resume is not None else None
        upstream_path = None
        if upstream is not None:
            upstream_path = unpack(upstream, self.workdir / "upstream")
            if (upstream_path / upstream_name).is_file():  # a checkpoint file, not a dataset folder
                upstream_path = upstream_path / upstream_name
        tracker, progress = RelayTracker(self.log, metrics), RelayProgress(self.log)
        tracker.set_tag(run_id, TAG_LEARNER_GPUS, ",".join(str(i) for i in ray.get_gpu_ids()))
        try:
            path = RUNNERS[job.kind](job, tracker, run_id, progress, self.workdir, resume_dir, upstream_path, context)
        finally:  # every file the driver needs went to it in the events: none is left on the node
            shutil.rmtree(self.workdir, ignore_errors=True)
        return str(path)

    def drain(self) -> list[tuple]:
        return self.log.take()
