"""The baselines benchmark: every agent on the same seeded town-grid episodes and on held-out towns (about 2 h
on 2 cores by the suite's plan; its one-seed version took 1,881 s on 2026-12-15), then one table read back from
MLflow.

It runs ``urbanexp run-suite baselines`` (the shipped suite: A* demonstrations; bc and resnet-sl trained on
them; ppo-gnn, hrl and sota-drl trained online on town-grid's distribution; every agent and random on the
same 100 seeded town-grid episodes and on four held-out towns; ppo-gnn adapted to the held-out roundabout
town) into its own store under ``--out``, with the report, and prints per agent:

- success and completion time (successful episodes only) on town-grid, the training distribution, and on
  the held-out towns pooled, each with its 95% bootstrap interval over episodes, and over training seeds too
  where an agent has several (platform/stats.py ``seed_bootstrap_ci``); each seed's success alone; the
  town-grid success as a multiple of astar's (bc and resnet-sl clone it);
- what training cost: env steps (online agents) or the demonstrations learned from (imitation agents), the
  epochs run, and the training job's wall time;
- adapt's success before and after fine-tuning on the held-out town, with intervals, and the new-town steps.

A rerun resumes the suite (finished jobs are skipped); ``--table-only`` prints the table of the store's last
baselines run without running anything. ``--json`` prints one JSON object on one line instead of the table.

Usage: python bench/baselines.py [--out bench-out/baselines] [--suite baselines] [--table-only] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from urbanexp.platform.stats import seed_bootstrap_ci
from urbanexp.platform.suite_runs import client_for, resolve_suite_run
from urbanexp.platform.tracking import TAG_JOB, TAG_KIND, child_runs
from urbanexp.reports.derived import stage_rows
from urbanexp.reports.load import load_episodes
from urbanexp.reports.plotting import ordered
from urbanexp.suites.suite import load_suite

MAIN_JOB = "main"  # the suite-file job of the main comparison on the training distribution
EXPERT = "astar"  # the planner bc and resnet-sl clone; the table gives every agent's success relative to it
SUFFIXES = (("mean", ""), ("low", "_low"), ("high", "_high"))  # adapt's logged success and its interval


def interval(rows: pd.DataFrame, column: str) -> dict[str, float]:
    """Mean of ``column`` over the rows with its 95% interval: over episodes, and over training seeds too where
    the rows come from several (the two-stage bootstrap of platform/stats.py)."""
    values = rows[column].to_numpy(dtype=np.float64)
    mean, low, high = seed_bootstrap_ci(values, rows["train_seed"].to_numpy())
    return {"mean": mean, "low": low, "high": high, "n": int(np.isfinite(values).sum())}


def per_seed(rows: pd.DataFrame) -> dict[str, float]:
    """Success of each training seed's episodes alone (empty for an agent that does not train)."""
    trained = rows[rows["train_seed"] >= 0]
    return {str(seed): float(group["success"].mean()) for seed, group in trained.groupby("train_seed")}


def outcome(rows: pd.DataFrame) -> dict[str, dict[str, float]]:
    done = rows[rows["success"] > 0]
    return {
        "success": interval(rows, "success"),
        "completion_time_s": interval(done, "completion_time"),
        "success_per_seed": per_seed(rows),
    }


def elapsed_s(run) -> float:
    return (run.info.end_time - run.info.start_time) / 1000.0


def training_costs(client, runs) -> dict[str, list[dict]]:
    """Per agent trained in the suite, one entry per train run (training seed): steps (or demos and epochs),
    wall seconds."""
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
        costs.setdefault(params.get("agent.name", cost["job"]), []).append(cost)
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


def training_cell(costs: list[dict] | None) -> str:
    """What training cost, per seed: '3 seeds: 61,440 env steps; 350, 341, 362 s' (demos and epochs for
    imitation agents)."""
    if not costs:
        return "none (no training)"
    walls = ", ".join(f"{c['wall_s']:.0f}" for c in costs)
    seeds = f"{len(costs)} seed{'s' if len(costs) > 1 else ''}: "
    first = costs[0]
    if "env_steps" in first:
        return f"{seeds}{first['env_steps']:,} env steps; {walls} s"
    collect = f"{first['demo_collection_s']:.0f} s" if np.isfinite(first["demo_collection_s"]) else "-"
    epochs = ", ".join(str(c["epochs"]) for c in costs)
    return (
        f"{seeds}{first['demo_episodes_kept']} of {first['demo_episodes']} demos ({first['demo_samples']:,} "
        f"samples, {collect} to collect); {epochs} epochs; {walls} s"
    )


def seeds_cell(stat: dict[str, float]) -> str:
    return ", ".join(f"{v:.2f}" for v in stat.values()) if len(stat) > 1 else "-"


def expert_ratio(agents: dict, agent: str, expert: str = EXPERT) -> str:
    """The agent's town-grid success over the expert's (the issue's goal for the imitation agents: >= 0.8)."""
    if expert not in agents or agent == expert:
        return "-"
    base = agents[expert]["town_grid"]["success"]["mean"]
    return f"{agents[agent]['town_grid']['success']['mean'] / base:.2f}" if base > 0 else "-"


def markdown(summary: dict) -> str:
    lines = [
        f"suite run {summary['suite_run']}",
        "",
        "| agent | success, town-grid | per training seed | x astar | completion time s, town-grid | "
        "success, held-out | completion time s, held-out | training (wall: the run's elapsed time) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for agent, row in summary["agents"].items():
        grid, held = row["town_grid"], row["held_out"]
        lines.append(
            f"| {agent} | {cell(grid['success'])} | {seeds_cell(grid['success_per_seed'])} | "
            f"{expert_ratio(summary['agents'], agent)} | {cell(grid['completion_time_s'])} | {cell(held['success'])} | "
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


def run_to_the_end(command: list[str]) -> int:
    """``command``'s exit code. A SIGTERM or Ctrl-C of this process stops the suite first (SIGTERM to it: its own
    graceful stop, resumable), so no suite goes on running after the bench that started it."""
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    child = subprocess.Popen(command)
    try:
        return child.wait()
    except BaseException:
        child.terminate()
        child.wait()
        raise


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
        code = run_to_the_end([*command, "--report-dir", str(out / "report")])
        print(f"run-suite {args.suite}: exit {code} after {time.perf_counter() - started:.0f} s", file=sys.stderr)
        if code != 0:
            return code
    summary = summarize(uri, load_suite(args.suite).name)
    print(json.dumps(summary) if args.json else markdown(summary))  # --json: one object, one line
    return 0


if __name__ == "__main__":
    sys.exit(main())
