"""The plan's model of the scheduler (pipelines/scheduler.py): which job runs when on a cluster of N CPUs and G GPUs.

Jobs are taken in suite order whenever what they need has finished; a job that learns or collects starts
when its whole placement group fits in the free resources (as Ray places groups), holds them for its
duration and frees them at its end; an evaluation takes one CPU per episode chunk, as many as are free
(at least one), for its CPU-seconds over those CPUs. The result gives each job's start and end, the
critical path (the chain of jobs, each needing the one before, that ends last) and how busy the CPUs were.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass

from urbanexp.platform.errors import ConfigError
from urbanexp.suites.jobs import JobSpec
from urbanexp.suites.kinds import runs_alone
from urbanexp.suites.resources import total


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
        ``only_while(job)`` runs (e.g. while anything trains). One sweep over the slots' starts and ends."""
        changes: dict[float, list[Slot]] = {}
        for slot in self.slots:
            if slot.end > slot.start:  # a slot of no duration covers no time
                changes.setdefault(slot.start, []).append(slot)
                changes.setdefault(slot.end, []).append(slot)
        busy = span = in_use = 0.0
        marked = 0  # live slots whose job is only_while's
        times = sorted(changes)
        for a, b in zip(times, times[1:] + [None], strict=True):
            for slot in changes[a]:
                sign = 1 if slot.start == a else -1
                in_use += sign * slot.cpus
                marked += sign * (only_while is not None and only_while(slot.job))
            if b is None or (only_while is not None and marked == 0):
                continue
            busy += (b - a) * min(self.cpus, in_use)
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
        need = total(job) if runs_alone(job) else {"CPU": 1.0}
        if need.get("CPU", 0.0) > cpus or need.get("GPU", 0.0) > gpus:
            raise ConfigError(
                f"job '{job.name}' asks for {need.get('CPU', 0):g} CPUs and {need.get('GPU', 0):g} GPUs, the planned "
                f"cluster has {cpus:g} CPUs and {gpus:g} GPUs: run-suite would refuse it"
            )
    planned = {j.name for j in jobs}  # a need outside them has finished already
    order = {j.name: i for i, j in enumerate(jobs)}
    unfinished = {j.name: len(set(j.needs) & planned) for j in jobs}  # needs that have not ended yet
    dependents: dict[str, list[JobSpec]] = {}
    for job in jobs:
        for name in set(job.needs) & planned:
            dependents.setdefault(name, []).append(job)
    ready = [j for j in jobs if unfinished[j.name] == 0]  # in suite order, as the scheduler takes them
    least_cpus = min((_cpus_to_start(j) for j in jobs), default=0.0)
    running, slots = [], []
    now, free_cpus, free_gpus = 0.0, float(cpus), float(gpus)
    while ready or running:
        for job in list(ready) if free_cpus + 1e-9 >= least_cpus else ():
            if runs_alone(job):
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
            ready.remove(job)
            free_cpus, free_gpus = free_cpus - c, free_gpus - g
            slot = Slot(job, now, now + duration, c, g)
            running.append(slot)
            slots.append(slot)
        if not running:  # needs name earlier jobs only (suite.resolve_suite), so this is a bug, not a user error
            waiting = [j.name for j in jobs if unfinished[j.name] > 0]
            raise ConfigError(f"jobs {', '.join(waiting)} wait on each other")
        now = min(s.end for s in running)
        for slot in [s for s in running if s.end <= now]:
            running.remove(slot)
            free_cpus, free_gpus = free_cpus + slot.cpus, free_gpus + slot.gpus
            for job in dependents.get(slot.job.name, ()):
                unfinished[job.name] -= 1
                if unfinished[job.name] == 0:
                    bisect.insort(ready, job, key=lambda j: order[j.name])
    return Schedule(slots, float(cpus))


def _cpus_to_start(job: JobSpec) -> float:
    """The fewest free CPUs with which ``job`` can start: its whole group, or one for an evaluation."""
    return total(job).get("CPU", 0.0) if runs_alone(job) else 1.0
