"""THE PAPER'S NUMBERS, not ours: every quantitative claim the seed paper's text makes about figures 3-7.

They were measured in CARLA with the paper's own agents, budgets and 500 evaluation episodes per method,
and are kept here only to stand beside our measurements in the claims table (reports/claims.py), which
compares orderings and ratios between methods, never absolute values across simulators. No other module
holds a number of the paper's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

# Our agent names for the paper's methods.
PAPER_METHOD_NAMES = {
    "ppo-gnn": "DRL (paper's method)",
    "astar": "A*",
    "bc": "behaviour cloning",
    "hrl": "HRL",
    "sota-drl": "SOTA-DRL",
}


@dataclass(frozen=True)
class PaperClaim:
    """One claim: the paper's values per side (an agent, an ablation variant or a condition), which side
    it says is better, and on which of our panels we measure it."""

    key: str
    text: str  # the claim as the paper words it
    panel: str  # the panel whose data measures it, e.g. "3a"
    paper: dict[str, float]  # side -> the paper's value
    better: str  # "lower" or "higher"
    reference: str = "ppo-gnn"  # the side the paper claims is better than every other
    unit: str = ""
    note: str = ""  # what the paper's number is (a median, a bound) where it is not a mean
    extra: dict[str, str] = field(default_factory=dict)


PAPER_CLAIMS = [
    PaperClaim(
        "completion_time",
        "average route completion time 102 s, below A* 125, BC 134, HRL 118, SOTA-DRL 110",
        "3a",
        {"ppo-gnn": 102, "astar": 125, "bc": 134, "hrl": 118, "sota-drl": 110},
        "lower",
        unit="s",
    ),
    PaperClaim(
        "path_length",
        "path length 540 ± 13 m, shorter and tighter than BC's (median 610 m)",
        "3b",
        {"ppo-gnn": 540, "bc": 610},
        "lower",
        unit="m",
        note="BC's value is a median; ours is 540's std 13 m",
        extra={"ppo-gnn std [m]": "13"},
    ),
    PaperClaim(
        "energy",
        "energy 147 kJ on the complex episodes, below SOTA-DRL 152 and HRL 159; 15-30 kJ below A* and BC",
        "3c",
        {"ppo-gnn": 147, "sota-drl": 152, "hrl": 159, "astar": 162, "bc": 162},
        "lower",
        unit="kJ",
        note="A* and BC: 147 + 15, the paper's lower bound",
    ),
    PaperClaim(
        "collisions",
        "median collisions per episode 0.8, below A* 2.6, BC 3.5, HRL 1.8",
        "4a",
        {"ppo-gnn": 0.8, "astar": 2.6, "bc": 3.5, "hrl": 1.8},
        "lower",
        unit="count",
        note="the paper's values are medians; ours compare means (a median of counts is often 0)",
    ),
    PaperClaim(
        "kpi_policy_compliance",
        "policy compliance 0.96, the highest; others 5-15 % lower",
        "4c",
        {"ppo-gnn": 0.96},
        "higher",
    ),
    PaperClaim(
        "kpi_mitigation", "mitigation 0.94, the highest; others 5-15 % lower", "4c", {"ppo-gnn": 0.94}, "higher"
    ),
    PaperClaim(
        "kpi_emergency_handling",
        "emergency handling 0.95, the highest; others 5-15 % lower",
        "4c",
        {"ppo-gnn": 0.95},
        "higher",
    ),
    PaperClaim(
        "kpi_early_response", "early response 0.93, the highest; others 5-15 % lower", "4c", {"ppo-gnn": 0.93}, "higher"
    ),
    PaperClaim(
        "transfer_success",
        "median transfer success 0.89, above A* 0.73, BC 0.62, HRL 0.79, SOTA-DRL 0.82",
        "5a",
        {"ppo-gnn": 0.89, "astar": 0.73, "bc": 0.62, "hrl": 0.79, "sota-drl": 0.82},
        "higher",
        note="the paper's values are medians over domain-shift tasks; ours are means over (town, run) cells",
    ),
    PaperClaim(
        "stability",
        "stability index above 0.9 under every stressor; BC and others lower (lowest near 0.85)",
        "5c",
        {"ppo-gnn": 0.9, "bc": 0.85},
        "higher",
        note="lowest index over the perturbation types",
    ),
    PaperClaim(
        "no_gnn_efficiency",
        "without the GNN, route efficiency is 5 % lower",
        "6a",
        {"full": 1.0, "no-gnn": 0.95},
        "higher",
        reference="full",
        note="relative to the full model; ours: the last logged training point",
    ),
    PaperClaim(
        "conditions",
        "success 0.945 in sunny weather and 0.80 at night",
        "7c",
        {"sunny": 0.945, "night": 0.80},
        "higher",
        reference="sunny",
        note="the paper's method only",
    ),
]
