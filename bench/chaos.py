"""Chaos: SIGKILL the driver of a small suite at random moments, rerun it until it finishes, check nothing was lost.

    python bench/chaos.py --kills 10 [--seed 0] [--min-delay 1] [--max-delay 20] [--dir DIR]
    python bench/chaos.py --target server --kills 5 [--server-wait 10]

With ``--target server`` the store is a real ``mlflow server`` on a loopback port (its sqlite backend and
artifacts in the folder) and each kill is the server's (SIGKILL, the driver left running): the driver must stop
by itself, with exit code 1 and one line naming the server, within the requests' bound plus ``--server-wait``
(the driver's URBANEXP_SERVER_WAIT_S) plus a minute; the server is then started again for the next round.

Each round starts ``urbanexp run-suite`` on the same sqlite store and kills it (SIGKILL, the driver only:
its Ray has to go by itself) a delay drawn uniformly from [min-delay, max-delay] seconds after the driver's
first line (so that slow imports on a loaded machine do not eat the delay); after the
kills the suite is rerun until it exits 0. Then it checks, and prints as one JSON object:

- every job of the suite (two training jobs, which run at once, and their evaluations) finished exactly once
  (one FINISHED nested run per job id);
- every metric history of the finished runs strictly increasing in step, with no gap over one checkpoint
  interval, and ending at the job's budget;
- no run left RUNNING;
- no process left of any local Ray the killed drivers started (``urbanexp/platform/reaper.py``).

Exits 1 when a check fails. A run that finishes before its kill ends the kills early (``kills`` says how
many landed).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from urbanexp.pipelines.train import CHECKPOINT_SHARE  # noqa: E402
from urbanexp.platform import reaper  # noqa: E402
from urbanexp.suites.suite import load_suite  # noqa: E402

# Two training jobs of one worker each, in flight at once on a 2-CPU Ray (iterations of 10 steps, a checkpoint
# every tenth of them), then one evaluation episode of each policy.
SUITE = """
name: chaos
workers: 1
scenario: {{name: straight-road}}
jobs:
  - name: train
    kind: train
    agent: {{name: ppo-gnn, params: {{epochs: 1}}}}
    total_steps: {steps}
    rollout_steps: 10
  - name: train-b
    kind: train
    agent: {{name: ppo-gnn, params: {{epochs: 1}}}}
    total_steps: {steps}
    rollout_steps: 10
    seed: 1
  - {{name: eval, kind: evaluate, policy_from: train, episodes: 1}}
  - {{name: eval-b, kind: evaluate, policy_from: train-b, episodes: 1}}
"""

EPISODE_METRICS = ("charts/episode", "charts/success", "charts/route", "charts/curriculum")


def driver(folder: Path, log, uri: str, server_wait: float) -> subprocess.Popen:
    command = [sys.executable, "-m", "urbanexp.cli", "run-suite", str(folder / "suite.yaml")]
    command += ["--tracking-uri", uri, "--report-dir", str(folder / "report")]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "SDL_VIDEODRIVER": "offscreen"}
    env["URBANEXP_SERVER_WAIT_S"] = str(server_wait)
    return subprocess.Popen(command, cwd=folder, env=env, stdout=log, stderr=subprocess.STDOUT)


def start_server(folder: Path, port: int) -> subprocess.Popen:
    """A real MLflow tracking server on 127.0.0.1:``port`` over the folder's sqlite store, once it answers."""
    import urllib.request

    server = subprocess.Popen(
        [Path(sys.executable).parent / "mlflow", "server", "--host", "127.0.0.1", "--port", str(port),
         "--workers", "1", "--backend-store-uri", f"sqlite:///{folder / 'server.db'}",
         "--artifacts-destination", (folder / "artifacts").as_uri(), "--serve-artifacts"],
        stdout=(folder / "server.log").open("a"), stderr=subprocess.STDOUT, start_new_session=True,
        env={**os.environ, "MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false"},  # no job runner (docs/cluster.md)
    )  # fmt: skip
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=2) as answer:
                if answer.status == 200:
                    return server
        except OSError:
            time.sleep(0.5)
    raise SystemExit(f"mlflow server did not start; see {folder / 'server.log'}")


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def left_behind(tokens: set[str]) -> list[int]:
    """Processes still alive of the local Rays the drivers with ``tokens`` started."""
    sessions = []
    for owner in reaper.RAY_SESSIONS.glob(f"session_*/{reaper.OWNER_FILE}"):
        try:
            if owner.read_text().strip() in tokens:
                sessions.append(str(owner.parent))
        except OSError:
            continue
    marked = {pid for pid, token in reaper.marked_processes().items() if token in tokens}
    return sorted(pid for pid in marked | reaper.holding_files_in(sessions) if _running(pid))


