"""Every user-facing failure is one line: exit 2 for the user's mistake, 1 for a store that is down or damaged.

Nothing is written where the command fails (no mlflow.db, no report), and all of it is found before a job runs.
"""

import socket
import time

import pytest
from typer.testing import CliRunner

from urbanexp.cli import app
from urbanexp.platform.tracking import TAG_JOB_ID, TAG_KIND, TAG_SUITE, Tracker

GOOD = """
name: tiny
scenario: {name: town-grid}
jobs:
  - {name: eval, kind: evaluate, agent: {name: astar}, episodes: 1}
"""
TRAIN = """
name: tiny
scenario: {name: town-grid}
jobs:
  - {name: train, kind: train, agent: {name: ppo-gnn}, total_steps: 64, rollout_steps: 16}
"""


def with_params(params: str) -> str:
    return GOOD.replace("{name: town-grid}", f"{{name: town-grid, params: {{{params}}}}}")


# Values no honest suite holds: each is named with the range it must lie in.
ABSURD = {
    "total_steps": (
        TRAIN.replace("total_steps: 64", "total_steps: 1000000000000"),
        "total_steps must be an integer 1-1,000,000,000, got 1,000,000,000,000",
    ),
    "rollout_steps": (
        TRAIN.replace("rollout_steps: 16", "rollout_steps: 10000000"),
        "rollout_steps must be an integer 1-100,000",
    ),
    "workers": (GOOD.replace("name: tiny", "name: tiny\nworkers: 1000"), "workers must be an integer 1-256, got 1,000"),
    "envs_per_worker": (
        GOOD.replace("name: tiny", "name: tiny\nenvs_per_worker: 0"),
        "envs_per_worker must be an integer 1-64, got 0",
    ),
    "episodes": (
        GOOD.replace("episodes: 1", "episodes: 2000000000"),
        "episodes must be an integer 1-1,000,000, got 2,000,000,000",
    ),
    "traffic_density": (with_params("traffic_density: 1e9"), "traffic_density must be 0-150 per km of lane"),
    "obstacle_density": (with_params("obstacle_density: 151"), "obstacle_density must be 0-150 per km of lane"),
    "randomized_traffic": (
        with_params("randomize: {enabled: true, traffic_density: [0, 1e9]}"),
        "0 <= low <= high <= 150",
    ),
    "learning_rate": (
        TRAIN.replace("{name: ppo-gnn}", "{name: ppo-gnn, params: {learning_rate: 1e15}}"),
        "learning_rate must be in (0, 1], got 1e+15",
    ),
    "infinite_duration": (with_params("duration: .inf"), "duration: expected a finite number, got inf"),
    "nan_duration": (with_params("duration: .nan"), "expected a finite number, got nan"),
    "null_weather": (with_params("weather: null"), "weather: expected a mapping of keys, got null"),
    "negative_seed": (
        TRAIN.replace("rollout_steps: 16", "rollout_steps: 16, seed: -1"),
        "seed must be a non-negative integer, got -1",
    ),
    "huge_duration": (with_params("duration: 1e308"), "duration must be more than 0 and at most 3600 s"),
    "year_long_duration": (with_params("duration: 1e9"), "duration must be more than 0 and at most 3600 s"),
    "blank_job_name": (GOOD.replace("name: eval", "name: ''"), "job names must not be blank: jobs 0"),
    "too_many_jobs": (
        GOOD.split("jobs:")[0]
        + "jobs:\n"
        + "".join(f"  - {{name: e{i}, kind: evaluate, agent: {{name: astar}}, episodes: 1}}\n" for i in range(501)),
        "a suite file may list at most 500 jobs, this one lists 501",
    ),
    "empty_file": ("", "suite.yaml is empty"),
    "only_a_comment": ("# nothing yet\n", "suite.yaml is empty"),
}


def invoke(args):
    return CliRunner().invoke(app, args, catch_exceptions=False, env={"MLFLOW_TRACKING_URI": ""})


def assert_one_line(result, message, exit_code=2):
    assert result.exit_code == exit_code, result.output
    assert message in result.output
    assert "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) == 1, result.output


