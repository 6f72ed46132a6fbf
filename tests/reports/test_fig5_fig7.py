"""Fig. 5, 6 and 7 data functions on hand-made records (and training curves) give the expected aggregates."""

import numpy as np
import pandas as pd
import pytest

from urbanexp.reports.fig5 import reward_share_data, stability_data, transfer_data
from urbanexp.reports.fig6 import curve_data, planning_kpi_data, safety_data
from urbanexp.reports.fig7 import condition_data, density_data, severity_noise_data


def test_transfer_success_is_a_rate_per_unseen_town(records):
    frame = records(
        [
            {"stage": "transfer", "town": "roundabout", "success": 1.0},
            {"stage": "transfer", "town": "roundabout"},
            {"stage": "transfer", "town": "bridge", "success": 0.0},
            {"stage": "transfer", "town": "bridge"},
            {"stage": "evaluate", "town": "grid-2x2", "success": 0.0},  # not a transfer record
        ]
    )
    row = transfer_data(frame).iloc[0]
    assert (row["median"], row["mean"], row["n"]) == (0.75, 0.75, 2)


def test_reward_shares_sum_to_one_per_agent(records):
    frame = records(
        [
            {"stage": "transfer", "town": "roundabout", "episode_return": 10.0},
            {"stage": "transfer", "town": "bridge", "episode_return": 0.0},
            {"stage": "transfer", "town": "bridge", "episode_return": 5.0},
        ]
    )
    data = reward_share_data(frame).set_index("town")
    assert data["share"].sum() == pytest.approx(1.0)
    assert data.loc["roundabout", "normalized_reward"] == 1.0 and data.loc["bridge", "normalized_reward"] == 0.25
    assert data.loc["roundabout", "share"] == pytest.approx(0.8)


def test_stability_is_perturbed_over_clean_route_completion(records):
    frame = records(
        [{"stage": "evaluate", "route_completion": 1.0}] * 4
        + [{"stage": "grid", "noise_level": 3, "route_completion": 0.5}] * 4
        + [{"stage": "grid", "severity": 5, "route_completion": 0.25}] * 4
        + [{"stage": "transfer", "town": "bridge", "route_completion": 0.9}] * 2
    )
    data = stability_data(frame).set_index("perturbation")
    assert data.loc["sensor noise", "mean"] == pytest.approx(0.5)
    assert data.loc["weather", "mean"] == pytest.approx(0.25)
    assert data.loc["unseen towns", "mean"] == pytest.approx(0.9) and data.loc["unseen towns", "n"] == 2
    assert "density" not in data.index  # no density cell above the base densities


def test_curves_average_over_seeds_per_variant():
    histories = pd.DataFrame(
        [
            {
                "run_id": f"{v}{s}",
                "job": "t",
                "agent": "ppo-gnn",
                "variant": v,
                "train_seed": s,
                "step": step,
                "metric": "charts/route_completion",
                "value": base + s * 0.1,
            }
            for v, base in (("full", 0.5), ("no-gnn", 0.3))
            for s in range(3)
            for step in (100, 200)
        ]
        + [
            {
                "run_id": "bc",
                "job": "t",
                "agent": "bc",
                "variant": "full",
                "train_seed": 0,
                "step": 100,
                "metric": "charts/route_completion",
                "value": 9.0,
            }
        ]
        + [
            {
                "run_id": "main",
                "job": "train-ppo-gnn",
                "agent": "ppo-gnn",
                "variant": "",
                "train_seed": 0,
                "step": 100,
                "metric": "charts/route_completion",
                "value": 0.99,
            }
        ]
    )  # another agent's curve and a training job outside the ablation are left out
    data = curve_data(histories).set_index(["variant", "step"])
    assert data.loc[("full", 100), "mean"] == pytest.approx(0.6) and data.loc[("full", 100), "seeds"] == 3
    assert data.loc[("no-gnn", 200), "mean"] == pytest.approx(0.4)
    assert data.loc[("full", 100), "low"] <= 0.6 <= data.loc[("full", 100), "high"]
    assert set(data.index.get_level_values("variant")) == {"full", "no-gnn"}
    alone = curve_data(histories[histories["run_id"] == "main"])  # no ablation: one curve per training job
    assert list(alone["variant"]) == ["train-ppo-gnn"] and alone["mean"].iloc[0] == pytest.approx(0.99)


