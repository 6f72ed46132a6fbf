"""Hand-made episode records for the report's data functions."""

import pandas as pd
import pytest

DEFAULTS = {
    "stage": "evaluate",
    "variant": "",
    "condition": "",
    "agent": "ppo-gnn",
    "seed": 0,
    "episode_index": 0,
    "run_id": "r-ppo",
    "job": "eval-ppo-gnn",
    "scenario": "town-grid",
    "town": "grid-2x2",
    "weather": "sunny",
    "severity": 0,
    "noise_level": 0,
    "traffic_density": 1.0,
    "obstacle_density": 0.0,
    "train_seed": -1,
    "success": 1.0,
    "completion_time": 100.0,
    "path_length": 500.0,
    "route_length": 500.0,
    "energy": 100.0,
    "collisions": 0.0,
    "near_misses": 0.0,
    "mean_abs_jerk": 0.0,
    "route_completion": 1.0,
    "episode_return": 1.0,
    "complexity_index": 0.5,
    "termination": "success",
}


def make_records(rows: list[dict]) -> pd.DataFrame:
    """Records with the defaults above where a row does not say otherwise."""
    return pd.DataFrame([{**DEFAULTS, **row} for row in rows])


@pytest.fixture
def records():
    return make_records
