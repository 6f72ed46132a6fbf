"""The nuScenes statistics importer on a tiny nuScenes-format dataroot that the test writes."""

import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from urbanexp.cli import app
from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.envs.sim.obstacles import PARKED_CAR_SHARE
from urbanexp.envs.tools.nuscenes_stats import load_statistics, scenario_statistics

VERSION = "v1.0-fixture"


# Per scene: (instance, category, attribute, x [m] at the 3 keyframes 0.5 s apart).
TRACKS = [
    ("a", "c-car", "a-moving", (0.0, 2.0, 4.0)),  # 4 m/s
    ("b", "c-car", "a-moving", (0.0, 5.0, 10.0)),  # 10 m/s
    ("parked", "c-car", "a-parked", (0.0, 0.0, 0.0)),
    ("stopped", "c-car", "a-stopped", (0.0, 0.0, 0.0)),  # at a light: traffic, but no speed sample
    ("p", "c-ped", "a-ped", (0.0, 0.5, 1.0)),  # 1 m/s
]
BRAKER = ("braker", "c-car", "a-moving", (0.0, 5.0, 7.0))  # scene 0 only: 10 then 4 m/s, -12 m/s²


def write_fixture(root):
    """Two scenes (one at night in the rain), 3 keyframes each 0.5 s apart, with TRACKS in each and the BRAKER in
    the first: moving cars at 4 and 10 m/s, a parked and a stopped car, a pedestrian at 1 m/s."""
    folder = root / VERSION
    folder.mkdir(parents=True)
    categories = [
        {"token": "c-car", "name": "vehicle.car"},
        {"token": "c-ped", "name": "human.pedestrian.adult"},
        {"token": "c-bike", "name": "vehicle.bicycle"},
    ]
    attributes = [{"token": f"a-{n}", "name": f"vehicle.{n}"} for n in ("moving", "parked", "stopped")] + [
        {"token": "a-ped", "name": "pedestrian.moving"}
    ]
    scenes, samples, annotations, instances = [], [], [], []
    for k, description in enumerate(["Day, busy intersection", "Night, rain, parked cars"]):
        scenes.append({"token": f"s{k}", "name": f"scene-{k}", "description": description, "log_token": "l"})
        tokens = [f"s{k}-t{i}" for i in range(3)]
        for i, tok in enumerate(tokens):
            samples.append(
                {
                    "token": tok,
                    "timestamp": 1_000_000 * k * 100 + 500_000 * i,
                    "scene_token": f"s{k}",
                    "prev": tokens[i - 1] if i else "",
                    "next": tokens[i + 1] if i < 2 else "",
                }
            )
        for name, cat, attribute, xs in TRACKS + ([BRAKER] if k == 0 else []):
            inst = f"s{k}-{name}"
            instances.append({"token": inst, "category_token": cat})
            ann = [f"{inst}-{i}" for i in range(3)]
            for i, tok in enumerate(ann):
                annotations.append(
                    {
                        "token": tok,
                        "sample_token": tokens[i],
                        "instance_token": inst,
                        "attribute_tokens": [attribute],
                        "translation": [xs[i], 3.0, 0.0],
                        "size": [4, 2, 1.5],
                        "prev": ann[i - 1] if i else "",
                        "next": ann[i + 1] if i < 2 else "",
                    }
                )
    for table, rows in (
        ("scene", scenes),
        ("sample", samples),
        ("sample_annotation", annotations),
        ("instance", instances),
        ("category", categories),
        ("attribute", attributes),
    ):
        (folder / f"{table}.json").write_text(json.dumps(rows))
    return root


def test_importer_reads_the_fixture(tmp_path):
    stats = scenario_statistics(write_fixture(tmp_path), VERSION)
    assert stats["source"]["scenes"] == 2 and stats["source"]["samples"] == 6
    assert stats["agent_counts"]["vehicle"]["mean"] == 3.5  # moving and stopped: 4 in scene 0, 3 in scene 1
    assert stats["agent_counts"]["parked"]["mean"] == 1.0
    assert stats["agent_counts"]["pedestrian"]["mean"] == 1.0
    assert stats["agent_counts"]["cyclist"]["mean"] == 0.0
    assert stats["speeds"]["pedestrian"]["quantiles"]["p50"] == pytest.approx(1.0)
    assert stats["night_share"] == 0.5 and stats["rain_share"] == 0.5
    assert stats["simulated"]["pedestrian"] is False and stats["simulated"]["cyclist"] is False


