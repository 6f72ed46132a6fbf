"""The stability index of the paper's Fig. 5(c): performance under a perturbation over clean performance.

``stability_index(perturbed, clean)`` = mean(perturbed) / mean(clean) of one metric (success by default),
per agent: 1 means the perturbation cost nothing, 0.9 that it cost a tenth. NaN where the clean mean is 0
(nothing to lose) or either side has no episodes. A perturbation is a set of records: noise (grid cells
with ``noise_level`` > 0), transfer (``stage == "transfer"``), density (grid cells at high traffic or
obstacle levels), conditions (``condition != "sunny"``); the clean side is the main comparison
(``stage == "evaluate"``). ``stability_table`` computes it for several perturbations at once.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd


def stability_index(perturbed, clean) -> float:
    """mean(perturbed) / mean(clean); NaN when either is empty or the clean mean is 0."""
    perturbed, clean = np.asarray(perturbed, dtype=float), np.asarray(clean, dtype=float)
    if perturbed.size == 0 or clean.size == 0:
        return float("nan")
    base = float(np.nanmean(clean))
    return float(np.nanmean(perturbed)) / base if base > 0 else float("nan")


def stability_table(
    records: pd.DataFrame,
    clean: pd.Series,
    perturbations: Mapping[str, pd.Series],
    metric: str = "success",
    by: str = "agent",
) -> pd.DataFrame:
    """Rows: values of ``by`` (agents); columns: the perturbations; cells: their stability index.

    ``clean`` and each perturbation are boolean masks over ``records`` selecting the episodes of each side.
    """
    rows = {}
    for key, group in records.groupby(by):
        base = group.loc[clean.loc[group.index], metric]
        rows[key] = {
            name: stability_index(group.loc[mask.loc[group.index], metric], base)
            for name, mask in perturbations.items()
        }
    return pd.DataFrame.from_dict(rows, orient="index", columns=list(perturbations))
