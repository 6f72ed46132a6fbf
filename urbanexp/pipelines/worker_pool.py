"""The driver's side of the rollout actors: a worker that dies is replaced and its calls are run again.

A call on a dead actor (its process killed, out of memory, a segfault in a native library) fails with
Ray's ``RayActorError``; the pool then kills that actor, builds a new one in its slot and resubmits the
calls that slot had not finished. After MAX_FAILURES_IN_A_ROW deaths of one slot without a finished call
in between, the job stops with a ``WorkerFailedError`` (one line naming the cause). Any other error raised
inside a worker (a mistake in the job's config, a bug) is not a death and is raised as it is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from urbanexp.pipelines.workers import RolloutWorker
from urbanexp.platform.errors import WorkerFailedError
from urbanexp.platform.execution import stopped_on_purpose
from urbanexp.platform.seeding import child_seeds
from urbanexp.suites.jobs import JobSpec
from urbanexp.suites.resources import resources_of

MAX_FAILURES_IN_A_ROW = 3  # deaths of one worker slot without a finished call in between
RESTARTS_METRIC = "workers/restarts"  # the count of replaced workers, logged by every job


@dataclass
class Calls:
    """Calls sent to the pool's actors (``WorkerPool.submit``) and their results as they arrive."""

    method: str
    calls: list[tuple]
    results: list[Any]
    pending: dict  # ref -> (call, the actor it went to)


class WorkerPool:
    """``count`` (default ``job.workers``) RolloutWorker actors; ``steps_done`` of training already run, so a
    worker built now (at the start, on a resume or to replace a dead one) resumes its curriculum there."""

    def __init__(self, job: JobSpec, purpose: str, count: int | None = None, steps_done: int = 0) -> None:
        import ray

        self.job, self.purpose, self.steps_done = job, purpose, steps_done
        self.count = count or job.workers
        self.restarts = 0
        self._actor_class = ray.remote(num_cpus=resources_of(job).worker_cpus)(RolloutWorker)
        self._failures = [0] * self.count
        self.actors = [self._new_actor(seed) for seed in child_seeds(job.seed, self.count, purpose)]

    def _new_actor(self, seed: int):
        per_env = self.steps_done // (self.job.workers * self.job.envs_per_worker)
        return self._actor_class.remote(self.job.scenario, self.job.agent, self.job.envs_per_worker, seed, per_env)

    def _replace(self, slot: int, exc: BaseException) -> None:
        import ray

        self._failures[slot] += 1
        if self._failures[slot] >= MAX_FAILURES_IN_A_ROW:
            raise WorkerFailedError(
                f"rollout worker {slot + 1} of job '{self.job.name}' died {self._failures[slot]} times in a row, "
                f"the last time: {death_cause(exc)}; check the machine's memory and Ray's logs "
                "(/tmp/ray/session_latest/logs), then run the suite again to resume"
            ) from None
        ray.kill(self.actors[slot])
        self.restarts += 1
        seed = child_seeds(self.job.seed, 1, f"{self.purpose}:restart:{self.restarts}")[0]
        self.actors[slot] = self._new_actor(seed)

    def run(self, method: str, calls: list[tuple], on_result=None) -> list[Any]:
        """``method(*args)`` for each ``args`` of ``calls``, call i on the actor of slot i % count; the results in
        the order of ``calls``. ``on_result(i, result)`` is called as each one arrives."""
        return self.gather(self.submit(method, calls), on_result)

    def submit(self, method: str, calls: list[tuple]) -> Calls:
        """Send the calls of ``run`` and return at once; ``gather`` waits for them."""
        batch = Calls(method, calls, [None] * len(calls), {})
        for i in range(len(calls)):
            self._send(batch, i)
        return batch

    def _send(self, batch: Calls, i: int) -> None:
        actor = self.actors[i % self.count]
        batch.pending[getattr(actor, batch.method).remote(*batch.calls[i])] = (i, actor)

    def gather(self, batch: Calls, on_result=None) -> list[Any]:
        """The results of ``batch`` in the order of its calls; a call whose actor died runs again on its new one."""
        import ray
        from ray.exceptions import RayActorError

        while batch.pending:
            ready, _ = ray.wait(list(batch.pending), num_returns=1)
            for ref in ready:
                i, actor = batch.pending.pop(ref)
                slot = i % self.count
                try:
                    batch.results[i] = ray.get(ref)
                except RayActorError as exc:
                    if stopped_on_purpose(exc):  # SIGTERM to the process group killed the workers first
                        raise
                    if actor is self.actors[slot]:  # the slot's first call to find this actor dead replaces it
                        self._replace(slot, exc)
                    self._send(batch, i)
                    continue
                self._failures[slot] = 0
                if on_result is not None:
                    on_result(i, batch.results[i])
        return batch.results

    def kill(self) -> None:
        import ray

        for actor in self.actors:
            ray.kill(actor)


def death_cause(exc: BaseException) -> str:
    """The first sentence of Ray's many-line actor-death message that says why: its exit detail where it
    gives one (e.g. "Worker unexpectedly exits with a connection error code 2", a killed process)."""
    text = str(exc)
    for marker in ("Worker exit detail:", "The actor died because", "The actor is dead because"):
        if marker in text:
            text = text[text.index(marker) + (len(marker) if marker.endswith(":") else 0) :]
            break
    line = text.strip().splitlines()[0] if text.strip() else type(exc).__name__
    return line.split(". ")[0].strip().rstrip(".")
