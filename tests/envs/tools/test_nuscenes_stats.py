"""The nuScenes statistics importer on a tiny nuScenes-format dataroot that the test writes."""

import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from urbanexp.cli import app
from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.envs.tools.nuscenes_stats import load_statistics, scenario_statistics

VERSION = "v1.0-fixture"


def write_fixture(root):
    """Two scenes (one at night in the rain), 3 keyframes each 0.5 s apart; each scene has two cars
    moving at 4 and 10 m/s along x and one pedestrian at 1 m/s."""
    folder = root / VERSION
    folder.mkdir(parents=True)
    categories = [
        {"token": "c-car", "name": "vehicle.car"},
        {"token": "c-ped", "name": "human.pedestrian.adult"},
        {"token": "c-bike", "name": "vehicle.bicycle"},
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
        for name, cat, speed in (("a", "c-car", 4.0), ("b", "c-car", 10.0), ("p", "c-ped", 1.0)):
            inst = f"s{k}-{name}"
            instances.append({"token": inst, "category_token": cat})
            ann = [f"{inst}-{i}" for i in range(3)]
            for i, tok in enumerate(ann):
                annotations.append(
                    {
                        "token": tok,
                        "sample_token": tokens[i],
                        "instance_token": inst,
                        "translation": [speed * 0.5 * i, 3.0, 0.0],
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
    ):
        (folder / f"{table}.json").write_text(json.dumps(rows))
    return root


def test_importer_reads_the_fixture(tmp_path):
    stats = scenario_statistics(write_fixture(tmp_path), VERSION)
    assert stats["source"]["scenes"] == 2 and stats["source"]["samples"] == 6
    assert stats["agent_counts"]["vehicle"]["mean"] == 2.0
    assert stats["agent_counts"]["pedestrian"]["mean"] == 1.0
    assert stats["agent_counts"]["cyclist"]["mean"] == 0.0
    assert stats["speeds"]["vehicle"]["mean"] == pytest.approx(7.0)
    assert stats["speeds"]["pedestrian"]["quantiles"]["p50"] == pytest.approx(1.0)
    assert stats["night_share"] == 0.5 and stats["rain_share"] == 0.5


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
    assert load_statistics(out)["agent_counts"]["vehicle"]["mean"] == 2.0
    env = make_env(ScenarioSpec("randomized-towns", {"randomize": {"statistics": str(out), "curriculum": False}}))
    kinds, densities = [], []
    for seed in range(40):
        env.reset(seed=seed)
        kinds.append(env.unwrapped.scenario.weather.kind)
        densities.append(env.unwrapped.scenario.traffic_density)
    assert set(densities) == {2.0}  # two vehicles per keyframe, over one km of lane
    assert 0.25 < np.mean([k in ("night", "rain") for k in kinds]) <= 1.0


def test_a_folder_that_is_not_a_dataroot_is_one_clear_error(tmp_path):
    result = CliRunner().invoke(app, ["scenarios", "import-nuscenes", str(tmp_path), "--out", str(tmp_path / "x.json")])
    assert result.exit_code == 2 and "missing scene.json" in result.output
    assert len(result.output.strip().splitlines()) == 1 and "Traceback" not in result.output
    assert not (tmp_path / "x.json").exists()
    options = re.findall(r"--[a-z][a-z-]*", CliRunner().invoke(app, ["scenarios", "import-nuscenes", "--help"]).output)
    named = re.findall(r"--[a-z][a-z-]*", result.output)
    assert named and set(named) <= set(options)  # the fix it suggests uses options the command has
