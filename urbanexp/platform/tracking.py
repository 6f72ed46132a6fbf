"""The tracker: the only code that writes to MLflow. Metrics are buffered and written in batches.

A suite is a parent run; each job is a nested run (tag ``mlflow.parentRunId``) tagged with its job
id, so a rerun of the same suite finds and skips the jobs that finished.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import sqlite3
import tempfile
import time
from contextlib import closing
from pathlib import Path
from typing import Any

from urbanexp.platform.config import flatten
from urbanexp.platform.errors import StoreError, UrbanexpError
from urbanexp.platform.execution import stops_held
from urbanexp.platform.integrity import check_download, digest_tags
from urbanexp.platform.locks import SQLITE_PREFIX, sqlite_path, store_lock
from urbanexp.platform.remote_store import GuardedClient, bound_http_requests, is_remote

EXPERIMENT = "urbanexp"
CACHE_ENV = "URBANEXP_CACHE_DIR"  # where the empty-store template is kept (schema_template)
PARAM_VALUE_LIMIT = 6000  # MLflow's limit on a param value [characters]
TAGS_PER_BATCH = 100  # MLflow's limit on the tags of one log_batch call
TAG_SUITE, TAG_SUITE_ID, TAG_JOB, TAG_JOB_ID, TAG_KIND = (
    "urbanexp.suite",
    "urbanexp.suite_id",
    "urbanexp.job",
    "urbanexp.job_id",
    "urbanexp.kind",
)

PARENT_RUN_TAG = "mlflow.parentRunId"  # MLflow's own tag for nested runs


def filter_literal(value: str, what: str = "value") -> str:
    """``value`` as a string literal for an MLflow filter string.

    MLflow's filter parser has no escapes: a literal ends at the next quote of its kind. So the value is
    quoted with a kind it does not contain (a name like ``x' or ...`` can then not rewrite the filter),
    and one holding both kinds cannot be searched for at all.
    """
    for quote in ("'", '"'):
        if quote not in value:
            return f"{quote}{value}{quote}"
    raise UrbanexpError(
        f"{what} {value!r} holds both ' and \"; MLflow cannot search for it: give one without one of the two quotes"
    )


class HeldStopsClient:
    """An MlflowClient of a local (sqlite) store whose every call finishes before a SIGTERM or Ctrl-C stops the
    driver (platform/execution.py ``stops_held``): a commit cut in the middle left the database locked."""

    def __init__(self, client) -> None:
        self._client = client

    def __getattr__(self, name: str) -> Any:
        attribute = getattr(self._client, name)
        if not callable(attribute):
            return attribute

        def held(*args, **kwargs):
            with stops_held():
                return attribute(*args, **kwargs)

        return held


def guarded_client(client, uri: str):
    """For a local store, a HeldStopsClient; for a tracking server, a GuardedClient with bounded requests and a
    bounded wait when it stops answering (platform/remote_store.py)."""
    if not is_remote(uri):
        return HeldStopsClient(client)
    bound_http_requests()
    return GuardedClient(client, uri)


def resolve_tracking_uri(uri: str | None) -> str:
    """``--tracking-uri``, else ``MLFLOW_TRACKING_URI``, else an sqlite file in the working directory."""
    return uri or os.environ.get("MLFLOW_TRACKING_URI") or f"{SQLITE_PREFIX}{Path.cwd() / 'mlflow.db'}"


def find_run(client, run_id: str):
    """The run with this id, or None where the store has none (any other MLflow failure is raised)."""
    from mlflow.exceptions import MlflowException

    try:
        return client.get_run(run_id)
    except MlflowException as exc:
        if exc.error_code in ("RESOURCE_DOES_NOT_EXIST", "INVALID_PARAMETER_VALUE"):
            return None
        raise


POLICY_KINDS = ("train", "adapt")  # job kinds whose runs leave a policy checkpoint (what ``policy_from`` names)


def find_policy_run(client, run_id: str, uri: str):
    """The run ``run_id`` if it is a job run that left a policy (a training or adaptation run); else a user's
    mistake, one line: no such run, or a run of another kind (an evaluation, a suite, demonstrations)."""
    run = find_run(client, run_id)
    if run is None:
        raise UrbanexpError(
            f"no run '{run_id}' in {uri}; pass the run id of a finished training job (MLflow UI or `urbanexp report`)"
        )
    kind = run.data.tags.get(TAG_KIND)
    if kind is not None and kind not in POLICY_KINDS:
        raise UrbanexpError(
            f"run '{run_id}' ({run.info.run_name}) is a {kind} run, not a training run; pass the run id of a "
            "finished training job (MLflow UI or `urbanexp report`)"
        )
    return run


def download_artifact(client, run_id: str, artifact: str, dst: str | Path, verify: bool = True, run=None) -> Path:
    """The run's artifact downloaded under ``dst``; a StoreError (one line) where the store no longer has it, an
    ArtifactChangedError where a file differs from the SHA-256 recorded when it was logged (platform/integrity.py;
    ``verify`` False only for what may legitimately be torn: an interrupted run's last checkpoint, which its
    progress.json checks). ``run``: the run, if the caller has it (saves a lookup)."""
    from mlflow.exceptions import MlflowException

    try:
        local = Path(client.download_artifacts(run_id, artifact, str(dst)))
    except (MlflowException, OSError) as exc:
        if isinstance(exc, MlflowException) and exc.error_code != "RESOURCE_DOES_NOT_EXIST":
            raise
        if isinstance(exc, PermissionError):
            raise StoreError(
                f"artifact '{artifact}' of run {run_id} cannot be read from the store at {client.tracking_uri} "
                f"({exc.strerror}: {exc.filename}); give this user read access to the store's artifacts"
            ) from None
        raise StoreError(
            f"artifact '{artifact}' of run {run_id} is missing from the store at {client.tracking_uri} (deleted, "
            "or its upload was cut short); restore the artifacts, or run the suite again with --fresh"
        ) from None
    if verify:
        check_download(run or client.get_run(run_id), artifact, local)
    return local


def child_runs(client, experiment_id: str, parent_run_id: str, newest_first: bool = False) -> list:
    """The nested (job) runs of a suite run, up to 1000."""
    return client.search_runs(
        [experiment_id],
        f"tags.`{PARENT_RUN_TAG}` = '{parent_run_id}'",
        order_by=["attributes.start_time DESC"] if newest_first else None,
        max_results=1000,
    )


class Tracker:
    """Buffers metrics per run and writes them in batches; a resumed run never logs a step twice.

    ``resume(run_id)`` reads the last step the store holds for each of the run's metrics; from then on a
    metric at or below that step is dropped. So a training job resumed from a checkpoint before its last
    flush (a kill -9 after the 10-second flush, a crash, Ctrl-C) keeps the values first logged for those
    steps and logs only the steps after them.
    """

    def __init__(self, tracking_uri: str | None = None, experiment: str = EXPERIMENT, flush_every: int = 500) -> None:
        from mlflow.tracking import MlflowClient  # imported here: the CLI's --help must not pay for MLflow

        logging.getLogger("mlflow").setLevel(logging.WARNING)  # no INFO lines about creating database tables
        self.uri = resolve_tracking_uri(tracking_uri)
        database = sqlite_path(self.uri)
        with store_lock(self.uri):  # creating the client creates the schema: the lock makes that one process's job
            if database is not None and not database.exists():
                _create_sqlite_store(database, experiment)
            self.client = guarded_client(MlflowClient(tracking_uri=self.uri), self.uri)
            found = self.client.get_experiment_by_name(experiment)
            if found is None:  # a server store, or an sqlite one made by another tool
                location = None if database is None else _artifact_location(database)
                self.experiment_id = self.client.create_experiment(experiment, artifact_location=location)
            else:
                self.experiment_id = found.experiment_id
        self.flush_every = flush_every
        self.flush_seconds = 10.0  # so the MLflow UI shows a running job's curves while it trains
        self._metrics: dict[str, list] = {}
        self._flushed_at: dict[str, float] = {}
        self._logged_up_to: dict[str, dict[str, int]] = {}  # run -> metric -> last step in the store (resumed runs)

    def start_run(self, name: str, tags: dict[str, str], parent_run_id: str | None = None) -> str:
        tags = dict(tags)
        if parent_run_id:
            tags[PARENT_RUN_TAG] = parent_run_id
        run = self.client.create_run(self.experiment_id, tags=tags, run_name=name)
        return run.info.run_id

    def log_params(self, run_id: str, params: dict[str, Any]) -> None:
        from mlflow.entities import Param

        flat = flatten(params)
        items = [Param(k[:250], _param_value(v)) for k, v in sorted(flat.items())]
        for i in range(0, len(items), 100):
            self.client.log_batch(run_id, params=items[i : i + 100])
        self.log_dict(run_id, params, "config.json")

    def log_metrics(self, run_id: str, metrics: dict[str, float], step: int) -> None:
        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        buf = self._metrics.setdefault(run_id, [])
        floor = self._logged_up_to.get(run_id, {})
        buf.extend(Metric(k, float(v), now, int(step)) for k, v in metrics.items() if int(step) > floor.get(k, -1))
        # A run's first metrics are written at once (whatever the machine's uptime: monotonic time starts
        # at boot), then every flush_every metrics or flush_seconds.
        last = self._flushed_at.get(run_id)
        if len(buf) >= self.flush_every or last is None or time.monotonic() - last > self.flush_seconds:
            self.flush(run_id)

    def last_metric(self, run_id: str, key: str, default: float = 0.0) -> float:
        """The latest value the store holds of a run's metric (``default`` where it has none)."""
        return float(self.client.get_run(run_id).data.metrics.get(key, default))

    def flush(self, run_id: str) -> None:
        self._flushed_at[run_id] = time.monotonic()
        buf = self._metrics.pop(run_id, [])
        for i in range(0, len(buf), 1000):
            self.client.log_batch(run_id, metrics=buf[i : i + 1000])

    def resume(self, run_id: str) -> dict[str, int]:
        """Mark ``run_id`` RUNNING again and return (and from now on respect) its last logged step per metric."""
        run = self.client.get_run(run_id)
        floor = {key: max(m.step for m in self.client.get_metric_history(run_id, key)) for key in run.data.metrics}
        self._logged_up_to[run_id] = floor
        self.client.update_run(run_id, status="RUNNING")
        return floor

    def log_artifact(self, run_id: str, path: str | Path, artifact_path: str | None = None) -> None:
        """Upload a file or a folder's files, then tag the run with each file's SHA-256 (platform/integrity.py)."""
        path = Path(path)
        if path.is_dir():
            self.client.log_artifacts(run_id, str(path), artifact_path)
            name = artifact_path or ""
        else:
            self.client.log_artifact(run_id, str(path), artifact_path)
            name = f"{artifact_path}/{path.name}" if artifact_path else path.name
        self._set_tags(run_id, digest_tags(path, name))

    def log_dict(self, run_id: str, data: Any, name: str) -> None:
        with tempfile.TemporaryDirectory() as tmp:
            file = Path(tmp) / name
            file.write_text(json.dumps(data, indent=2, sort_keys=True, default=str))
            self.log_artifact(run_id, file)

    def _set_tags(self, run_id: str, tags: dict[str, str]) -> None:
        from mlflow.entities import RunTag

        items = [RunTag(k, v) for k, v in tags.items()]
        for i in range(0, len(items), TAGS_PER_BATCH):
            self.client.log_batch(run_id, tags=items[i : i + TAGS_PER_BATCH])

    def end_run(self, run_id: str, status: str = "FINISHED") -> None:
        self.flush(run_id)
        self.client.set_terminated(run_id, status=status)

    def set_tag(self, run_id: str, key: str, value: str) -> None:
        self.client.set_tag(run_id, key, value)

    def find_suite_run(self, suite_id: str) -> str | None:
        """The latest parent run of the suite with this resolved-spec id, if any."""
        runs = self.client.search_runs(
            [self.experiment_id],
            f"tags.`{TAG_SUITE_ID}` = '{suite_id}'",
            order_by=["attributes.start_time DESC"],
            max_results=1,
        )
        return runs[0].info.run_id if runs else None

    def finished_job_runs(self, parent_run_id: str) -> dict[str, str]:
        """job id -> run id of the finished nested runs of a suite run."""
        runs = child_runs(self.client, self.experiment_id, parent_run_id)
        return {
            r.data.tags[TAG_JOB_ID]: r.info.run_id
            for r in runs
            if r.info.status == "FINISHED" and TAG_JOB_ID in r.data.tags
        }

    def mark_stale_runs_killed(self, parent_run_id: str) -> list[str]:
        """Mark the nested runs still RUNNING as KILLED and return their names: called by a driver that holds the
        suite's lock (``platform/locks.py``), such a run was left by a driver that was killed (kill -9, a crash)."""
        stale = [r for r in child_runs(self.client, self.experiment_id, parent_run_id) if r.info.status == "RUNNING"]
        for r in stale:
            self.client.set_terminated(r.info.run_id, status="KILLED")
        return sorted(r.info.run_name for r in stale)

    def interrupted_job_runs(self, parent_run_id: str, marker: str) -> dict[str, str]:
        """job id -> run id of the latest unfinished nested run that logged the artifact ``marker``."""
        runs = child_runs(self.client, self.experiment_id, parent_run_id, newest_first=True)
        found: dict[str, str] = {}
        for r in runs:
            job_id = r.data.tags.get(TAG_JOB_ID)
            if r.info.status == "FINISHED" or job_id is None or job_id in found:
                continue
            folder, _, name = marker.rpartition("/")
            if name in [Path(a.path).name for a in self.client.list_artifacts(r.info.run_id, folder or None)]:
                found[job_id] = r.info.run_id
        return found

    def download(self, run_id: str, artifact: str, dst: str | Path, verify: bool = True) -> Path:
        return download_artifact(self.client, run_id, artifact, dst, verify)


def artifact_root(database: Path) -> Path:
    """The artifact folder of an sqlite store: beside the database, not in the working directory."""
    return database.parent / "mlartifacts"


def _artifact_location(database: Path) -> str:
    return artifact_root(database).resolve().as_uri()


def _create_sqlite_store(database: Path, experiment: str) -> None:
    """Create the store and its experiment in a file beside ``database``, then move it into place: MLflow's
    schema creation takes many transactions, and a driver killed halfway would leave a store no run opens.

    The schema comes from a copy of ``schema_template()`` where one can be made (MLflow's 40-odd migrations take
    3.5 s on a new file; a copy, 0.06 s); its ``Default`` experiment then keeps artifacts beside the database too.
    """
    from mlflow.tracking import MlflowClient

    making = database.with_name(database.name + ".creating")
    making.unlink(missing_ok=True)  # what a driver killed while creating left (the caller holds the store lock)
    template = schema_template()
    if template is not None:
        try:
            shutil.copyfile(template, making)
            with closing(sqlite3.connect(making)) as db, db:  # the copy's Default experiment names the template's
                db.execute(
                    "UPDATE experiments SET artifact_location = ? WHERE experiment_id = 0",
                    (f"{_artifact_location(database)}/0",),
                )
        except (OSError, sqlite3.Error):  # a damaged template: MLflow makes this store, the next start a new template
            making.unlink(missing_ok=True)
            template.unlink(missing_ok=True)
    MlflowClient(tracking_uri=f"{SQLITE_PREFIX}{making}").create_experiment(
        experiment, artifact_location=_artifact_location(database)
    )
    os.replace(making, database)


def schema_template() -> Path | None:
    """An empty sqlite store with this MLflow version's schema, made once in the cache folder
    (``URBANEXP_CACHE_DIR``, else ``$XDG_CACHE_HOME/urbanexp`` or ``~/.cache/urbanexp``); None where that folder
    cannot be written (each new store is then made by MLflow's migrations)."""
    import mlflow
    from mlflow.tracking import MlflowClient

    try:
        folder = Path(
            os.environ.get(CACHE_ENV) or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "urbanexp"
        )
        template = folder / f"mlflow-{mlflow.__version__}-schema.db"
        if template.is_file():
            return template
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=folder) as making:  # a new file, as for a store made without it
            database = Path(making) / template.name
            MlflowClient(tracking_uri=f"{SQLITE_PREFIX}{database}").search_experiments()  # creates the schema
            os.replace(database, template)  # whole or not at all: two drivers making it at once each move a whole one
    except (OSError, RuntimeError):  # RuntimeError: no home folder to be found
        return None
    return template


def _param_value(value: Any) -> str:
    text = json.dumps(value) if isinstance(value, (list, dict)) else str(value)
    return text if len(text) <= PARAM_VALUE_LIMIT else text[: PARAM_VALUE_LIMIT - 3] + "..."
