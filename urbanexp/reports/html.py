"""The report page: claims, tables, the fifteen panels and the replays, as one self-contained HTML document
(figures embedded as base64 PNG) that the PDF is printed from."""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field
from datetime import UTC, datetime

import pandas as pd

from urbanexp.reports.panels import Panel

STYLE = """
@page { size: A4; margin: 1.4cm; }
body { font-family: system-ui, 'DejaVu Sans', sans-serif; margin: 2rem auto; max-width: 72rem; color: #222; }
table { border-collapse: collapse; margin: 1rem 0; font-size: 0.8rem; }
th, td { border: 1px solid #ccc; padding: 0.25rem 0.5rem; text-align: right; vertical-align: top; }
th:first-child, td:first-child { text-align: left; }
thead th { background: #f0f0f0; }
.note, figcaption { color: #555; font-size: 0.85rem; }
figure { margin: 1.5rem 0; page-break-inside: avoid; }
figure img { max-width: 100%; }
.missing { border: 1px dashed #b55; background: #fff6f6; padding: 0.8rem; color: #833; }
.warning { border: 1px solid #c80; background: #fff8e6; padding: 0.6rem; color: #740; }
.holds { color: #1a7a1a; } .fails { color: #b21; } .open { color: #a60; } .absent { color: #777; }
code { font-size: 0.85em; }
@media print { body { margin: 0; } table { font-size: 0.62rem; } }
"""


@dataclass
class ReportContent:
    """Everything the page shows, built by reports/build.py."""

    suite: str
    suite_run_id: str
    tracking_uri: str
    episodes: int
    scenarios: list[str]
    panels: list[Panel]
    pngs: dict[str, bytes]  # panel name -> PNG
    claims: pd.DataFrame
    tables: dict[str, tuple[str, pd.DataFrame]]  # title -> (note, table)
    replays: list[tuple[str, str, bytes, str]] = field(default_factory=list)  # (title, caption, bytes, mime)
    fingerprints: pd.DataFrame | None = None  # reports/load.py load_fingerprints
    fingerprint_warning: str | None = None


def _image(data: bytes, mime: str, alt: str) -> str:
    return f'<img alt="{html.escape(alt)}" src="data:{mime};base64,{base64.b64encode(data).decode()}">'


def _table(frame: pd.DataFrame) -> str:
    return frame.to_html(escape=True, na_rep="-") if not frame.empty else '<p class="missing">not measured</p>'


def _fingerprints_html(content: ReportContent) -> str:
    """The installation fingerprints the runs were made under (platform/fingerprint.py), and the warning if several."""
    frame = content.fingerprints
    if frame is None or frame.empty:
        return ""
    items = "".join(
        f"<li><code>{html.escape(r.fingerprint)}</code>: {r.runs} runs; compute <code>{html.escape(r.compute)}</code>, "
        f"sensors <code>{html.escape(r.sensors)}</code>; {html.escape(r.packages)}</li>"
        for r in frame.itertuples()
    )
    warning = (
        f'<p class="warning">{html.escape(content.fingerprint_warning)}</p>' if content.fingerprint_warning else ""
    )
    return (
        f'{warning}<p class="note">Installation fingerprint of the runs (a digest of the sensors\' output on a fixed '
        "probe, the exact arithmetic of ppo-gnn's encoder on it, and the package versions; docs/report.md):</p>"
        f'<ul class="note">{items}</ul>'
    )


def _verdict_class(text: str) -> str:
    if text.startswith("ordering holds"):
        return "holds"
    if text.startswith("ordering does not"):
        return "fails"
    return "open" if text.startswith("unresolved") else "absent"


CLAIM_COLUMNS = ["compared", "paper (theirs)", "paper ratio", "ours (95% CI)", "our ratio", "verdict"]


def claims_html(claims: pd.DataFrame) -> str:
    """One header row per claim (its text, figure, direction and note), then one row per compared side."""
    head = "".join(f"<th>{html.escape(c)}</th>" for c in CLAIM_COLUMNS)
    body = []
    for claim, rows in claims.groupby("claim", sort=False):
        first = rows.iloc[0]
        note = f" ({first['note']})" if first["note"] else ""
        body.append(
            f'<tr><th colspan="{len(CLAIM_COLUMNS)}" style="text-align:left">Fig. {first["figure"]}: '
            f"{html.escape(claim)}; {first['better']} is better{html.escape(note)}</th></tr>"
        )
        for _, row in rows.iterrows():
            cells = [f"<td>{html.escape(str(row[c]))}</td>" for c in CLAIM_COLUMNS[:-1]]
            cells.append(f'<td class="{_verdict_class(row["verdict"])}">{html.escape(row["verdict"])}</td>')
            body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def panel_html(panel: Panel, png: bytes | None) -> str:
    spec = panel.spec
    title = f'Fig. {spec.key[0]}({spec.key[1:]}): {html.escape(spec.title)} <span class="note">({spec.chart})</span>'
    if panel.missing:
        return f'<figure id="{panel.name}"><h3>{title}</h3><p class="missing">{html.escape(panel.missing)}</p></figure>'
    return (
        f'<figure id="{panel.name}"><h3>{title}</h3>{_image(png, "image/png", spec.title)}'
        f"<figcaption>{html.escape(panel.caption)} Data: <code>figures/{panel.name}.csv</code>.</figcaption></figure>"
    )


def render_html(content: ReportContent) -> str:
    drawn = sum(1 for p in content.panels if not p.missing)
    figures = "".join(panel_html(p, content.pngs.get(p.name)) for p in content.panels)
    tables = "".join(
        f'<h2>{html.escape(title)}</h2><p class="note">{html.escape(note)}</p>{_table(table)}'
        for title, (note, table) in content.tables.items()
    )
    replays = (
        "".join(
            f"<figure><h3>{html.escape(t)}</h3>{_image(data, mime, t)}"
            f"<figcaption>{html.escape(c)}</figcaption></figure>"
            for t, c, data, mime in content.replays
        )
        or '<p class="missing">no replays: run `urbanexp report` with replays on (the default) to draw them</p>'
    )
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<title>urbanexp report: {html.escape(content.suite)}</title>
<style>{STYLE}</style></head><body>
<h1>urbanexp report: suite <code>{html.escape(content.suite)}</code></h1>
<p class="note">Suite run <code>{content.suite_run_id}</code> in <code>{html.escape(content.tracking_uri)}</code>;
scenarios: {html.escape(", ".join(content.scenarios))}; {content.episodes} episodes; {drawn} of
{len(content.panels)} panels drawn; built {datetime.now(UTC):%Y-%m-%d %H:%M UTC}. Every number on this page
was measured by urbanexp and read back from MLflow, except the column "paper (theirs)" of the first table.</p>
{_fingerprints_html(content)}
<h2>Paper vs measured</h2>
<p class="note">Each quantitative claim of the paper's text (CARLA, its own agents and budgets) beside our
measurement with its 95% bootstrap interval. Verdicts compare orderings between methods, not absolute values:
the ordering holds where our intervals are disjoint in the paper's direction.</p>
{claims_html(content.claims)}
{tables}
<h2>Figures 3-7</h2>
{figures}
<h2>Replays: one seeded episode per agent</h2>
{replays}
<h2>What these sensors and towns are</h2>
<p class="note">The LiDAR, camera, telemetry and scene graph are 2-D sensors synthesized from the highway-env
simulator state (docs/sensors.md), standing in for the paper's 64-beam LiDAR, RGB cameras and GPS/IMU; the
towns are highway-env road networks, not CARLA maps. Definitions of every panel: docs/report.md.</p>
</body></html>
"""
