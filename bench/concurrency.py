"""Concurrent jobs on a Ray cluster: one suite of two independent training jobs and their evaluations, run one
job at a time and then with both at once, on one `ray start --head` cluster joined with --address.

    python bench/concurrency.py [--cpus 2] [--steps 6144] [--episodes 8] [--json]

Prints both wall times, their ratio (the goal: <= 0.6), whether every metric but the wall-clock speeds and
every episode record are the same in both runs, and the plan's estimate for each (``run-suite --plan``'s
model, suites/schedule_model.py) beside the measurement. ``--json`` prints one JSON object on the last line.

The cluster is one machine's: it measures the scheduler's model of concurrency, not a cluster's network.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from urbanexp.suites.plan import plan_schedule  # noqa: E402
from urbanexp.suites.suite import load_suite  # noqa: E402

# Two ppo-gnn jobs of one worker (2 envs) each on quick's distribution, so the plan's measured speeds apply.
SUITE = """
name: concurrency-bench
workers: 1
envs_per_worker: 2
scenario: {{name: town-grid, params: {{duration: 60.0, traffic_density: 1.5}}}}
jobs:
  - {{name: train-a, kind: train, agent: {{name: ppo-gnn}}, total_steps: {steps}, rollout_steps: 256}}
  - {{name: train-b, kind: train, agent: {{name: ppo-gnn}}, total_steps: {steps}, rollout_steps: 256, seed: 1}}
  - {{name: eval-a, kind: evaluate, policy_from: train-a, episodes: {episodes}}}
  - {{name: eval-b, kind: evaluate, policy_from: train-b, episodes: {episodes}}}
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run(folder: Path, address: str, suite: Path, max_concurrent: int) -> float:
    uri = f"sqlite:///{folder / 'mlflow.db'}"
    command = [sys.executable, "-m", "urbanexp.cli", "run-suite", str(suite), "--tracking-uri", uri, "--no-report"]
    command += ["--address", address, "--max-concurrent", str(max_concurrent)]
    folder.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "SDL_VIDEODRIVER": "offscreen"}
    start = time.perf_counter()
    with (folder / "driver.log").open("w") as log:
        subprocess.run(command, cwd=folder, env=env, stdout=log, stderr=subprocess.STDOUT, check=True)
    return time.perf_counter() - start


def outcome(folder: Path) -> dict:
    """Per job: every metric's history but the wall-clock speeds, and the episode records of evaluations, as JSON."""
    import mlflow
    import pandas as pd

    uri = f"sqlite:///{folder / 'mlflow.db'}"
    client = mlflow.tracking.MlflowClient(uri)
    experiment = client.get_experiment_by_name("urbanexp")
    out = {}
    for run in client.search_runs([experiment.experiment_id], "tags.`urbanexp.kind` != 'suite'"):
        name = run.data.tags["urbanexp.job"]
        history = {
            k: [(m.step, m.value) for m in sorted(client.get_metric_history(run.info.run_id, k), key=lambda m: m.step)]
            for k in run.data.metrics
            if not k.startswith("perf/")
        }
        if run.data.tags["urbanexp.kind"] == "evaluate":
            path = client.download_artifacts(run.info.run_id, "episodes.parquet", str(folder / name))
            history["episodes"] = pd.read_parquet(path).drop(columns=["suite_run_id"]).to_json()
        out[name] = json.dumps(history, sort_keys=True)  # as text: a NaN (a KPI without its event) equals itself
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cpus", type=int, default=2, help="CPUs the local cluster declares")
    parser.add_argument("--steps", type=int, default=6144, help="env steps of each training job")
    parser.add_argument("--episodes", type=int, default=8, help="evaluation episodes of each policy")
    parser.add_argument("--dir", type=Path, default=None, help="keep both stores here (default: a temporary folder)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="urbanexp-concurrency-") as tmp:
        root = args.dir or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        suite = root / "suite.yaml"
        suite.write_text(SUITE.format(steps=args.steps, episodes=args.episodes))
        port = free_port()
        ray = [str(Path(sys.executable).parent / "ray")]  # the venv's `ray` command
        start = [*ray, "start", "--head", "--port", str(port), "--num-cpus", str(args.cpus)]
        start += ["--include-dashboard", "false", "--node-ip-address", "127.0.0.1"]
        subprocess.run(start, check=True, capture_output=True)
        try:
            address = f"127.0.0.1:{port}"
            serial = run(root / "one", address, suite, 1)
            concurrent = run(root / "all", address, suite, 0)
            print(f"one at a time {serial:.1f} s, both at once {concurrent:.1f} s", flush=True)
        finally:
            subprocess.run([*ray, "stop", "--force"], capture_output=True)
        one, every = outcome(root / "one"), outcome(root / "all")
        same = one == every
        differ = sorted(job for job in one if one[job] != every.get(job))
        planned = plan_schedule(list(load_suite(str(suite)).jobs), args.cpus).seconds
    result = {
        "cpus": args.cpus,
        "steps_per_job": args.steps,
        "one_at_a_time_s": round(serial, 1),
        "concurrent_s": round(concurrent, 1),
        "ratio": round(concurrent / serial, 3),
        "same_metrics_and_records": same,
        "differ": differ,
        "planned_concurrent_s": round(planned, 1),
        "measured_over_planned": round(concurrent / planned, 3),
    }
    print(
        f"two training jobs and their evaluations on a {args.cpus}-CPU local cluster: one at a time {serial:.0f} s, "
        f"both at once {concurrent:.0f} s ({concurrent / serial:.2f}x); the same metrics and records: {same}; "
        f"planned {planned:.0f} s (measured / planned {concurrent / planned:.2f})"
    )
    if args.json:
        print(json.dumps(result))
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
