"""The baselines benchmark: every agent on the same seeded town-grid episodes and on held-out towns (1,881 s on
2 cores, 2026-12-15), then one table read back from MLflow.

It runs ``urbanexp run-suite baselines`` (the shipped suite: A* demonstrations; bc and resnet-sl trained on
them; ppo-gnn, hrl and sota-drl trained online on town-grid's distribution; every agent and random on the
same 100 seeded town-grid episodes and on four held-out towns; ppo-gnn adapted to the held-out roundabout
town) into its own store under ``--out``, with the report, and prints per agent:

- success and completion time (successful episodes only) on town-grid, the training distribution, and on
  the held-out towns pooled, each with its 95% bootstrap interval over episodes;
- what training cost: env steps (online agents) or the demonstrations learned from (imitation agents), the
  epochs run, and the training job's wall time;
- adapt's success before and after fine-tuning on the held-out town, with intervals, and the new-town steps.

A rerun resumes the suite (finished jobs are skipped); ``--table-only`` prints the table of the store's last
baselines run without running anything. ``--json`` prints one object instead of the table.

Usage: python bench/baselines.py [--out bench-out/baselines] [--suite baselines] [--table-only] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from urbanexp.platform.stats import bootstrap_ci
from urbanexp.platform.suite_runs import client_for, resolve_suite_run
from urbanexp.platform.tracking import TAG_JOB, TAG_KIND, child_runs
from urbanexp.reports.derived import stage_rows
from urbanexp.reports.load import load_episodes
from urbanexp.reports.plotting import ordered
from urbanexp.suites.suite import load_suite

MAIN_JOB = "main"  # the suite-file job of the main comparison on the training distribution
SUFFIXES = (("mean", ""), ("low", "_low"), ("high", "_high"))  # adapt's logged success and its interval


def interval(values) -> dict[str, float]:
    values = np.asarray(values, dtype=np.float64)
    mean, low, high = bootstrap_ci(values)
    return {"mean": mean, "low": low, "high": high, "n": int(np.isfinite(values).sum())}


def outcome(rows: pd.DataFrame) -> dict[str, dict[str, float]]:
    done = rows[rows["success"] > 0]
    return {"success": interval(rows["success"]), "completion_time_s": interval(done["completion_time"])}


def elapsed_s(run) -> float:
    return (run.info.end_time - run.info.start_time) / 1000.0


def training_costs(client, runs) -> dict[str, dict]:
    """Per agent trained in the suite: steps (or demos and epochs), wall seconds, from its train run."""
    costs = {}
    demos = {
        r.data.tags.get(TAG_JOB): r
        for r in runs
        if r.data.tags.get(TAG_KIND) == "demos" and r.info.status == "FINISHED"
    }
    for run in runs:
        if run.data.tags.get(TAG_KIND) != "train" or run.info.status != "FINISHED":
            continue
        metrics, params = run.data.metrics, run.data.params
        cost = {"job": run.data.tags.get(TAG_JOB), "wall_s": elapsed_s(run)}
        if "demos/episodes_kept" in metrics:
            source = demos.get(params.get("demos_from", ""))
            cost.update(
                demo_episodes=int(metrics["demos/episodes"]),
                demo_episodes_kept=int(metrics["demos/episodes_kept"]),
                demo_samples=int(metrics["demos/train_samples"]),
                epochs=int(metrics.get("train/epochs_run", 0)),
                demo_collection_s=elapsed_s(source) if source else math.nan,
            )
        else:
            history = client.get_metric_history(run.info.run_id, "perf/steps_per_s")
            cost["env_steps"] = max((m.step for m in history), default=0)
        costs[params.get("agent.name", cost["job"])] = cost
    return costs


def adapt_results(runs) -> list[dict]:
    rows = []
    for run in runs:
        if run.data.tags.get(TAG_KIND) != "adapt" or run.info.status != "FINISHED":
            continue
        m = run.data.metrics
        row = {"job": run.data.tags.get(TAG_JOB), "agent": run.data.params.get("agent.name", "")}
        for phase in ("before", "after"):
            row[phase] = {k: m[f"adapt/success_{phase}{s}"] for k, s in SUFFIXES}
        row["new_town_steps"] = int(m["adapt/new_town_steps"])
        row["dropped_at_steps"] = int(m["adapt/dropped_at_steps"])
        row["wall_s"] = elapsed_s(run)
        rows.append(row)
    return rows


def summarize(tracking_uri: str, suite: str) -> dict:
    client = client_for(tracking_uri)
    suite_run = resolve_suite_run(client, suite)
    frame = load_episodes(client, suite_run)
    main, transfer = stage_rows(frame, "evaluate"), stage_rows(frame, "transfer")
    if (main["group"] == MAIN_JOB).any():  # the suite's main comparison, not its other evaluation jobs
        main = main[main["group"] == MAIN_JOB]
    runs = child_runs(client, suite_run.info.experiment_id, suite_run.info.run_id)
    costs = training_costs(client, runs)
    agents = {}
    for agent in ordered(list(main["agent"]) + list(transfer["agent"])):
        agents[agent] = {
            "town_grid": outcome(main[main["agent"] == agent]),
            "held_out": outcome(transfer[transfer["agent"] == agent]),
            "held_out_towns": sorted(set(transfer.loc[transfer["agent"] == agent, "scenario"])),
            "training": costs.get(agent),
        }
    return {"suite_run": suite_run.info.run_id, "agents": agents, "adapt": adapt_results(runs)}


def cell(stat: dict) -> str:
    if stat["n"] == 0 or not np.isfinite(stat["mean"]):
        return "-"
    return f"{stat['mean']:.2f} [{stat['low']:.2f}, {stat['high']:.2f}] (n={stat['n']})"


def training_cell(cost: dict | None) -> str:
    if cost is None:
        return "none (no training)"
    if "env_steps" in cost:
        return f"{cost['env_steps']:,} env steps, {cost['wall_s']:.0f} s"
    collect = f"{cost['demo_collection_s']:.0f} s" if np.isfinite(cost["demo_collection_s"]) else "-"
    return (
        f"{cost['demo_episodes_kept']} of {cost['demo_episodes']} demos ({cost['demo_samples']:,} samples, "
        f"{collect} to collect), {cost['epochs']} epochs, {cost['wall_s']:.0f} s"
    )


def markdown(summary: dict) -> str:
    lines = [
        f"suite run {summary['suite_run']}",
        "",
        "| agent | success, town-grid | completion time s, town-grid | success, held-out | "
        "completion time s, held-out | training (wall: the run's elapsed time) |",
        "|---|---|---|---|---|---|",
    ]
    for agent, row in summary["agents"].items():
        grid, held = row["town_grid"], row["held_out"]
        lines.append(
            f"| {agent} | {cell(grid['success'])} | {cell(grid['completion_time_s'])} | {cell(held['success'])} | "
            f"{cell(held['completion_time_s'])} | {training_cell(row['training'])} |"
        )
    for a in summary["adapt"]:
        before, after = a["before"], a["after"]
        lines += [
            "",
            f"adapt {a['job']} ({a['agent']}): success before {before['mean']:.2f} [{before['low']:.2f}, "
            f"{before['high']:.2f}], after {after['mean']:.2f} [{after['low']:.2f}, {after['high']:.2f}]; "
            f"{a['new_town_steps']:,} new-town steps (drop seen at step {a['dropped_at_steps']}), {a['wall_s']:.0f} s",
        ]
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="bench-out/baselines", help="store, report and logs go here")
    parser.add_argument("--suite", default="baselines", help="shipped suite name or YAML path")
    parser.add_argument("--table-only", action="store_true", help="print the table of the last run; run nothing")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    uri = f"sqlite:///{(out / 'mlflow.db').resolve()}"
    if not args.table_only:
        command = [str(Path(sys.executable).with_name("urbanexp")), "run-suite", args.suite, "--tracking-uri", uri]
        started = time.perf_counter()
        code = subprocess.call([*command, "--report-dir", str(out / "report")])
        print(f"run-suite {args.suite}: exit {code} after {time.perf_counter() - started:.0f} s", file=sys.stderr)
        if code != 0:
            return code
    summary = summarize(uri, load_suite(args.suite).name)
    print(json.dumps(summary, indent=2) if args.json else markdown(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
