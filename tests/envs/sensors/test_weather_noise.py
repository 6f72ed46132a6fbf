"""Weather and sensor-noise effects are measurable, seeded, and act where they should."""

import numpy as np
import pytest

from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.envs.sensors.noise import CAMERA_SIGMA, LIDAR_SIGMA
from urbanexp.platform import observations as schema
from urbanexp.platform.errors import ConfigError


def first_obs(params, seed=2):
    env = make_env(ScenarioSpec("town-grid", params))
    obs, _ = env.reset(seed=seed)
    return env, obs


def weather(kind, severity):
    return {"weather": {"kind": kind, "severity": severity}}


def test_fog_shortens_the_lidar_and_fades_the_camera():
    _, sunny = first_obs({})
    _, fog = first_obs(weather("fog", 7))
    ranges = lambda o: np.linalg.norm(o["lidar"][:, :2], axis=1)  # noqa: E731
    assert ranges(fog).mean() < ranges(sunny).mean()
    assert ranges(fog).max() <= 50.0 * 0.3 + 1e-4
    assert fog["camera"].std() < sunny["camera"].std()  # contrast fades towards fog grey


def test_night_darkens_the_camera_outside_the_headlights():
    _, day = first_obs({})
    _, night = first_obs(weather("night", 7))
    assert night["camera"].mean() < 0.6 * day["camera"].mean()
    assert np.array_equal(night["lidar"], day["lidar"])  # night does not touch the LiDAR


def braking_distance(params):
    env = make_env(ScenarioSpec("straight-road", {"initial_heading_noise": 0.0, "initial_speed": 12.0, **params}))
    env.reset(seed=0)
    start = env.unwrapped.vehicle.position.copy()
    while env.unwrapped.vehicle.speed > 0.01:
        env.step(np.array([-1.0, 0.0], dtype=np.float32))
    return float(np.linalg.norm(env.unwrapped.vehicle.position - start))


def test_heavy_rain_lengthens_braking_and_drops_lidar_rays():
    dry, wet = braking_distance({}), braking_distance(weather("rain", 7))
    assert wet > 1.5 * dry
    _, rain = first_obs(weather("rain", 7))
    _, sunny = first_obs({})
    assert (rain["lidar"][:, 2] == 0).sum() > (sunny["lidar"][:, 2] == 0).sum()


def test_gaussian_noise_has_the_configured_sigma_and_is_seeded():
    level = {"noise": {"level": {"lidar": 4, "camera": 3, "telemetry": 2}}}
    env_clean, clean = first_obs({})
    _, noisy = first_obs(level)
    _, again = first_obs(level)
    dr = np.linalg.norm(noisy["lidar"][:, :2], axis=1) - np.linalg.norm(clean["lidar"][:, :2], axis=1)
    inside = np.linalg.norm(clean["lidar"][:, :2], axis=1) < 45  # away from the range clip
    assert np.std(dr[inside]) == pytest.approx(4 * LIDAR_SIGMA, rel=0.35)
    dc = noisy["camera"].astype(float) - clean["camera"].astype(float)
    assert np.std(dc) == pytest.approx(3 * CAMERA_SIGMA, rel=0.15)
    assert not np.array_equal(noisy["telemetry"], clean["telemetry"])
    assert np.array_equal(noisy["camera"], again["camera"])  # same seed, same noise
    assert np.array_equal(noisy["graph"]["nodes"], clean["graph"]["nodes"])  # the graph stays clean


def test_dropout_and_failure_blank_a_modality():
    env = make_env(
        ScenarioSpec(
            "town-grid",
            {"noise": {"dropout": {"camera": 1.0}, "failure_rate": {"lidar": 100.0}, "failure_duration": 1.0}},
        )
    )
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.zeros(2, dtype=np.float32))
    assert not obs["camera"].any() and not obs["lidar"].any()
    assert obs["telemetry"].any()
    flags = dict(zip(schema.VALIDITY_FLAGS, obs["valid"], strict=True))
    assert flags == {"lidar": 0.0, "camera": 0.0, "telemetry": 1.0}  # blank says so, not "hits at 0 m"
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize(
    "params, match",
    [
        (weather("hail", 2), "allowed values"),
        (weather("rain", 8), "severity must be 0-7"),
        ({"noise": {"level": {"lidar": 9}}}, "level.lidar must be an integer 0-7"),
        ({"noise": {"dropout": {"camera": 1.5}}}, "dropout.camera"),
    ],
)
def test_bad_weather_and_noise_params(params, match):
    with pytest.raises(ConfigError, match=match):
        ScenarioSpec("town-grid", params).resolve()
