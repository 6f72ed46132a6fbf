"""Fig. 3 and 4 data functions on hand-made records give the expected aggregates."""

import numpy as np
import pandas as pd
import pytest

from urbanexp.reports.fig3 import COMPLEX_EPISODES, completion_time_data, energy_data, path_length_data
from urbanexp.reports.fig4 import collisions_data, kpi_data, near_miss_data


def test_completion_time_averages_successful_episodes_only(records):
    frame = records(
        [
            {"agent": "ppo-gnn", "completion_time": 90.0},
            {"agent": "ppo-gnn", "completion_time": 110.0},
            {"agent": "ppo-gnn", "completion_time": 500.0, "success": 0.0},
            {"agent": "astar", "completion_time": 120.0, "success": 0.0},
        ]
    )
    data = completion_time_data(frame).set_index("agent")
    assert list(data.index) == ["ppo-gnn", "astar"]  # the fixed agent order
    assert data.loc["ppo-gnn", "mean"] == pytest.approx(100.0)
    assert 90.0 <= data.loc["ppo-gnn", "low"] <= 100.0 <= data.loc["ppo-gnn", "high"] <= 110.0
    assert (data.loc["ppo-gnn", "successes"], data.loc["ppo-gnn", "episodes"]) == (2, 3)
    assert np.isnan(data.loc["astar", "mean"]) and data.loc["astar", "successes"] == 0


def test_path_length_is_normalized_by_the_route_covered(records):
    frame = records(
        [
            {"path_length": 550.0, "route_length": 500.0},
            {"path_length": 600.0, "route_length": 500.0},
            {"path_length": 50.0, "success": 0.0, "route_completion": 0.1},  # 50 m driven for 50 m of route: 1.0
            {"path_length": 5.0, "success": 0.0, "route_completion": 0.01},  # too little covered to count
        ]
    )
    row = path_length_data(frame).iloc[0]
    assert row["median"] == pytest.approx(1.1) and row["n"] == 3
    assert row["path_length_mean_m"] == pytest.approx(575.0) and row["path_length_std_m"] == pytest.approx(25.0)


def test_energy_takes_the_most_complex_episodes_every_agent_drove(records):
    rows = []
    for seed in range(20):
        for agent, energy in (("ppo-gnn", 100.0), ("astar", 120.0)):
            rows.append({"agent": agent, "seed": seed, "complexity_index": float(seed), "energy": energy + seed})
    rows.append({"agent": "ppo-gnn", "seed": 99, "complexity_index": 1000.0})  # astar never drove seed 99
    data = energy_data(records(rows))
    assert sorted(data["seed"].unique()) == list(range(20 - COMPLEX_EPISODES, 20))
    assert data[data["rank"] == 0]["seed"].unique().tolist() == [19]
    ppo = data[data["agent"] == "ppo-gnn"]
    assert ppo["agent_mean"].iloc[0] == pytest.approx(100.0 + np.mean(range(5, 20)))


def test_collisions_box_statistics(records):
    frame = records([{"collisions": c} for c in (0.0, 1.0, 2.0, 3.0, 4.0)])
    row = collisions_data(frame).iloc[0]
    assert (row["median"], row["q1"], row["q3"], row["mean"], row["n"]) == (2.0, 1.0, 3.0, 2.0, 5)


def test_near_miss_trend_recovers_a_linear_relation(records):
    frame = records(
        [{"seed": i, "complexity_index": x, "near_misses": 1.0 + 2.0 * x} for i, x in enumerate(range(5))]
        + [{"agent": "astar", "complexity_index": 1.0, "near_misses": 3.0}]
    )
    data = near_miss_data(frame)
    ppo = data[data["agent"] == "ppo-gnn"].iloc[0]
    assert ppo["slope"] == pytest.approx(2.0) and ppo["intercept"] == pytest.approx(1.0)
    assert np.isnan(data[data["agent"] == "astar"]["slope"].iloc[0])  # one x value: no trend


def test_kpis_average_where_they_apply(records):
    frame = records(
        [
            {
                "kpi_policy_compliance": 1.0,
                "kpi_mitigation": np.nan,
                "kpi_emergency_handling": 0.5,
                "kpi_early_response": 1.0,
            },
            {
                "kpi_policy_compliance": 0.5,
                "kpi_mitigation": 0.8,
                "kpi_emergency_handling": 0.5,
                "kpi_early_response": 0.0,
            },
        ]
    )
    data = kpi_data(frame).set_index("kpi")
    assert data.loc["kpi_policy_compliance", "mean"] == pytest.approx(0.75)
    assert data.loc["kpi_mitigation", "mean"] == pytest.approx(0.8) and data.loc["kpi_mitigation", "n"] == 1
    assert isinstance(data, pd.DataFrame) and set(data["kpi_name"]) >= {"mitigation", "early response"}


def test_kpis_read_the_main_comparison_and_the_hazard_grids_only(records):
    from urbanexp.reports.fig4 import kpi_rows

    frame = records(
        [{"kpi_emergency_handling": 1.0, "kpi_policy_compliance": 1.0}]
        + [{"stage": "grid", "group": "hazards", "hazard": h, "kpi_emergency_handling": 0.0} for h in ("a", "b")]
        + [{"stage": "grid", "group": "noise", "noise_level": n, "kpi_emergency_handling": 0.5} for n in (0, 7)]
    )
    rows = kpi_rows(frame)
    assert len(rows) == 3  # the noise grid's episodes are perturbed: not the KPIs' occasions
    data = kpi_data(rows).set_index("kpi")
    assert data.loc["kpi_emergency_handling", "mean"] == pytest.approx(1.0 / 3.0)
