"""Building the report of a suite run: panels, tables and claims from MLflow, written as report/index.html,
report/report.pdf and every figure's data as CSV beside it, and logged to the suite run."""

from __future__ import annotations

import json
import re
import tempfile
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from urbanexp.platform.errors import UrbanexpError
from urbanexp.platform.suite_runs import REPLAYS, client_for, resolve_suite_run
from urbanexp.platform.tracking import download_artifact
from urbanexp.reports.claims import claims_table
from urbanexp.reports.figures import PANELS
from urbanexp.reports.html import ReportContent, render_html
from urbanexp.reports.load import fingerprint_warning, load_episodes, load_fingerprints, load_histories
from urbanexp.reports.panels import build_panel
from urbanexp.reports.plotting import figure_bytes
from urbanexp.reports.tables import (
    ablation_table,
    collision_table,
    job_table,
    main_table,
    reliable_table,
    robustness_table,
    termination_table,
)
from urbanexp.reports.trajectories import overlay_plot


def build_report(
    suite: str,
    tracking_uri: str,
    out_dir: str | Path = "report",
    log: bool = True,
    warn: Callable[[str], None] | None = None,
) -> Path:
    """Write ``out_dir/index.html``, ``out_dir/report.pdf`` and ``out_dir/figures/`` for the suite (name or run
    id) and log the folder as the ``report`` artifact of the suite run; returns the HTML page's path. ``warn``
    gets one line when the runs were made under different installation fingerprints (the page says it too)."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UrbanexpError(f"report folder '{out}' is a file; give --out a folder (it is created if missing)")
    client = client_for(tracking_uri)
    run = resolve_suite_run(client, suite)
    episodes = load_episodes(client, run)
    histories = load_histories(client, run)
    fingerprints = load_fingerprints(client, run)
    warning = fingerprint_warning(fingerprints)
    if warning and warn is not None:
        warn(warning)
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    pngs, panels = {}, []
    for spec in PANELS:  # drawn and closed one at a time: the paper's panels are more than pyplot keeps quietly
        panel = build_panel(spec, episodes, histories)
        panels.append(panel)
        if panel.missing:
            continue
        pngs[panel.name] = figure_bytes(panel.figure)
        (figures / f"{panel.name}.png").write_bytes(pngs[panel.name])
        panel.data.to_csv(figures / f"{panel.name}.csv", index=False)
        (figures / f"{panel.name}.runs.txt").write_text("\n".join(panel.run_ids) + "\n")
    claims = claims_table({p.spec.key: p for p in panels})
    claims.to_csv(out / "claims.csv", index=False)
    tables = _tables(episodes)
    for title, (_, table) in tables.items():
        table.to_csv(figures / f"table-{_slug(title.split(':')[0])}.csv")
    content = ReportContent(
        suite=run.data.tags.get("urbanexp.suite", ""),
        suite_run_id=run.info.run_id,
        tracking_uri=tracking_uri,
        episodes=len(episodes),
        scenarios=sorted(episodes["scenario"].unique()),
        panels=panels,
        pngs=pngs,
        claims=claims,
        tables=tables,
        replays=_replays(client, run.info.run_id, figures),
        fingerprints=fingerprints,
        fingerprint_warning=warning,
    )
    page = out / "index.html"
    page.write_text(render_html(content))
    write_pdf(page, out / "report.pdf")
    if log:
        from urbanexp.platform.tracking import Tracker

        Tracker(tracking_uri).log_artifact(run.info.run_id, out, "report")
    return page


def write_pdf(page: Path, pdf: Path) -> Path:
    """Print the self-contained HTML page to PDF with weasyprint (A4, the page's own style)."""
    from weasyprint import HTML

    HTML(filename=str(page)).write_pdf(str(pdf))
    return pdf


def _tables(episodes: pd.DataFrame) -> dict[str, tuple[str, pd.DataFrame]]:
    return {
        "Main comparison: every metric per agent": (
            "Mean over the `evaluate` episodes with a 95% percentile-bootstrap interval (2000 resamples); an "
            "agent's column pools all its evaluation jobs, so the interval is over episodes, not seeds.",
            main_table(episodes),
        ),
        "Aggregate statistics (rliable)": (
            "Interquartile mean over episodes, stratified by scenario, and the probability that ppo-gnn scores "
            "higher than each agent on an episode of the same scenario (Mann-Whitney, ties count half), each "
            "with a 95% stratified-bootstrap interval (rliable's definitions, Agarwal et al. 2021).",
            reliable_table(episodes),
        ),
        "Per evaluation job": (
            "Each job (one per training seed where a suite trains several) on its own.",
            job_table(episodes),
        ),
        "How episodes ended": ("Episode counts by termination.", termination_table(episodes)),
        "How collisions happened": (
            "Episodes with a collision, by where the first one happened (the ego inside a junction box or on a road) "
            "and how, from the other party's heading against the ego's (docs/records.md, `first_collision`); the last "
            "column counts those that collided in a junction they had entered without giving way "
            "(`violation_collisions`).",
            collision_table(episodes),
        ),
        "Ablations: every metric per variant": (
            "`ablation` stage episodes per variant, 95% bootstrap intervals over episodes.",
            ablation_table(episodes),
        ),
        "Robustness: stability index per perturbation": (
            "Perturbed over clean route completion per agent (Fig. 5(c)), 95% bootstrap intervals.",
            robustness_table(episodes),
        ),
    }


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def _replays(client, run_id: str, figures: Path) -> list[tuple[str, str, bytes, str]]:
    """The trajectory overlay and the per-agent GIFs from the suite run's ``replays/`` artifacts, if logged."""
    names = {Path(a.path).name for a in client.list_artifacts(run_id, REPLAYS)}
    if "trajectories.parquet" not in names:
        return []
    with tempfile.TemporaryDirectory() as tmp:
        folder = download_artifact(client, run_id, REPLAYS, tmp)
        trajectories = pd.read_parquet(folder / "trajectories.parquet")
        town = (folder / "town.png").read_bytes() if (folder / "town.png").exists() else None
        extent = json.loads((folder / "town.json").read_text())["extent"] if (folder / "town.json").exists() else None
        gifs = {p.stem: p.read_bytes() for p in sorted(folder.glob("*.gif"))}
    trajectories.to_csv(figures / "trajectories.csv", index=False)
    first = trajectories.iloc[0]
    out = [
        (
            "Trajectory overlay",
            f"Every agent's path on {first['scenario']}, episode seed {first['seed']} (the seed all agents' evaluation "
            f"shared), replayed from the suite's evaluation jobs; data: figures/trajectories.csv.",
            figure_bytes(overlay_plot(trajectories, town, extent)),
            "image/png",
        )
    ]
    (figures / "trajectories.png").write_bytes(out[0][2])
    for agent, gif in gifs.items():
        (figures / f"episode-{agent}.gif").write_bytes(gif)
        out.append(
            (f"Episode GIF: {agent}", f"{agent} on the same seeded episode, every few policy steps.", gif, "image/gif")
        )
    return out
