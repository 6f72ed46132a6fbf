"""A randomized job's logged params are what its episodes ran with (read back from MLflow)."""

import json

import pandas as pd
import pytest
from mlflow.tracking import MlflowClient

from urbanexp.pipelines.run_suite import run_suite
from urbanexp.platform.records import ENV_CONTEXT_COLUMNS, EPISODES_ARTIFACT
from urbanexp.platform.tracking import EXPERIMENT, TAG_JOB, child_runs
from urbanexp.suites.suite import load_suite

# Both towns register their own duration (40 s and 100 s): the suite's 12 s must win over them.
SUITE = """
name: records
workers: 1
envs_per_worker: 2
scenario:
  name: town-grid
  params:
    duration: 12.0
    obstacle_density: 1.0
    hazard: lead_brake
    randomize: {enabled: true, curriculum: false, towns: [t-junction, town-grid-3x3]}
jobs:
  - {name: eval, kind: evaluate, agent: {name: random}, episodes: 6}
"""


@pytest.mark.slow
def test_a_randomized_jobs_params_are_what_its_episodes_used(tmp_path):
    path = tmp_path / "suite.yaml"
    path.write_text(SUITE)
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    result = run_suite(load_suite(str(path)), uri)

    client = MlflowClient(uri)
    experiment = client.get_experiment_by_name(EXPERIMENT).experiment_id
    (run,) = [r for r in child_runs(client, experiment, result.run_id) if r.data.tags[TAG_JOB] == "eval"]
    params = run.data.params
    episodes = pd.read_parquet(client.download_artifacts(run.info.run_id, EPISODES_ARTIFACT, str(tmp_path)))
    assert len(episodes) == 6

    logged = {c: params[f"scenario.params.{c}"] for c in ENV_CONTEXT_COLUMNS if f"scenario.params.{c}" in params}
    assert set(logged) == {"duration", "obstacle_density", "hazard"}  # what every episode shares
    for column, value in logged.items():
        assert [str(v) for v in episodes[column]] == [value] * len(episodes), column
    assert set(episodes["scenario"]) <= set(json.loads(params["scenario.params.randomize.towns"]))
    assert (episodes["completion_time"] <= 12.0 + 1e-9).all()
    # What each episode drew is in its record, not in the job's params.
    lo, hi = json.loads(params["scenario.params.randomize.traffic_density"])
    assert episodes["traffic_density"].between(lo, hi).all() and episodes["traffic_density"].nunique() > 1
    assert not any(k.startswith(("scenario.params.town.", "scenario.params.weather.")) for k in params)
