"""The plan's model of the scheduler (pipelines/scheduler.py): which job runs when on a cluster of N CPUs and G GPUs.

Jobs are taken in suite order whenever what they need has finished; a job that learns or collects starts
when its whole placement group fits in the free resources (as Ray places groups), holds them for its
duration and frees them at its end; an evaluation takes one CPU per episode chunk, as many as are free
(at least one), for its CPU-seconds over those CPUs. The result gives each job's start and end, the
critical path (the chain of jobs, each needing the one before, that ends last) and how busy the CPUs were.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from urbanexp.pipelines.jobs import JobSpec
from urbanexp.pipelines.placement import total
from urbanexp.platform.errors import ConfigError


@dataclass(frozen=True)
class Slot:
    job: JobSpec
    start: float
    end: float
    cpus: float
    gpus: float = 0.0


@dataclass(frozen=True)
class Schedule:
    slots: list[Slot]
    cpus: float

    @property
    def seconds(self) -> float:
        return max((s.end for s in self.slots), default=0.0)

    def utilisation(self, only_while: Callable[[JobSpec], bool] | None = None) -> float:
        """The mean share of the CPUs in use, over the whole run or over the times when a job with
        ``only_while(job)`` runs (e.g. while anything trains)."""
        times = sorted({s.start for s in self.slots} | {s.end for s in self.slots})
        busy = span = 0.0
        for a, b in zip(times, times[1:], strict=False):
            live = [s for s in self.slots if s.start <= a and s.end >= b]
            if only_while is not None and not any(only_while(s.job) for s in live):
                continue
            busy += (b - a) * min(self.cpus, sum(s.cpus for s in live))
            span += (b - a) * self.cpus
        return busy / span if span else 0.0

    def critical_path(self) -> list[Slot]:
        """The jobs, each needing the one before, along which the last job's end was reached."""
        by_name = {s.job.name: s for s in self.slots}
        if not by_name:
            return []
        path = [max(self.slots, key=lambda s: s.end)]
        while True:
            needs = [by_name[n] for n in path[-1].job.needs if n in by_name]
            if not needs:
                return list(reversed(path))
            path.append(max(needs, key=lambda s: s.end))


def simulate(
    jobs: list[JobSpec],
    cpus: float,
    gpus: float,
    seconds: Callable[[JobSpec], float],
    chunks: Callable[[JobSpec], int],
) -> Schedule:
    """List scheduling of ``jobs`` as the scheduler runs them; ``seconds(job)``: a policy job's wall time, or an
    evaluation's CPU-seconds; ``chunks(job)``: an evaluation's episode chunks (its most CPUs at once)."""
    for job in jobs:
        need = total(job) if job.runs_alone else {"CPU": 1.0}
        if need.get("CPU", 0.0) > cpus or need.get("GPU", 0.0) > gpus:
            raise ConfigError(
                f"job '{job.name}' asks for {need.get('CPU', 0):g} CPUs and {need.get('GPU', 0):g} GPUs, the planned "
                f"cluster has {cpus:g} CPUs and {gpus:g} GPUs: run-suite would refuse it"
            )
    waiting, running, ends, slots = list(jobs), [], {}, []
    planned = {j.name for j in jobs}  # a need outside them has finished already
    now, free_cpus, free_gpus = 0.0, float(cpus), float(gpus)
    while waiting or running:
        for job in list(waiting):
            if not all(n not in planned or (n in ends and ends[n] <= now) for n in job.needs):
                continue
            if job.runs_alone:
                need = total(job)
                c, g = need.get("CPU", 0.0), need.get("GPU", 0.0)
                if c > free_cpus + 1e-9 or g > free_gpus + 1e-9:
                    continue
                duration = seconds(job)
            else:
                if free_cpus < 1 - 1e-9:
                    continue
                c, g = float(min(chunks(job), math.floor(free_cpus + 1e-9))), 0.0
                duration = seconds(job) / c
            waiting.remove(job)
            free_cpus, free_gpus = free_cpus - c, free_gpus - g
            slot = Slot(job, now, now + duration, c, g)
            running.append(slot)
            slots.append(slot)
            ends[job.name] = slot.end
        if not running:  # needs name earlier jobs only (suite.resolve_suite), so this is a bug, not a user error
            raise ConfigError(f"jobs {', '.join(j.name for j in waiting)} wait on each other")
        now = min(s.end for s in running)
        for slot in [s for s in running if s.end <= now]:
            running.remove(slot)
            free_cpus, free_gpus = free_cpus + slot.cpus, free_gpus + slot.gpus
    return Schedule(slots, float(cpus))
