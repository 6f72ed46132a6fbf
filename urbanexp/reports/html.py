"""The HTML report: the per-agent metric table and the paper's figures, built from MLflow records."""

from __future__ import annotations

import base64
import html
from datetime import UTC, datetime
from pathlib import Path

import pandas as pd

from urbanexp.platform.records import METRIC_UNITS
from urbanexp.reports.figures import completion_time_figure
from urbanexp.reports.load import client_for, load_episodes, resolve_suite_run
from urbanexp.reports.stats import bootstrap_ci

TABLE_METRICS = [m for m in METRIC_UNITS if m not in ("steps", "route_length")]
# The paper's Fig. 3(a) values (CARLA, its own agents and budgets): shown for reference, never as ours.
PAPER_COMPLETION_TIME = {"DRL (paper's method)": 102, "A*": 125, "behaviour cloning": 134, "HRL": 118, "SOTA-DRL": 110}

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2rem auto; max-width: 72rem; color: #222; }
table { border-collapse: collapse; margin: 1rem 0; font-size: 0.9rem; }
th, td { border: 1px solid #ccc; padding: 0.3rem 0.6rem; text-align: right; }
th:first-child, td:first-child { text-align: left; }
thead th { background: #f0f0f0; }
.note { color: #555; font-size: 0.9rem; }
"""


def metric_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Rows: metrics; columns: agents; cells 'mean [low, high]' with 95% bootstrap intervals over episodes."""
    cells = {}
    for agent, rows in frame.groupby("agent"):
        column = {}
        for metric in TABLE_METRICS:
            mean, lo, hi = bootstrap_ci(rows[metric])
            column[f"{metric} [{METRIC_UNITS[metric]}]"] = f"{mean:.3g} [{lo:.3g}, {hi:.3g}]"
        column["episodes"] = str(len(rows))
        cells[agent] = column
    return pd.DataFrame(cells)


def job_table(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per evaluation job (so each training seed of an agent on its own): success and route completion
    with 95% bootstrap intervals over that job's episodes."""
    rows = {}
    for (agent, job), episodes in frame.groupby(["agent", "job"]):
        row = {"agent": agent, "episodes": len(episodes)}
        for metric in ("success", "route_completion"):
            mean, lo, hi = bootstrap_ci(episodes[metric])
            row[metric] = f"{mean:.3g} [{lo:.3g}, {hi:.3g}]"
        rows[job] = row
    return pd.DataFrame.from_dict(rows, orient="index")


def termination_table(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.groupby(["agent", "termination"]).size().unstack(fill_value=0)


def render_html(frame: pd.DataFrame, suite_run, tracking_uri: str) -> str:
    figure = base64.b64encode(completion_time_figure(frame)).decode()
    tags = suite_run.data.tags
    paper = "".join(f"<tr><td>{html.escape(k)}</td><td>{v}</td></tr>" for k, v in PAPER_COMPLETION_TIME.items())
    scenarios = ", ".join(sorted(frame["scenario"].unique()))
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<title>urbanexp report: {html.escape(tags.get("urbanexp.suite", ""))}</title>
<style>{STYLE}</style></head><body>
<h1>urbanexp report: suite <code>{html.escape(tags.get("urbanexp.suite", ""))}</code></h1>
<p class="note">Suite run <code>{suite_run.info.run_id}</code> in <code>{html.escape(tracking_uri)}</code>;
scenarios: {html.escape(scenarios)}; {len(frame)} evaluated episodes; built {datetime.now(UTC):%Y-%m-%d %H:%M UTC}.
Every number below was measured by urbanexp and read back from MLflow.</p>
<h2>Episode metrics per agent</h2>
<p class="note">Mean over episodes with a 95% percentile-bootstrap interval (2000 resamples). An agent's
column pools all of its evaluation jobs: for several training seeds, their episodes together, so the
interval is over episodes, not over seeds (the per-job table below has each seed on its own).</p>
{metric_table(frame).to_html(escape=True)}
<h2>Per evaluation job</h2>
<p class="note">Each evaluation job (one per training seed where a suite trains several) on its own.</p>
{job_table(frame).to_html(escape=True)}
<h2>How episodes ended</h2>
{termination_table(frame).to_html(escape=True)}
<h2>Figure 3(a): average route completion time</h2>
<img alt="Average route completion time per agent" src="data:image/png;base64,{figure}">
<p class="note">For reference only, the paper's Fig. 3(a) values (CARLA towns, its own agents and
budgets, not comparable with these runs):</p>
<table><thead><tr><th>paper's method</th><th>completion time [s]</th></tr></thead><tbody>{paper}</tbody></table>
<h2>What these sensors are</h2>
<p class="note">The LiDAR, camera, telemetry and scene graph are 2-D sensors synthesized from the
highway-env simulator state (docs/sensors.md), standing in for the paper's 64-beam LiDAR, RGB cameras
and GPS/IMU; the towns are highway-env road networks, not CARLA maps.</p>
</body></html>
"""


def build_report(suite: str, tracking_uri: str, out_dir: str | Path = "report", log: bool = True) -> Path:
    """Write ``out_dir/index.html`` for the suite (name or run id) and log it as an artifact of the suite run."""
    client = client_for(tracking_uri)
    run = resolve_suite_run(client, suite)
    frame = load_episodes(client, run)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    page = out / "index.html"
    page.write_text(render_html(frame, run, tracking_uri))
    if log:
        from urbanexp.platform.tracking import Tracker

        Tracker(tracking_uri).log_artifact(run.info.run_id, page, "report")
    return page
