"""The fifteen panels of the paper's figures 3-7, in order, and building them all from one suite's records."""

from __future__ import annotations

import pandas as pd

from urbanexp.reports import fig3, fig4, fig5, fig6, fig7
from urbanexp.reports.panels import Panel, PanelSpec, build_panel

PANELS: list[PanelSpec] = [*fig3.PANELS, *fig4.PANELS, *fig5.PANELS, *fig6.PANELS, *fig7.PANELS]


def build_panels(episodes: pd.DataFrame, histories: pd.DataFrame) -> list[Panel]:
    """Every panel, drawn where its stage's records are there, else saying which stage would fill it."""
    return [build_panel(spec, episodes, histories) for spec in PANELS]
