import numpy as np
import pytest

from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.envs.sensors.telemetry import telemetry_vector
from urbanexp.platform import observations as schema


def test_westbound_heading_reads_as_one_direction():
    env = make_env(ScenarioSpec("straight-road", {"initial_heading_noise": 0.0})).unwrapped
    env.reset(seed=0)
    layout = schema.telemetry_layout(3)
    heading = layout.indices(("heading_cos", "heading_sin"))
    readings = []
    for angle in (np.pi - 1e-3, -np.pi + 1e-3):  # either side of the ±π wrap
        env.vehicle.heading = angle
        env._scene = None
        readings.append(telemetry_vector(env.scene(), 3, 8.0, layout)[heading])
    assert np.allclose(readings[0], readings[1], atol=3e-3)
    assert readings[0] == pytest.approx([-1.0, 1e-3], abs=1e-5)
