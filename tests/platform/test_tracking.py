"""The tracker buffers metrics and writes them in batches, on flush and at the end of a run (real sqlite store)."""

import json
import sqlite3
from contextlib import closing
from pathlib import Path

import mlflow
import pytest
from mlflow.tracking import MlflowClient

from urbanexp.platform.tracking import CACHE_ENV, PARAM_VALUE_LIMIT, Tracker


@pytest.fixture(scope="module")
def tracker(tmp_path_factory):
    return Tracker(f"sqlite:///{tmp_path_factory.mktemp('mlflow') / 'store.db'}", flush_every=5)


@pytest.fixture
def run(tracker):
    tracker.flush_seconds = 3600.0  # no flush on time unless a test asks for it
    return tracker.start_run("job", {"urbanexp.job": "job"})


def stored(tracker, run_id, keys=("a", "b")):
    return sorted((m.key, m.step, m.value) for k in keys for m in tracker.client.get_metric_history(run_id, k))


def test_metrics_are_buffered_until_a_batch_is_full_or_flushed(tracker, run):
    tracker.log_metrics(run, {"a": 1.0, "b": 2.0}, step=0)
    assert stored(tracker, run) == [("a", 0, 1.0), ("b", 0, 2.0)]  # a run's first metrics are written at once
    tracker.log_metrics(run, {"a": 1.5, "b": 2.5}, step=1)
    tracker.log_metrics(run, {"a": 1.5, "b": 2.5}, step=2)
    assert len(stored(tracker, run)) == 2  # four buffered, fewer than flush_every
    tracker.log_metrics(run, {"a": 3.0, "b": 4.0}, step=3)
    assert len(stored(tracker, run)) == 8  # six reached flush_every: the whole buffer is written
    tracker.log_metrics(run, {"a": 5.0}, step=4)
    assert len(stored(tracker, run)) == 8
    tracker.flush(run)
    assert stored(tracker, run)[4] == ("a", 4, 5.0)
    tracker.log_metrics(run, {"b": 6.0}, step=5)
    tracker.end_run(run)  # ending a run writes what is left
    assert ("b", 5, 6.0) in stored(tracker, run) and len(stored(tracker, run)) == 10
    assert tracker.client.get_run(run).info.status == "FINISHED"


def test_metrics_are_flushed_after_flush_seconds(tracker, run):
    tracker.log_metrics(run, {"a": 1.0}, step=0)
    tracker.flush_seconds = 0.0
    tracker.log_metrics(run, {"a": 2.0}, step=1)
    assert [s for _, s, _ in stored(tracker, run)] == [0, 1]


def test_runs_are_buffered_apart_and_large_buffers_are_written_whole(tracker, run):
    other = tracker.start_run("other", {})
    tracker.flush_every = 10_000
    try:
        tracker.log_metrics(run, {"a": 0.0}, step=0)
        tracker.log_metrics(other, {"a": 0.0}, step=0)
        for step in range(1, 2501):  # more than one log_batch request holds
            tracker.log_metrics(run, {"a": float(step)}, step=step)
        tracker.log_metrics(other, {"b": 1.0}, step=1)
        assert len(stored(tracker, run)) == 1 and len(stored(tracker, other)) == 1
        tracker.flush(run)
        assert [s for _, s, _ in stored(tracker, run)] == list(range(2501))
        assert len(stored(tracker, other)) == 1  # flushing one run leaves the other's buffer alone
        tracker.flush(other)
        assert stored(tracker, other) == [("a", 0, 0.0), ("b", 1, 1.0)]
    finally:
        tracker.flush_every = 5


def test_params_are_flattened_batched_and_long_values_shortened(tracker, run, tmp_path):
    long = "x" * (PARAM_VALUE_LIMIT + 100)
    params = {"agent": {f"p{i:03d}": i for i in range(150)}, "long": long, "sizes": [1, 2]}
    tracker.log_params(run, params)
    logged = tracker.client.get_run(run).data.params
    assert len(logged) == 152 and logged["agent.p149"] == "149" and logged["sizes"] == "[1, 2]"
    assert len(logged["long"]) == PARAM_VALUE_LIMIT and logged["long"].endswith("...")
    config = json.loads(tracker.download(run, "config.json", tmp_path).read_text())
    assert config["long"] == long  # the artifact keeps the whole value