def _read_from(path: Path, offset: int) -> str:
    with open(path, "rb") as f:
        f.seek(offset)
        return f.read().decode(errors="replace")


def _running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def most_at_once(runs) -> int:
    """The most of ``runs`` (finished or cut short by a kill) that were running at one moment."""
    edges = sorted(
        [(r.info.start_time, 1) for r in runs] + [(r.info.end_time or r.info.start_time, -1) for r in runs],
        key=lambda e: (e[0], e[1]),
    )
    live = best = 0
    for _, change in edges:
        live += change
        best = max(best, live)
    return best


def check_store(uri: str, suite) -> dict:
    """The store's checks: jobs finished once, histories whole, nothing RUNNING."""
    from mlflow.tracking import MlflowClient

    client = MlflowClient(uri)
    experiment = client.get_experiment_by_name("urbanexp")
    runs = client.search_runs([experiment.experiment_id], max_results=1000)
    finished: dict[str, int] = {}
    for r in runs:
        if r.info.status == "FINISHED" and "urbanexp.job_id" in r.data.tags:
            finished[r.data.tags["urbanexp.job_id"]] = finished.get(r.data.tags["urbanexp.job_id"], 0) + 1
    problems, max_gap, histories = [], 0, 0
    for job in suite.jobs:
        if finished.get(job.job_id, 0) != 1:
            problems.append(f"job {job.name} finished {finished.get(job.job_id, 0)} times")
    for r in runs:
        if r.info.status != "FINISHED" or r.data.tags.get("urbanexp.kind") != "train":
            continue
        job = next(j for j in suite.jobs if j.job_id == r.data.tags["urbanexp.job_id"])
        per_iteration = job.rollout_steps * job.workers * job.envs_per_worker
        interval = max(1, round(job.iterations * CHECKPOINT_SHARE)) * per_iteration
        iterations = [m.step for m in client.get_metric_history(r.info.run_id, "charts/iteration")]
        for key in r.data.metrics:
            steps = [m.step for m in client.get_metric_history(r.info.run_id, key)]
            histories += 1
            gaps = [b - a for a, b in zip([0, *steps], steps, strict=False)]
            if any(g <= 0 for g in gaps) or not set(steps) <= set(iterations):
                problems.append(f"{job.name} {key}: steps not strictly increasing on the iterations: {steps}")
            if key.startswith(EPISODE_METRICS):  # logged only in iterations where an episode ended
                continue
            max_gap = max(max_gap, *gaps)
            if max(gaps) > interval or steps[-1] != job.iterations * per_iteration:
                problems.append(f"{job.name} {key}: a gap over one checkpoint interval or short of the budget: {steps}")
    running = [r.info.run_name for r in runs if r.info.status == "RUNNING"]
    if running:
        problems.append(f"runs left RUNNING: {running}")
    statuses: dict[str, int] = {}
    for r in runs:
        statuses[r.info.status] = statuses.get(r.info.status, 0) + 1
    return {
        "problems": problems,
        "train_runs_at_once": most_at_once([r for r in runs if r.data.tags.get("urbanexp.kind") == "train"]),
        "runs": statuses,
        "metric_histories": histories,
        "max_step_gap": max_gap,
        "checkpoint_interval_steps": interval if histories else None,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--min-delay", type=float, default=1.0, help="seconds after the driver's first line, at least")
    parser.add_argument("--max-delay", type=float, default=20.0, help="seconds after the driver's first line, at most")
    parser.add_argument(
        "--steps", type=int, default=None, help="the training job's budget [env steps]; default 100 per kill, >= 200"
    )
    parser.add_argument("--dir", type=Path, default=None, help="where the store goes (default: a temporary folder)")
    parser.add_argument("--target", choices=("driver", "server"), default="driver", help="what each kill kills")
    parser.add_argument(
        "--server-wait", type=float, default=10.0, help="the driver's wait for a dead server [s] (--target server)"
    )
    args = parser.parse_args(argv)
    folder = args.dir or Path(tempfile.mkdtemp(prefix="urbanexp-chaos-"))
    folder.mkdir(parents=True, exist_ok=True)
    steps = args.steps or max(200, 100 * args.kills)  # enough work that the kills land before it is done
    (folder / "suite.yaml").write_text(SUITE.format(steps=steps))
    suite = load_suite(str(folder / "suite.yaml"))
    rng = random.Random(args.seed)
    tokens: set[str] = set()
    kills, starts, delays, started = 0, 0, [], time.perf_counter()
    stops: list[dict] = []  # --target server: how each driver ended after its server was killed
    port = free_port() if args.target == "server" else None
    server = start_server(folder, port) if port else None
    uri = f"http://127.0.0.1:{port}" if port else f"sqlite:///{folder / 'mlflow.db'}"
    finished_early = False
    with open(folder / "drivers.log", "w") as log:
        while kills < args.kills:
            delay = rng.uniform(args.min_delay, args.max_delay)
            offset = (folder / "drivers.log").stat().st_size
            proc = driver(folder, log, uri, args.server_wait)
            starts += 1
            tokens.add(reaper.owner_token(proc.pid))
            while proc.poll() is None and "suite chaos:" not in _read_from(folder / "drivers.log", offset):
                time.sleep(0.05)  # the delay counts from the suite's first line: imports take what the machine gives
            try:
                proc.wait(timeout=delay)
                finished_early = proc.returncode == 0
                if finished_early:
                    break
            except subprocess.TimeoutExpired:
                if server is None:
                    os.kill(proc.pid, signal.SIGKILL)
                    proc.wait()
                else:  # the server dies; the driver must stop by itself
                    os.killpg(server.pid, signal.SIGKILL)
                    server.wait()
                    killed = time.monotonic()
                    try:
                        proc.wait(timeout=args.server_wait + 90)
                    except subprocess.TimeoutExpired:
                        proc.kill()
                        proc.wait()
                    last = _read_from(folder / "drivers.log", offset).strip().splitlines()[-1:]
                    stops.append(
                        {"exit_code": proc.returncode, "stop_s": round(time.monotonic() - killed, 1), "last": last}
                    )
                    server = start_server(folder, port)
                kills += 1
                delays.append(round(delay, 2))
        finals = []
        while not finished_early and len(finals) < 3:
            proc = driver(folder, log, uri, args.server_wait)
            starts += 1
            tokens.add(reaper.owner_token(proc.pid))
            finals.append(proc.wait())
            finished_early = finals[-1] == 0
    deadline = time.monotonic() + 20  # the reapers' time to finish
    while left_behind(tokens) and time.monotonic() < deadline:
        time.sleep(0.2)
    report = check_store(uri, suite) if finished_early else {"problems": ["the suite never finished"]}
    if server is not None:
        for stop in stops:
            one_line = stop["last"] and stop["last"][0].startswith(f"error: the tracking server {uri} stopped")
            if stop["exit_code"] != 1 or not one_line or stop["stop_s"] > args.server_wait + 60:
                report["problems"].append(f"a driver did not stop in one line within the bound: {stop}")
        os.killpg(server.pid, signal.SIGKILL)
        server.wait()
    leftovers = left_behind(tokens)
    if leftovers:
        report["problems"].append(f"Ray processes left: {leftovers}")
    log_text = (folder / "drivers.log").read_text(errors="replace")
    summary = {
        "kills": kills,
        "train_steps": steps,
        "kill_delays_s": delays,
        "driver_starts": starts,
        "resumed_training": log_text.count("resuming from step"),
        "stale_runs_marked_killed": log_text.count("left RUNNING by a killed driver"),
        "ray_processes_left": len(leftovers),
        "seconds": round(time.perf_counter() - started, 1),
        "store": uri,
        **({"server_kills": stops} if args.target == "server" else {}),
        **report,
        "ok": not report["problems"],
    }
    print(json.dumps(summary, indent=2))
    return 0 if summary["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