@pytest.fixture
def here(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize("case", sorted(ABSURD))
def test_absurd_values_and_empty_files_are_one_line(case, here):
    text, message = ABSURD[case]
    (here / "suite.yaml").write_text(text)
    assert_one_line(invoke(["run-suite", "suite.yaml"]), message)
    assert_one_line(invoke(["run-suite", "suite.yaml", "--plan"]), message)  # --plan shares the bounds
    assert sorted(p.name for p in here.iterdir()) == ["suite.yaml"]


def test_a_suite_path_that_is_a_device_is_named_as_such(here):
    (here / "zero.yaml").symlink_to("/dev/zero")
    assert_one_line(invoke(["run-suite", "zero.yaml"]), "suite file 'zero.yaml' is a character device, not a regular")


def test_a_binary_suite_file_is_one_line(here):
    (here / "suite.yaml").write_bytes(b"\xff\xfe\x00binary")
    assert_one_line(invoke(["run-suite", "suite.yaml"]), "is not UTF-8 text (byte 0xff at offset 0)")
    assert sorted(p.name for p in here.iterdir()) == ["suite.yaml"]


def test_an_unknown_tracking_scheme_is_a_user_mistake(here):
    (here / "suite.yaml").write_text(GOOD)
    assert_one_line(invoke(["run-suite", "suite.yaml", "--tracking-uri", "garbage://x"]), "unknown scheme 'garbage://'")
    assert sorted(p.name for p in here.iterdir()) == ["suite.yaml"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("command", ["run-suite", "report"])
def test_a_tracking_server_that_does_not_answer_fails_within_seconds(command, here):
    (here / "suite.yaml").write_text(GOOD)
    uri = f"http://127.0.0.1:{free_port()}"
    started = time.monotonic()
    result = invoke([command, "suite.yaml" if command == "run-suite" else "tiny", "--tracking-uri", uri])
    assert time.monotonic() - started < 10
    assert_one_line(result, f"no MLflow tracking server answers at {uri}", exit_code=1)
    assert sorted(p.name for p in here.iterdir()) == ["suite.yaml"]


@pytest.mark.parametrize("where", ["afile", "afile/sub"])
def test_a_report_dir_that_cannot_be_a_folder_is_refused_before_any_job(where, here):
    (here / "suite.yaml").write_text(GOOD)
    (here / "afile").write_text("")
    assert_one_line(invoke(["run-suite", "suite.yaml", "--report-dir", where]), f"--report-dir '{where}'")
    assert sorted(p.name for p in here.iterdir()) == ["afile", "suite.yaml"]  # no store: no job ran


@pytest.fixture
def store(here):
    """A real store with a finished suite run 'tiny' whose evaluation job holds no episodes (deleted artifacts) and
    a training run whose checkpoint is garbage."""
    tracker = Tracker(f"sqlite:///{here / 'mlflow.db'}")
    parent = tracker.start_run("suite:tiny", {TAG_SUITE: "tiny", TAG_KIND: "suite"})
    evaluation = tracker.start_run("eval", {TAG_KIND: "evaluate", TAG_JOB_ID: "e"}, parent_run_id=parent)
    tracker.end_run(evaluation)
    tracker.end_run(parent)
    train = tracker.start_run("train", {TAG_KIND: "train", TAG_JOB_ID: "t"}, parent_run_id=parent)
    (here / "checkpoint.pt").write_bytes(b"\x80\x04garbage, no checkpoint")
    tracker.log_artifact(train, here / "checkpoint.pt", "checkpoint")
    tracker.log_dict(train, {"scenario": {"name": "town-grid", "params": {}}}, "config.json")
    tracker.end_run(train)
    tracker.train_run = train
    return tracker


def test_deleted_artifacts_are_one_line(store, here):
    result = invoke(["report", "tiny", "--tracking-uri", store.uri])
    assert_one_line(
        result, "artifact '", exit_code=1
    )  # the replays' config.json or the records, whichever is read first
    assert "is missing from the store" in result.output
    assert not (here / "report").exists()


def test_a_garbage_checkpoint_in_the_store_is_one_line(store, here):
    result = invoke(["export-policy", store.train_run, "--tracking-uri", store.uri])
    assert_one_line(result, "cannot read agent checkpoint", exit_code=1)
    assert not (here / "policy.onnx").exists()


def test_a_truncated_store_is_one_line_and_left_as_it_was(store, here):
    database = here / "mlflow.db"
    database.write_bytes(database.read_bytes()[: database.stat().st_size // 2])
    damaged = database.read_bytes()
    (here / "suite.yaml").write_text(GOOD)
    for args in (["run-suite", "suite.yaml"], ["report", "tiny"]):
        assert_one_line(invoke([*args, "--tracking-uri", store.uri]), "is damaged (sqlite: ", exit_code=1)
    assert database.read_bytes() == damaged
    assert not (here / "report").exists()


def test_adapt_or_export_of_a_run_that_is_no_training_run_is_a_users_mistake(store, here):
    client = store.client
    evaluation = next(r for r in client.search_runs([store.experiment_id]) if r.info.run_name == "eval").info.run_id
    for args in (["adapt", evaluation, "--scenario", "bridge"], ["export-policy", evaluation]):
        result = invoke([*args, "--tracking-uri", store.uri])
        assert_one_line(result, f"run '{evaluation}' (eval) is a evaluate run, not a training run", exit_code=2)


@pytest.mark.parametrize("command", ["run-suite", "report"])
def test_a_report_folder_inside_the_artifact_store_is_refused(command, store, here):
    (here / "suite.yaml").write_text(GOOD)
    inside = str(here / "mlartifacts" / "somewhere" / "report")
    args = (
        ["run-suite", "suite.yaml", "--report-dir", inside]
        if command == "run-suite"
        else ["report", "tiny", "--out", inside]
    )
    assert_one_line(invoke([*args, "--tracking-uri", store.uri]), "is inside the tracking store's artifact folder")
    assert not (here / "mlartifacts" / "somewhere").exists()


def test_the_closing_hint_for_a_tracking_server_is_its_url():
    from urbanexp.cli import _ui_hint

    assert _ui_hint("http://127.0.0.1:5000") == "open http://127.0.0.1:5000"
    assert _ui_hint("sqlite:///x/mlflow.db") == "urbanexp ui --tracking-uri sqlite:///x/mlflow.db"