def test_parked_and_stopped_cars_are_excluded_from_traffic_speeds(tmp_path):
    speeds = scenario_statistics(write_fixture(tmp_path), VERSION)["speeds"]["vehicle"]
    # moving cars only: a at 4 and b at 10 m/s in both scenes, the braker at 10 then 4: ten samples, mean 7
    assert speeds["mean"] == pytest.approx(7.0)
    quantiles = speeds["desired_speed_quantiles"]
    assert len(quantiles) == 21 and quantiles[0] == pytest.approx(4.0) and quantiles[-1] == pytest.approx(10.0)
    assert sum(speeds["counts"]) == 10 and speeds["counts"][0] == 0  # no parked or stopped car's 0 m/s


def test_hard_braking_is_counted_per_vehicle_second(tmp_path):
    braking = scenario_statistics(write_fixture(tmp_path), VERSION)["hard_braking"]
    assert braking["events"] == 1  # the braker's 10 -> 4 m/s in 0.5 s; a and b keep their speeds
    assert braking["vehicle_seconds"] == pytest.approx(5.0)  # 5 moving tracks x 2 steps x 0.5 s
    assert braking["rate_per_vehicle_s"] == pytest.approx(0.2)


def test_recorded_speeds_set_each_vehicles_desired_speed_capped_by_its_lane():
    from urbanexp.envs.sim.traffic import TrafficManager
    from urbanexp.envs.sim.vehicles import HazardVehicle, TrafficVehicle

    def background(v) -> bool:  # traffic on either core (the fast one's is FastTrafficVehicle), not a hazard
        return isinstance(v, TrafficVehicle) and not isinstance(v, HazardVehicle)

    env = make_env(ScenarioSpec("town-grid", {"traffic_density": 3.0, "traffic_speed_quantiles": [4.0, 10.0]}))
    env.reset(seed=0)
    others = [v for v in env.unwrapped.road.vehicles if v is not env.unwrapped.vehicle]
    targets = [v.target_speed for v in others if background(v)]
    assert targets and all(4.0 <= t <= 10.0 for t in targets) and len(set(targets)) > 1
    fast = TrafficManager(env.unwrapped.town, 1.0, np.random.default_rng(0), speed_quantiles=(30.0, 40.0))
    assert fast.desired_speed() >= 30.0  # drawn from the recording; the lane's limit caps it when spawned
    env = make_env(ScenarioSpec("town-grid", {"traffic_density": 3.0, "traffic_speed_quantiles": [30.0, 40.0]}))
    env.reset(seed=0)
    for v in env.unwrapped.road.vehicles:
        if background(v):
            assert v.target_speed <= v.lane.speed_limit + 1e-9


def test_cli_writes_a_file_the_sampler_draws_from(tmp_path):
    out = tmp_path / "stats.json"
    result = CliRunner().invoke(
        app,
        [
            "scenarios",
            "import-nuscenes",
            str(write_fixture(tmp_path / "data")),
            "--version",
            VERSION,
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    assert load_statistics(out)["agent_counts"]["vehicle"]["mean"] == 3.5
    env = make_env(ScenarioSpec("randomized-towns", {"randomize": {"statistics": str(out), "curriculum": False}}))
    kinds, densities, scenarios = [], [], []
    for seed in range(40):
        env.reset(seed=seed)
        scenario = env.unwrapped.scenario
        kinds.append(scenario.weather.kind)
        densities.append(scenario.traffic_density)
        scenarios.append(scenario)
    assert set(densities) == {3.0}  # 3 or 4 vehicles per keyframe over one km of lane, capped at randomize's 3
    assert 0.25 < np.mean([k in ("night", "rain") for k in kinds]) <= 1.0
    assert all(s.obstacle_density == pytest.approx(1.0 / PARKED_CAR_SHARE) for s in scenarios)  # 1 parked car/km
    assert {s.traffic_speed_quantiles[0] for s in scenarios} == {4.0}
    # a hard-braking lead in an episode of 40-80 s at 0.2 events per vehicle-second: nearly always
    assert np.mean([s.hazard == "lead_brake" for s in scenarios]) > 0.9


def test_a_folder_that_is_not_a_dataroot_is_one_clear_error(tmp_path):
    result = CliRunner().invoke(app, ["scenarios", "import-nuscenes", str(tmp_path), "--out", str(tmp_path / "x.json")])
    assert result.exit_code == 2 and "missing scene.json" in result.output
    assert len(result.output.strip().splitlines()) == 1 and "Traceback" not in result.output
    assert not (tmp_path / "x.json").exists()
    options = re.findall(r"--[a-z][a-z-]*", CliRunner().invoke(app, ["scenarios", "import-nuscenes", "--help"]).output)
    named = re.findall(r"--[a-z][a-z-]*", result.output)
    assert named and set(named) <= set(options)  # the fix it suggests uses options the command has
