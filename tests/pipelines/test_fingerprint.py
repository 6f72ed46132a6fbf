"""The fingerprint of what a run saw: stable across runs of one seed, moved by a sensor change above its rounding,
and a report made from runs under different fingerprints says so in one line."""

import pytest
from mlflow.tracking import MlflowClient

from urbanexp.envs import make_env
from urbanexp.envs.sensors import lidar
from urbanexp.pipelines import fingerprint
from urbanexp.pipelines.run_suite import run_suite
from urbanexp.platform import fingerprint as fp
from urbanexp.platform.tracking import EXPERIMENT, TAG_JOB, child_runs
from urbanexp.suites.suite import load_suite

SUITE = """
name: fingerprinted
workers: 1
envs_per_worker: 1
scenario: {name: town-grid, params: {duration: 4.0}}
jobs:
  - {name: train, kind: train, agent: {name: ppo-gnn}, total_steps: 32, rollout_steps: 16}
  - {name: eval, kind: evaluate, policy_from: train, agents: [{name: astar}], episodes: 2}
"""


def _first_observation(seed: int = 3) -> dict:
    env = make_env("town-grid")
    obs, _ = env.reset(seed=seed)
    return obs


def _shift_lidar(monkeypatch, metres: float) -> None:
    original = lidar.lidar_scan

    def shifted(scene, config):
        scan = original(scene, config).copy()
        scan[:, 0] += metres  # the x column of every ray
        return scan

    monkeypatch.setattr(lidar, "lidar_scan", shifted)


def test_a_seeds_observation_digest_is_the_same_in_two_envs():
    first, second = fp.observation_digest(_first_observation()), fp.observation_digest(_first_observation())
    assert first == second
    assert first.split()[0].startswith("camera:") and len(first.split()) == 5  # camera graph lidar telemetry valid


def test_a_sensor_change_above_its_rounding_moves_only_its_modality(monkeypatch):
    before = dict(part.split(":") for part in fp.observation_digest(_first_observation()).split())
    _shift_lidar(monkeypatch, 1e-7)  # float noise, far below the 1e-4 of the network's input (4 mm at 1/40 m)
    assert dict(part.split(":") for part in fp.observation_digest(_first_observation()).split()) == before
    _shift_lidar(monkeypatch, 0.05)
    after = dict(part.split(":") for part in fp.observation_digest(_first_observation()).split())
    assert after["lidar"] != before["lidar"]
    assert {k: v for k, v in after.items() if k != "lidar"} == {k: v for k, v in before.items() if k != "lidar"}


def test_the_installation_fingerprint_is_stable_and_moves_with_a_sensor(monkeypatch):
    fingerprint.installation_fingerprint.cache_clear()
    first = fingerprint.installation_fingerprint()
    fingerprint.installation_fingerprint.cache_clear()
    assert fingerprint.installation_fingerprint() == first
    assert "torch " in first[fp.TAG_PACKAGES] and "(torch cpu " in first[fp.TAG_COMPUTE]
    _shift_lidar(monkeypatch, 0.05)
    fingerprint.installation_fingerprint.cache_clear()
    moved = fingerprint.installation_fingerprint()
    fingerprint.installation_fingerprint.cache_clear()
    assert moved[fp.TAG_SENSORS] != first[fp.TAG_SENSORS]
    assert moved[fp.TAG_COMPUTE] != first[fp.TAG_COMPUTE]  # the encoder read the moved LiDAR
    assert moved[fp.TAG_FINGERPRINT] != first[fp.TAG_FINGERPRINT]


def _job_tags(uri: str, run_id: str) -> dict[str, dict]:
    client = MlflowClient(uri)
    experiment = client.get_experiment_by_name(EXPERIMENT).experiment_id
    return {r.data.tags[TAG_JOB]: r.data.tags for r in child_runs(client, experiment, run_id)}


@pytest.mark.slow
def test_two_runs_of_one_seed_carry_one_fingerprint_and_a_mixed_report_warns(tmp_path):
    from urbanexp.platform.suite_runs import resolve_suite_run
    from urbanexp.reports.build import build_report
    from urbanexp.reports.load import fingerprint_warning, load_fingerprints

    path = tmp_path / "suite.yaml"
    path.write_text(SUITE)
    runs = []
    for name in ("a", "b"):
        uri = f"sqlite:///{tmp_path / name}.db"
        runs.append((uri, run_suite(load_suite(str(path)), uri).run_id))
    (uri_a, run_a), (uri_b, run_b) = runs
    tags_a, tags_b = _job_tags(uri_a, run_a), _job_tags(uri_b, run_b)
    assert len(tags_a) == 3 and set(tags_a) == set(tags_b)  # train, and eval of its policy and of astar
    for job in tags_a:
        for key in (fp.TAG_FINGERPRINT, fp.TAG_OBSERVATIONS, fp.TAG_COMPUTE, fp.TAG_SENSORS, fp.TAG_PACKAGES):
            assert tags_a[job][key] and tags_a[job][key] == tags_b[job][key], (job, key)
    evaluations = {tags[fp.TAG_OBSERVATIONS] for job, tags in tags_a.items() if job != "train"}
    assert len(evaluations) == 1  # both agents' evaluations met the same first seeded episode
    assert tags_a["train"][fp.TAG_OBSERVATIONS] not in evaluations  # training draws its own episode seeds

    client = MlflowClient(uri_a)
    assert fingerprint_warning(load_fingerprints(client, resolve_suite_run(client, run_a))) is None
    train_run = next(
        r.info.run_id
        for r in child_runs(client, client.get_experiment_by_name(EXPERIMENT).experiment_id, run_a)
        if r.data.tags[TAG_JOB] == "train"
    )
    client.set_tag(train_run, fp.TAG_FINGERPRINT, "0123456789ab")  # as if trained on another machine
    warnings: list[str] = []
    build_report(run_a, uri_a, tmp_path / "mixed", log=False, warn=warnings.append)
    assert len(warnings) == 1 and "\n" not in warnings[0]
    assert "2 installation fingerprints" in warnings[0] and "0123456789ab" in warnings[0]
    page = (tmp_path / "mixed" / "index.html").read_text()
    assert "2 installation fingerprints" in page and tags_a["train"][fp.TAG_COMPUTE] in page
