"""Progress hooks: pipelines report through these, and only the CLI decides how to show them."""

from __future__ import annotations

from typing import Protocol


class Progress(Protocol):
    def job_started(self, job: str, total: int, unit: str) -> None: ...

    def job_advanced(self, job: str, done: int, rate: float) -> None: ...

    def job_finished(self, job: str, note: str) -> None: ...

    def message(self, text: str) -> None: ...


class SilentProgress:
    def job_started(self, job: str, total: int, unit: str) -> None:
        pass

    def job_advanced(self, job: str, done: int, rate: float) -> None:
        pass

    def job_finished(self, job: str, note: str) -> None:
        pass

    def message(self, text: str) -> None:
        pass
