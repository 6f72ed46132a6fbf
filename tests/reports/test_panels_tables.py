"""Panels say what they measured on how much data, or which stage would fill them; the tables aggregate."""

import pandas as pd

from urbanexp.reports.figures import PANELS, build_panels
from urbanexp.reports.tables import (
    AFTER_VIOLATION,
    ablation_table,
    collision_table,
    main_table,
    reliable_table,
    robustness_table,
)

EMPTY_HISTORIES = pd.DataFrame(columns=["run_id", "job", "agent", "variant", "train_seed", "step", "metric", "value"])


def test_captions_count_episodes_seeds_and_runs_and_name_the_runs(records):
    frame = records([{"agent": a, "seed": s, "run_id": f"run-{a}"} for a in ("ppo-gnn", "astar") for s in range(3)])
    panels = {p.spec.key: p for p in build_panels(frame, EMPTY_HISTORIES)}
    caption = panels["3a"].caption
    assert "6 episodes (3 episode seeds) from 2 evaluation runs" in caption
    assert "run-astar" in caption and "run-ppo-gnn" in caption
    assert panels["3a"].run_ids == ["run-astar", "run-ppo-gnn"]


def test_a_suite_without_the_stages_builds_every_panel_or_names_its_stage(records):
    frame = records([{"agent": "astar", "seed": s} for s in range(3)]).drop(
        columns=["stage", "variant", "condition", "complexity_index"]
    )
    panels = {p.spec.key: p for p in build_panels(frame, EMPTY_HISTORIES)}
    assert len(panels) == len(PANELS) == 15
    assert not panels["3a"].missing and not panels["4a"].missing  # plain evaluation records are `evaluate`
    assert "records lack complexity_index" in panels["3c"].missing
    assert "no records of this stage" in panels["5a"].missing and "`transfer` stage" in panels["5a"].missing
    assert "`ablation` stage" in panels["6a"].missing and "`grid` stage" in panels["7a"].missing
    assert all(p.missing or p.figure is not None for p in panels.values())


def test_main_and_ablation_tables_give_mean_and_interval_cells(records):
    frame = records(
        [{"agent": "ppo-gnn", "completion_time": t} for t in (90.0, 110.0)]
        + [{"stage": "ablation", "variant": v} for v in ("full", "no-gnn")]
    )
    main = main_table(frame)
    assert list(main.columns) == ["ppo-gnn"] and main.loc["episodes", "ppo-gnn"] == "2"
    assert main.loc["completion_time [s]", "ppo-gnn"].startswith("100 [")
    assert main.loc["spl [success weighted by path length, 0-1]", "ppo-gnn"].startswith("1 [")
    assert list(ablation_table(frame).columns) == ["full", "no-gnn"]
    assert robustness_table(frame).empty  # no perturbed records


def test_rliable_probability_of_improvement_of_ppo_gnn_over_a_baseline(records):
    frame = records(
        [{"agent": "ppo-gnn", "seed": s, "route_completion": 1.0} for s in range(8)]
        + [{"agent": "astar", "seed": s, "route_completion": 0.5, "success": 0.0} for s in range(8)]
    )
    table = reliable_table(frame).set_index(["score", "agent"])
    assert table.loc[("route_completion", "astar"), "P(ppo-gnn > agent) [95% CI]"] == "1.00 [1.00, 1.00]"
    assert table.loc[("route_completion", "ppo-gnn"), "IQM [95% CI]"] == "1 [1, 1]"
    assert table.loc[("success", "astar"), "episodes"] == 8


def test_the_collision_table_counts_episodes_by_how_their_first_collision_happened(records):
    kinds = ["junction crossing", "junction crossing", "road rear-end", ""]
    frame = records([{"agent": "ppo-gnn", "first_collision": k} for k in kinds] + [{"agent": "astar"}])
    table = collision_table(frame)
    assert table.loc["ppo-gnn"].to_dict() == {"junction crossing": 2, "road rear-end": 1}
    assert "astar" not in table.index  # no collision, no row
    assert collision_table(frame.drop(columns="first_collision")).empty  # records from before the column
    after = frame.assign(violation_collisions=[1.0, 0.0, 0.0, 0.0, 0.0])
    assert collision_table(after).loc["ppo-gnn", AFTER_VIOLATION] == 1  # one crossing followed a violation
