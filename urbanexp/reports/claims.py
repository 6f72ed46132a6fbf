"""Paper vs measured: each of the paper's quantitative claims (reports/paper.py) beside our measurement
with its 95% interval, and a verdict on the ordering the paper claims.

Verdicts compare orderings between methods, never absolute values across simulators: the ordering holds
when our intervals are disjoint in the paper's direction, does not hold when they are disjoint the other
way, is unresolved when they overlap, and is not measured (naming the stage) when a side has no data.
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
                outcome = verdict(claim.better, ref, oth)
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
