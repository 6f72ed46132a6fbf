"""What the ``urbanexp`` commands share: the stderr console, rich progress bars, the --tracking-uri option and
the one-line error exit."""

from __future__ import annotations

from typing import Annotated

import typer
from rich.console import Console
from rich.progress import Progress

from urbanexp.platform.errors import UrbanexpError

console = Console(stderr=True)

TrackingUri = Annotated[
    str | None,
    typer.Option(
        "--tracking-uri", help="MLflow tracking URI. Default: $MLFLOW_TRACKING_URI, else sqlite:///mlflow.db here."
    ),
]


class RichProgress:
    """Jobs, steps and steps/s as rich progress bars; with ``units`` (the names a suite's jobs report under,
    plan.progress_units) also a first line for the whole suite: jobs done, running and waiting, beside the plan's
    estimate ``planned``."""

    def __init__(self, progress: Progress, units: set[str] | None = None, planned: str = "") -> None:
        self.progress = progress
        self.tasks: dict[str, int] = {}
        self.units, self.running, self.done = set(units or ()), set(), set()
        self.suite_task = None
        if self.units:
            rate = f"plan ~{planned}" if planned else ""
            self.suite_task = progress.add_task("suite", total=len(self.units), unit="jobs", rate=rate)
            self._suite_line()

    def _suite_line(self) -> None:
        waiting = len(self.units) - len(self.done) - len(self.running)
        self.progress.update(
            self.suite_task,
            completed=len(self.done),
            description=f"suite: {len(self.running)} running, {waiting} waiting",
        )

    def _count(self, job: str, finished: bool) -> None:
        if self.suite_task is None or job not in self.units:
            return
        if finished:
            self.running.discard(job)
            self.done.add(job)
        else:
            self.running.add(job)
        self._suite_line()

    def job_started(self, job: str, total: int, unit: str) -> None:
        self.tasks[job] = self.progress.add_task(job, total=total, unit=unit, rate="")
        self._count(job, finished=False)

    def job_advanced(self, job: str, done: int, rate: float) -> None:
        unit = self.progress.tasks[self.tasks[job]].fields["unit"]
        self.progress.update(self.tasks[job], completed=done, rate=f"{rate:,.1f} {unit}/s")

    def job_finished(self, job: str, note: str) -> None:
        self._count(job, finished=True)
        if job in self.tasks:
            task = self.tasks[job]
            self.progress.update(task, completed=self.progress.tasks[task].total, rate=note)
        else:
            self.progress.console.print(f"{job}: {note}")

    def message(self, text: str) -> None:
        self.progress.console.print(text)


def fail(error: UrbanexpError) -> typer.Exit:
    """One line on stderr and the error's exit code (2: a user mistake, 1: the store)."""
    typer.echo(f"error: {error}", err=True)
    return typer.Exit(error.exit_code)