def test_ablation_safety_and_planning_kpis(records):
    frame = records(
        [{"stage": "ablation", "variant": "full", "collisions": 0.0}] * 3
        + [{"stage": "ablation", "variant": "no-gnn", "collisions": c} for c in (0.0, 1.0, 2.0, 0.0)]
        + [{"stage": "ablation", "variant": "full", "noise_level": 2, "route_completion": 0.5}]
    )
    safety = safety_data(frame).set_index("variant")
    assert list(safety.index) == ["full", "no-gnn"]
    assert safety.loc["no-gnn", "mean"] == pytest.approx(0.5)  # no KPIs: the collision-free share
    kpis = planning_kpi_data(frame).set_index(["variant", "kpi"])
    assert kpis.loc[("full", "robustness"), "mean"] == pytest.approx(0.5)
    assert kpis.loc[("full", "smoothness"), "mean"] == pytest.approx(1.0)
    assert np.isnan(kpis.loc[("full", "generalization"), "mean"])  # no transfer records of the variant


def test_grid_rows_go_to_their_figure(records):
    frame = records(
        [
            {"stage": "grid", "severity": s, "noise_level": n, "success": float(s < 4)}
            for s in range(8)
            for n in range(8)
        ]
        + [
            {"stage": "grid", "obstacle_density": o, "traffic_density": t, "collisions": float(o + t > 10)}
            for o in range(10)
            for t in range(10)
            if (o, t) != (0, 1)
        ]
        + [{"stage": "grid", "condition": c, "success": v} for c, v in (("sunny", 1.0), ("night", 0.0))] * 2
    )
    severity = severity_noise_data(frame)
    assert len(severity) == 64 and severity["n"].min() == 1
    assert severity[severity["severity"] == 2]["mean"].eq(1.0).all()
    density = density_data(frame).set_index(["obstacle_density", "traffic_density"])
    assert len(density) == 100
    assert density.loc[(9.0, 9.0), "mean"] == 1.0 and density.loc[(2.0, 3.0), "mean"] == 0.0
    assert density.loc[(0.0, 1.0), "n"] == 1  # the shared clear, noise-free cell counts once here
    conditions = condition_data(frame).set_index("condition")
    assert conditions.loc["sunny", "mean"] == 1.0 and conditions.loc["night", "mean"] == 0.0
    assert conditions.loc["sunny", "std"] == 0.0


def test_grids_are_told_apart_by_their_group_and_the_condition_their_job_set(records):
    # As the suite stages write them: one job per cell, `condition` the weather kind unless a condition grid
    # set it, and the load-time `group` and `condition_cell` columns from the run's params.
    base = {"stage": "grid", "condition_cell": ""}
    frame = records(
        [
            {
                **base,
                "group": "weather-noise",
                "weather": w,
                "condition": w,
                "severity": s,
                "noise_level": n,
                "success": float(s == 0),
            }
            for w in ("rain", "fog")
            for s in (0, 7)
            for n in (0, 7)
        ]
        + [
            {**base, "group": "density", "obstacle_density": o, "traffic_density": t, "collisions": float(o > 5)}
            for o in (0.0, 10.0)
            for t in (0.0, 10.0)
        ]
        + [
            {**base, "group": "conditions", "condition": c, "condition_cell": c, "success": float(c == "sunny")}
            for c in ("sunny", "night")
        ]
        + [{**base, "group": "hazards", "hazard": h} for h in ("lead_brake", "cut_in")]
    )
    severity = severity_noise_data(frame).set_index(["noise_level", "severity"])
    assert len(severity) == 4 and severity["n"].eq(2).all()  # rain and fog pooled
    assert severity.loc[(7, 0), "mean"] == 1.0 and severity.loc[(0, 7), "mean"] == 0.0
    density = density_data(frame).set_index(["obstacle_density", "traffic_density"])
    assert len(density) == 4 and density.loc[(10.0, 0.0), "mean"] == 1.0  # hazard cells are in neither grid
    conditions = condition_data(frame).set_index("condition")
    assert list(conditions.index) == ["night", "sunny"] and conditions.loc["sunny", "mean"] == 1.0
