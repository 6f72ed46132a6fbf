"""The claims table: the paper's values beside ours, and verdicts on the ordering."""

import pytest

from urbanexp.reports.claims import claims_table, verdict
from urbanexp.reports.figures import PANELS, build_panels
from urbanexp.reports.paper import PAPER_CLAIMS


def test_verdicts_read_the_intervals_in_the_paper_s_direction():
    assert verdict("lower", (100, 95, 105), (120, 110, 130)) == "ordering holds"
    assert verdict("lower", (130, 125, 135), (100, 95, 105)) == "ordering does not hold"
    assert verdict("higher", (0.9, 0.85, 0.95), (0.8, 0.7, 0.9)).startswith("unresolved")
    assert verdict("higher", (0.9, 0.85, 0.95), (0.5, 0.4, 0.6)) == "ordering holds"


def test_claims_name_the_missing_stage_and_compare_what_is_there(records):
    rows = []
    for seed in range(30):
        rows.append({"agent": "ppo-gnn", "seed": seed, "completion_time": 100.0 + seed % 3})
        rows.append({"agent": "astar", "seed": seed, "completion_time": 130.0 + seed % 3, "run_id": "r-astar"})
    frame = records(rows).drop(columns=["complexity_index", "stage"])  # an older suite: no stage columns
    panels = {p.spec.key: p for p in build_panels(frame, records([]).iloc[0:0])}
    table = claims_table(panels)
    assert set(table["figure"]) == {c.panel for c in PAPER_CLAIMS}
    time = table[table["figure"] == "3a"].set_index("compared")
    assert time.loc["ppo-gnn vs A*", "verdict"] == "ordering holds"
    assert time.loc["ppo-gnn vs A*", "paper (theirs)"] == "102 vs 125"
    assert time.loc["ppo-gnn vs A*", "our ratio"] == "1.30"
    assert time.loc["ppo-gnn vs HRL", "verdict"].startswith("not measured: Fig. 3a has no value for hrl")
    transfer = table[table["figure"] == "5a"]["verdict"]
    assert transfer.str.contains("`transfer` stage").all()
    energy = table[table["figure"] == "3c"]["verdict"]
    assert energy.str.contains("complexity_index").all()


def test_every_claim_points_at_a_panel_and_the_paper_numbers_live_in_one_module():
    keys = {p.key for p in PANELS}
    assert all(c.panel in keys for c in PAPER_CLAIMS)
    assert len(PANELS) == 15
    completion = next(c for c in PAPER_CLAIMS if c.key == "completion_time")
    assert completion.paper == {"ppo-gnn": 102, "astar": 125, "bc": 134, "hrl": 118, "sota-drl": 110}
    assert completion.better == "lower"


@pytest.mark.parametrize("claim", PAPER_CLAIMS, ids=lambda c: c.key)
def test_each_claim_has_a_direction_and_a_reference_side(claim):
    assert claim.better in ("lower", "higher") and claim.reference in claim.paper


def test_a_verdict_over_training_seeds_says_how_many_seeds_support_it(records):
    """ppo-gnn over three training seeds, one of them slow: pooled over seeds the ordering against A* is not
    resolved, and the verdict says that two seeds alone support it."""
    rows = []
    for seed in range(30):
        for train_seed, base in ((0, 100.0), (1, 101.0), (2, 150.0)):
            rows.append(
                {"agent": "ppo-gnn", "seed": seed, "train_seed": train_seed, "completion_time": base + seed % 3}
            )
        rows.append({"agent": "astar", "seed": seed, "completion_time": 130.0 + seed % 3, "run_id": "r-astar"})
    panels = {p.spec.key: p for p in build_panels(records(rows), records([]).iloc[0:0])}
    time = claims_table(panels)
    time = time[time["figure"] == "3a"].set_index("compared")
    assert time.loc["ppo-gnn vs A*", "verdict"] == (
        "unresolved (95% intervals overlap); holds on 2 of 3 ppo-gnn training seeds alone"
    )
    assert panels["3a"].data.set_index("agent").loc["ppo-gnn", "high"] > 130.0  # the seed spread widens it