def test_a_resumed_run_never_logs_a_step_twice(tracker, run):
    """Steps 1-5 reached the store before the driver died; the resume (from a checkpoint at step 2) logs
    steps 3-8 again: the store keeps the first value of 3-5 and gains 6-8, each step once."""
    for step in range(1, 6):
        tracker.log_metrics(run, {"a": float(step), "b": float(step)}, step=step)
    tracker.flush(run)
    again = Tracker(tracker.uri)
    assert again.resume(run) == {"a": 5, "b": 5}
    assert again.client.get_run(run).info.status == "RUNNING"
    for step in range(3, 9):
        again.log_metrics(run, {"a": 10.0 * step, "b": 10.0 * step}, step=step)
    again.end_run(run)
    history = stored(tracker, run, keys=("a",))
    assert [s for _, s, _ in history] == list(range(1, 9))
    assert [v for _, _, v in history] == [1.0, 2.0, 3.0, 4.0, 5.0, 60.0, 70.0, 80.0]


def test_runs_left_running_under_a_suite_are_marked_killed(tracker):
    parent = tracker.start_run("suite:x", {})
    left = tracker.start_run("train", {}, parent_run_id=parent)
    done = tracker.start_run("eval", {}, parent_run_id=parent)
    tracker.end_run(done)
    assert tracker.mark_stale_runs_killed(parent) == ["train"]
    assert tracker.client.get_run(left).info.status == "KILLED"
    assert tracker.client.get_run(done).info.status == "FINISHED"
    assert tracker.mark_stale_runs_killed(parent) == []


def test_a_new_store_appears_whole_or_not_at_all(tmp_path):
    """MLflow creates its schema in many transactions: the store is made beside the database and moved into
    place, so a driver killed halfway leaves only the half-made file, which the next start replaces."""
    (tmp_path / "mlflow.db.creating").write_bytes(b"half a schema")
    tracker = Tracker(f"sqlite:///{tmp_path / 'mlflow.db'}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mlflow.db", "mlflow.db.locks"]
    assert tracker.client.get_experiment(tracker.experiment_id).artifact_location == (
        (tmp_path / "mlartifacts").resolve().as_uri()
    )


def _schema(database: Path) -> list[tuple]:
    """Every table and index with the lines of its definition, sorted (MLflow's migrations write a table's
    constraints in an order that changes from one process to the next), and the migration the store is at."""
    with closing(sqlite3.connect(database)) as db:
        tables = db.execute("SELECT type, name, sql FROM sqlite_master ORDER BY name").fetchall()
        lines = [
            (kind, name, sorted(line.strip().rstrip(",") for line in (sql or "").splitlines()))
            for kind, name, sql in tables
        ]
        return lines + db.execute("SELECT version_num FROM alembic_version").fetchall()


def test_a_new_store_copied_from_the_schema_template_is_the_store_mlflow_makes(tmp_path, monkeypatch):
    """New stores start as a copy of an empty one made once per MLflow version (its 40-odd migrations cost 3.5 s
    a store); without a cache folder that can be written, MLflow makes the store; either way the same schema."""
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    first, second = tmp_path / "a" / "mlflow.db", tmp_path / "b" / "mlflow.db"
    for database in (first, second):
        database.parent.mkdir()
        Tracker(f"sqlite:///{database}").start_run("x", {})
    assert [p.name for p in (tmp_path / "cache").iterdir()] == [f"mlflow-{mlflow.__version__}-schema.db"]
    (tmp_path / "ro").touch()
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "ro" / "cache"))  # under a file: cannot be made
    (tmp_path / "c").mkdir()
    Tracker(f"sqlite:///{tmp_path / 'c' / 'mlflow.db'}")
    assert _schema(second) == _schema(first) == _schema(tmp_path / "c" / "mlflow.db")
    for database in (second, tmp_path / "c" / "mlflow.db"):
        client = MlflowClient(f"sqlite:///{database}")
        assert sorted(e.name for e in client.search_experiments()) == ["Default", "urbanexp"]
    copied = Tracker(f"sqlite:///{second}").client.get_experiment("0").artifact_location
    assert copied == f"{(second.parent / 'mlartifacts').resolve().as_uri()}/0"


def test_a_damaged_schema_template_is_set_aside_and_the_store_made_by_mlflow(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    (tmp_path / "cache").mkdir()
    template = tmp_path / "cache" / f"mlflow-{mlflow.__version__}-schema.db"
    template.write_bytes(b"not a database at all, " * 200)
    tracker = Tracker(f"sqlite:///{tmp_path / 'mlflow.db'}")
    tracker.end_run(tracker.start_run("x", {}))
    assert [r.info.run_name for r in tracker.client.search_runs([tracker.experiment_id])] == ["x"]
    assert not template.exists()  # the next new store makes a good one
