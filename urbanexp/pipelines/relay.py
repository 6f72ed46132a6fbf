"""What a job running in a Ray actor tells the driver: its MLflow calls and progress, as events in order.

A learner actor may run on any node, and only the driver writes to the tracking store (an sqlite file on
its own disk, or a server only it may reach). So the job's runner is handed a ``RelayTracker`` and a
``RelayProgress``: they record each call as an event, files included (a checkpoint, a demonstration
dataset), and the driver takes the events (``JobActor.drain``) and applies them in the order they were
made (``apply_events``). A checkpoint is therefore logged after every metric before it, as in one process.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

Files = dict[str, bytes]  # relative path -> contents


def pack(path: Path) -> Files:
    """A file (under its name) or a folder's files (under their paths inside it) as bytes."""
    path = Path(path)
    if path.is_dir():
        return {str(f.relative_to(path)): f.read_bytes() for f in sorted(path.rglob("*")) if f.is_file()}
    return {path.name: path.read_bytes()}


def unpack(files: Files, folder: Path) -> Path:
    """Write ``files`` under ``folder`` (made if need be) and return it."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        target = folder / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(data)
    return folder


class EventLog:
    """Events appended by the runner's thread and taken by the driver's ``drain`` calls, under one lock."""

    def __init__(self) -> None:
        self._events: list[tuple] = []
        self._lock = threading.Lock()

    def add(self, *event: Any) -> None:
        with self._lock:
            self._events.append(event)

    def take(self) -> list[tuple]:
        with self._lock:
            events, self._events = self._events, []
        return events


class RelayTracker:
    """The Tracker calls a job's runner makes (pipelines/train.py, adapt.py, run_suite's demos), as events.
    ``metrics`` holds the run's last logged values when the job started (a resumed run's restart count)."""

    def __init__(self, log: EventLog, metrics: dict[str, float]) -> None:
        self.log, self.metrics = log, dict(metrics)

    def log_metrics(self, run_id: str, metrics: dict[str, float], step: int) -> None:
        self.log.add("metrics", {k: float(v) for k, v in metrics.items()}, int(step))

    def flush(self, run_id: str) -> None:
        self.log.add("flush")

    def set_tag(self, run_id: str, key: str, value: str) -> None:
        self.log.add("tag", key, value)

    def log_artifact(self, run_id: str, path: str | Path, artifact_path: str | None = None) -> None:
        path = Path(path)
        self.log.add("artifact", str(path), path.name, path.is_dir(), pack(path), artifact_path)

    def last_metric(self, run_id: str, key: str, default: float = 0.0) -> float:
        return float(self.metrics.get(key, default))


class RelayProgress:
    """Progress calls as events (the driver's Progress shows them)."""

    def __init__(self, log: EventLog) -> None:
        self.log = log

    def job_started(self, job: str, total: int, unit: str) -> None:
        self.log.add("progress", "job_started", (job, total, unit))

    def job_advanced(self, job: str, done: int, rate: float) -> None:
        self.log.add("progress", "job_advanced", (job, done, rate))

    def job_finished(self, job: str, note: str) -> None:
        self.log.add("progress", "job_finished", (job, note))

    def message(self, text: str) -> None:
        self.log.add("progress", "message", (text,))


class EventSink:
    """The driver's side: applies a job's events to its run and to the Progress, and keeps, per file the actor
    logged, where the driver wrote it (``local``), and the last whole checkpoint (``checkpoint_folder``)."""

    def __init__(self, tracker, run_id: str, progress, folder: Path) -> None:
        self.tracker, self.run_id, self.progress, self.folder = tracker, run_id, progress, folder
        self.local: dict[str, Path] = {}
        self.checkpoint_folder = folder / "last-checkpoint"
        self.checkpoints = 0  # checkpoints logged (a learner restarted after one has made progress)
        self._count = 0

    def apply(self, events: list[tuple]) -> None:
        """Each event in the order the job made it (a stop raised by the Progress stops there, as in one process)."""
        for event in events:
            kind = event[0]
            if kind == "metrics":
                self.tracker.log_metrics(self.run_id, event[1], step=event[2])
            elif kind == "flush":
                self.tracker.flush(self.run_id)
            elif kind == "tag":
                self.tracker.set_tag(self.run_id, event[1], event[2])
            elif kind == "artifact":
                self._artifact(*event[1:])
            elif kind == "progress":
                getattr(self.progress, event[1])(*event[2])

    def _artifact(self, source: str, name: str, is_dir: bool, files: Files, artifact_path: str | None) -> None:
        self._count += 1
        place = self.folder / f"relayed-{self._count}"
        local = unpack(files, place / name) if is_dir else unpack(files, place) / name
        self.tracker.log_artifact(self.run_id, local, artifact_path)
        self.local[source] = local
        if artifact_path == "checkpoint" and not is_dir:  # train's pair: checkpoint.pt, then progress.json
            unpack(files, self.checkpoint_folder)
            if name.endswith(".json"):
                self.checkpoints += 1
