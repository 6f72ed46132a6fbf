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
    """Jobs, steps and steps/s as rich progress bars."""

    def __init__(self, progress: Progress) -> None:
        self.progress = progress
        self.tasks: dict[str, int] = {}

    def job_started(self, job: str, total: int, unit: str) -> None:
        self.tasks[job] = self.progress.add_task(job, total=total, unit=unit, rate="")

    def job_advanced(self, job: str, done: int, rate: float) -> None:
        unit = self.progress.tasks[self.tasks[job]].fields["unit"]
        self.progress.update(self.tasks[job], completed=done, rate=f"{rate:,.1f} {unit}/s")

    def job_finished(self, job: str, note: str) -> None:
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
