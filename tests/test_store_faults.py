"""Faults of the store and of what is read from it: a changed artifact is refused by every reader, a read-only
store is one line, and a YAML alias bomb is refused before it costs memory (issue: faults in the store)."""

import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient
from test_cli_failures import assert_one_line, invoke  # tests/, beside this file

from urbanexp.platform.integrity import SHA_TAG_PREFIX
from urbanexp.platform.records import EPISODES_ARTIFACT
from urbanexp.platform.tracking import EXPERIMENT, TAG_JOB, TAG_KIND, TAG_SUITE, Tracker, child_runs

SUITE = """
name: faults
workers: 1
envs_per_worker: 1
scenario: {name: town-grid, params: {duration: 4.0}}
jobs:
  - {name: train, kind: train, agent: {name: ppo-gnn}, total_steps: 32, rollout_steps: 16}
  - {name: eval, kind: evaluate, policy_from: train, episodes: 2}
"""


def _artifact_file(uri: str, run_id: str, artifact: str) -> Path:
    run = MlflowClient(uri).get_run(run_id)
    return Path(run.info.artifact_uri.removeprefix("file://")) / artifact


def _flip(path: Path, offset: int) -> None:
    """Change one byte in place: the same size, other content."""
    data = bytearray(path.read_bytes())
    data[offset] ^= 0xFF
    path.write_bytes(bytes(data))


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished suite run (a training job and the evaluation of its policy) in its own store."""
    here = tmp_path_factory.mktemp("faults")
    (here / "suite.yaml").write_text(SUITE)
    uri = f"sqlite:///{here / 'mlflow.db'}"
    old = os.getcwd()
    os.chdir(here)
    try:
        result = invoke(["run-suite", "suite.yaml", "--tracking-uri", uri, "--no-report"])
    finally:
        os.chdir(old)
    assert result.exit_code == 0, result.output
    client = MlflowClient(uri)
    runs = child_runs(client, client.get_experiment_by_name(EXPERIMENT).experiment_id, _suite_run(client))
    return here, uri, {r.data.tags[TAG_JOB]: r.info.run_id for r in runs}


def _suite_run(client) -> str:
    experiment = client.get_experiment_by_name(EXPERIMENT).experiment_id
    return client.search_runs([experiment], f"tags.`{TAG_KIND}` = 'suite'")[0].info.run_id


@pytest.mark.slow
def test_a_checkpoint_changed_in_place_is_refused_by_every_reader(finished, monkeypatch):
    here, uri, runs = finished
    monkeypatch.chdir(here)
    checkpoint = _artifact_file(uri, runs["train"], "checkpoint/checkpoint.pt")
    original = checkpoint.read_bytes()
    assert MlflowClient(uri).get_run(runs["train"]).data.tags[SHA_TAG_PREFIX + "checkpoint/checkpoint.pt"]
    _flip(checkpoint, len(original) // 2)
    try:
        message = f"artifact 'checkpoint/checkpoint.pt' of run {runs['train']} (train) does not match the SHA-256"
        # the rerun skips the finished jobs, but reads the checkpoint it would hand on: after its progress lines, the
        # error is one line
        rerun = invoke(["run-suite", "suite.yaml", "--tracking-uri", uri, "--no-report"])
        assert rerun.exit_code == 1 and "Traceback" not in rerun.output, rerun.output
        assert rerun.output.strip().splitlines()[-1].startswith(f"error: {message}")
        assert sum(line.startswith("error:") for line in rerun.output.splitlines()) == 1
        assert_one_line(invoke(["export-policy", runs["train"], "--tracking-uri", uri]), message, 1)
        assert_one_line(invoke(["adapt", runs["train"], "--scenario", "bridge", "--tracking-uri", uri]), message, 1)
        assert not (here / "policy.onnx").exists()
    finally:
        checkpoint.write_bytes(original)


@pytest.mark.slow
def test_an_episode_record_changed_or_cut_short_is_refused_by_the_report(finished, monkeypatch):
    here, uri, runs = finished
    monkeypatch.chdir(here)
    (evaluation,) = [run for job, run in runs.items() if job != "train"]
    records = _artifact_file(uri, evaluation, EPISODES_ARTIFACT)
    original = records.read_bytes()
    try:
        _flip(records, len(original) // 3)
        message = f"artifact '{EPISODES_ARTIFACT}' of run {evaluation}"
        assert_one_line(invoke(["report", "faults", "--tracking-uri", uri, "--no-replays"]), message, 1)
        records.write_bytes(original[: len(original) // 2])
        assert_one_line(invoke(["report", "faults", "--tracking-uri", uri, "--no-replays"]), message, 1)
        assert not (here / "report").exists()
    finally:
        records.write_bytes(original)


def test_a_record_from_before_digests_that_parquet_cannot_read_is_one_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    tracker = Tracker(f"sqlite:///{tmp_path / 'mlflow.db'}")
    parent = tracker.start_run("suite:old", {TAG_SUITE: "old", TAG_KIND: "suite"})
    evaluation = tracker.start_run("eval", {TAG_KIND: "evaluate", TAG_JOB: "eval"}, parent_run_id=parent)
    (tmp_path / EPISODES_ARTIFACT).write_bytes(b"PAR1 cut short")
    tracker.log_artifact(evaluation, tmp_path / EPISODES_ARTIFACT)
    tracker.client.delete_tag(evaluation, SHA_TAG_PREFIX + EPISODES_ARTIFACT)  # as logged before digests existed
    tracker.end_run(evaluation)
    tracker.end_run(parent)
    result = invoke(["report", "old", "--tracking-uri", tracker.uri, "--no-replays"])
    assert_one_line(result, f"artifact '{EPISODES_ARTIFACT}' of run {evaluation} (eval) cannot be read as parquet", 1)


def test_a_store_on_a_read_only_filesystem_is_one_line(finished, tmp_path, monkeypatch):
    here, uri, _ = finished
    mount = tmp_path / "read-only"
    mount.mkdir()
    copy = tmp_path / "copy"
    subprocess.run(["cp", "-a", str(here), str(copy)], check=True)
    subprocess.run(["rm", "-rf", str(copy / "mlflow.db.locks")], check=True)
    made = subprocess.run(["mount", "--bind", str(copy), str(mount)], capture_output=True)
    if made.returncode != 0:
        pytest.skip(f"a read-only bind mount needs root: {made.stderr.decode().strip()}")
    try:
        subprocess.run(["mount", "-o", "remount,bind,ro", str(mount)], check=True)
        monkeypatch.chdir(tmp_path)
        store = f"sqlite:///{mount / 'mlflow.db'}"
        message = f"cannot write the lock file {mount / 'mlflow.db.locks'} beside the tracking store (Read-only"
        assert_one_line(
            invoke(["run-suite", str(mount / "suite.yaml"), "--tracking-uri", store, "--fresh"]), message, 1
        )
        assert_one_line(invoke(["report", "faults", "--tracking-uri", store, "--no-replays"]), message, 1)
        assert not (tmp_path / "report").exists()
    finally:
        subprocess.run(["umount", str(mount)], check=True)


BOMB = (
    "name: bomb\ndescription: &a0 [x, x, x, x, x, x, x, x, x]\n"
    + "".join(f"k{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]\n" for i in range(1, 10))
    + "jobs: [{name: e, kind: evaluate, agent: {name: astar}, episodes: 1}]\n"
)


def test_a_yaml_alias_bomb_is_refused_within_a_memory_limit(tmp_path):
    path = tmp_path / "bomb.yaml"
    path.write_text(BOMB)
    assert len(BOMB) < 1500

    def limit_memory():  # the whole process, imports included: far below the 8 GB the bomb reached
        resource.setrlimit(resource.RLIMIT_AS, (6 << 30, 6 << 30))

    code = "from urbanexp.suites.suite import load_suite; import sys; load_suite(sys.argv[1])"
    done = subprocess.run(
        [sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=120, preexec_fn=limit_memory
    )
    assert done.returncode != 0
    last = done.stderr.strip().splitlines()[-1]
    assert "ConfigError" in last and "aliases" in last and "expand to more than 100,000 values" in last, done.stderr
    assert "MemoryError" not in done.stderr
