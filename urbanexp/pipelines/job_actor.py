"""A job that learns or collects (train, adapt, demos), run in a Ray actor of its own: the learner off the driver.

The actor is created in the job's placement group (pipelines/scheduler.py) with its child tasks captured,
so the rollout actors it starts land in the group's other bundles. Its kind's runner (``JobKind.runner`` in
suites/kinds.py, a ``"module:function"`` imported here once) writes through a RelayTracker and a RelayProgress
(pipelines/relay.py); the actor is threaded, so the driver's ``drain`` calls take the events while ``run`` is
still going.
"""

from __future__ import annotations

import functools
import importlib
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from urbanexp.pipelines.progress import Progress
from urbanexp.pipelines.relay import EventLog, Files, RelayProgress, RelayTracker, unpack
from urbanexp.suites.jobs import JobSpec
from urbanexp.suites.kinds import JOB_KINDS

# A runner: (job, tracker, run_id, progress, workdir, resume, upstream, context) -> the path of the job's output (a
# checkpoint, a dataset folder), logged as an artifact. ``resume``: the interrupted run's checkpoint folder (or
# None); ``upstream``: the output of the job's policy_from or demos_from job (or None); ``context``: the records'
# suite columns.
Runner = Callable[[JobSpec, object, str, Progress, Path, Path | None, Path | None, dict], Path]


@functools.cache
def runner(kind: str) -> Runner:
    """The function that runs a job of ``kind``: its JobKind's ``runner``, imported on first use."""
    module, _, name = JOB_KINDS[kind].runner.partition(":")
    return getattr(importlib.import_module(module), name)


WORKDIR_PREFIX = "urbanexp-job-"  # a job actor's scratch folder in the node's temp dir: PREFIX + "<pid>-" + random


def remove_orphaned_workdirs(root: Path) -> list[Path]:
    """Remove the scratch folders under ``root`` of job actors whose process is gone (killed, so their ``finally``
    never ran: a driver stopped hard, a chaos test, a lost learner); returns them. A folder whose process still
    runs, or that is not ours to check, is kept."""
    removed = []
    for folder in root.glob(f"{WORKDIR_PREFIX}*-*"):
        pid = folder.name[len(WORKDIR_PREFIX) :].split("-", 1)[0]
        if not pid.isdigit():
            continue  # a folder of the layout before the pid was in the name, or not ours
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(folder, ignore_errors=True)
            removed.append(folder)
        except PermissionError:
            pass  # alive, another user's
    return removed


TAG_LEARNER_GPUS = "urbanexp.learner.gpu_ids"  # the GPUs Ray gave the job's learner ("" for none): torch's "auto"
# device takes the first (Ray sets CUDA_VISIBLE_DEVICES to them)


class JobActor:
    """Runs one job where Ray placed it; ``drain`` hands over what it logged since the last call."""

    def __init__(self, threads: int) -> None:
        self.threads = threads
        self.log = EventLog()
        remove_orphaned_workdirs(Path(tempfile.gettempdir()))  # what killed actors on this node left behind
        self.workdir = Path(tempfile.mkdtemp(prefix=f"{WORKDIR_PREFIX}{os.getpid()}-"))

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

        # the job's own count (resources.learner_threads), not the node's; set in the thread that runs the job,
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
            path = runner(job.kind)(job, tracker, run_id, progress, self.workdir, resume_dir, upstream_path, context)
        finally:  # every file the driver needs went to it in the events: none is left on the node
            shutil.rmtree(self.workdir, ignore_errors=True)
        return str(path)

    def drain(self) -> list[tuple]:
        return self.log.take()
