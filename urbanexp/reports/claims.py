"""Paper vs measured: each of the paper's quantitative claims (reports/paper.py) beside our measurement
with its 95% interval, and a verdict on the ordering the paper claims.

Verdicts compare orderings between methods, never absolute values across simulators: the ordering holds
when our intervals are disjoint in the paper's direction, does not hold when they are disjoint the other
way, is unresolved when they overlap, and is not measured (naming the stage) when a side has no data.

Where the claim's reference agent was trained with several seeds, its pooled interval is over seeds and
episodes (reports/aggregate.py), and the verdict also says on how many of those seeds alone the ordering
holds: the panel's data rebuilt with the reference agent's episodes of one seed, against the other side's
pooled interval. A claim that holds pooled but on one seed only says so.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from urbanexp.reports.panels import Panel
from urbanexp.reports.paper import PAPER_CLAIMS, PAPER_METHOD_NAMES, PaperClaim

Measured = dict[str, tuple[float, float, float]]  # side -> (mean, low, high)


def _by(data: pd.DataFrame, side: str, cols=("mean", "low", "high")) -> Measured:
    first = data.drop_duplicates(side).set_index(side)
    return {k: tuple(float(first.loc[k, c]) for c in cols) for k in first.index}


def measured(claim: PaperClaim, panel: Panel) -> Measured:
    """Our value per side of the claim, read from the panel's aggregated data."""
    data = panel.data
    if data is None or data.empty:
        return {}
    if claim.panel == "3b":
        return _by(data, "agent", ("path_length_mean_m", "path_length_low_m", "path_length_high_m"))
    if claim.panel == "3c":
        return _by(data, "agent", ("agent_mean", "agent_low", "agent_high"))
    if claim.panel == "4c":
        return _by(data[data["kpi"] == claim.key], "agent")
    if claim.panel == "5c":
        return _by(data.sort_values("mean"), "agent")  # each agent's weakest perturbation
    if claim.panel == "6a":
        common = data.groupby("step")["variant"].nunique()
        step = common[common == data["variant"].nunique()].index.max()
        return _by(data[data["step"] == step], "variant")
    if claim.panel == "7c":
        rows = data[data["agent"] == claim.extra.get("agent", "ppo-gnn")]
        return _by(rows, "condition")
    return _by(data, "agent")


def verdict(better: str, ref: tuple[float, float, float], other: tuple[float, float, float]) -> str:
    """'ordering holds', 'ordering does not hold' or 'unresolved (95% intervals overlap)'."""
    (_, ref_low, ref_high), (_, low, high) = ref, other
    ref_better = ref_high < low if better == "lower" else ref_low > high
    other_better = high < ref_low if better == "lower" else low > ref_high
    if ref_better:
        return "ordering holds"
    if other_better:
        return "ordering does not hold"
    return "unresolved (95% intervals overlap)"


def seed_verdicts(claim: PaperClaim, panel: Panel) -> dict[int, Measured]:
    """Our values per side with the reference agent's episodes of one training seed only, per seed; {} where
    the reference has fewer than two seeds (or the panel is not over episodes of agents)."""
    rows = panel.rows
    if rows is None or panel.spec.source != "episodes" or not {"agent", "train_seed"} <= set(rows.columns):
        return {}
    mine = rows["agent"] == claim.reference
    seeds = sorted(int(s) for s in rows.loc[mine, "train_seed"].unique() if s >= 0)
    if len(seeds) < 2:
        return {}
    out = {}
    for seed in seeds:
        data = panel.spec.data(rows[~mine | (rows["train_seed"] == seed)].reset_index(drop=True))
        out[seed] = measured(claim, Panel(panel.spec, data))
    return out


def seed_support(claim: PaperClaim, per_seed: dict[int, Measured], pooled_other) -> str:
    """'; holds on k of n ppo-gnn training seeds alone' (or '' without per-seed values)."""
    if not per_seed:
        return ""
    held = [
        s
        for s, ours in per_seed.items()
        if ours.get(claim.reference) is not None
        and np.isfinite(ours[claim.reference][1])
        and verdict(claim.better, ours[claim.reference], pooled_other) == "ordering holds"
    ]
    return f"; holds on {len(held)} of {len(per_seed)} {claim.reference} training seeds alone"


def _fmt(value: tuple[float, float, float] | None) -> str:
    if value is None or not np.isfinite(value[0]):
        return "-"
    mean, low, high = value
    return f"{mean:.3g} [{low:.3g}, {high:.3g}]"


def _ratio(a: float, b: float) -> str:
    return f"{a / b:.2f}" if np.isfinite(a) and np.isfinite(b) and b != 0 else "-"


def claims_table(panels: dict[str, Panel]) -> pd.DataFrame:
    """One row per claim and compared side: the paper's values and ratio, ours with 95% CIs and ratio, verdict."""
    rows = []
    for claim in PAPER_CLAIMS:
        panel = panels[claim.panel]
        ours = measured(claim, panel)
        per_seed = seed_verdicts(claim, panel) if not panel.missing else {}
        others = [s for s in claim.paper if s != claim.reference] or sorted(s for s in ours if s != claim.reference)
        if not others:
            others = ["(every other agent)"]
        for other in others:
            ref, oth = ours.get(claim.reference), ours.get(other)
            if panel.missing:
                outcome = f"not measured: {panel.missing.split(': ', 1)[-1]}"
            elif ref is None or oth is None or not (np.isfinite(ref[1]) and np.isfinite(oth[1])):
                absent = [s for s, v in ((claim.reference, ref), (other, oth)) if v is None or not np.isfinite(v[1])]
                outcome = (
                    f"not measured: Fig. {claim.panel} has no value for {', '.join(absent)} (no records, or none "
                    f"that count, e.g. no successful episode); {panel.spec.fills}"
                )
            else:
                outcome = verdict(claim.better, ref, oth) + seed_support(claim, per_seed, oth)
            p_ref, p_oth = claim.paper.get(claim.reference, np.nan), claim.paper.get(other, np.nan)
            rows.append(
                {
                    "claim": claim.text,
                    "figure": claim.panel,
                    "compared": f"{claim.reference} vs {PAPER_METHOD_NAMES.get(other, other)}",
                    "paper (theirs)": f"{p_ref:g} vs {p_oth:g}" if np.isfinite(p_oth) else f"{p_ref:g}",
                    "paper ratio": _ratio(p_oth, p_ref),
                    "ours (95% CI)": f"{_fmt(ref)} vs {_fmt(oth)}",
                    "our ratio": _ratio(oth[0], ref[0]) if ref and oth else "-",
                    "better": claim.better,
                    "verdict": outcome,
                    "note": claim.note,
                }
            )
    return pd.DataFrame(rows)
