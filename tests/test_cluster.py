"""The cluster recipe of docs/cluster.md, run for real: a `ray start --head` cluster and an `mlflow server` with
proxied artifacts, both on free loopback ports, a suite run against both, and the report rebuilt from the server.

Both are stopped by PID (never `ray stop`, which would stop every Ray on the machine, other tests' too).
"""

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import pytest

BIN = Path(sys.executable).parent  # the venv's `ray` and `mlflow` scripts
# Clusters off (as Ray does on macOS): the head and the driver take 127.0.0.1 as their node address, so the test
# cluster listens on loopback only. A real cluster leaves this out (docs/cluster.md).
# MLFLOW_SERVER_ENABLE_JOB_EXECUTION=false: MLflow 3's server otherwise starts a job runner with seven huey consumer
# processes (for its GenAI scorers; urbanexp uses none), about 0.7 of a core together over their first 40 s here.
LOOPBACK_ENV = {
    "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0",
    "SDL_VIDEODRIVER": "offscreen",
    "MLFLOW_TRACKING_URI": "",
    "MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false",
}
SUITE = """
name: cluster
workers: 1
scenario: {name: straight-road}
jobs:
  - {name: train, kind: train, agent: {name: ppo-gnn, params: {epochs: 1}}, total_steps: 64, rollout_steps: 16}
  - {name: eval, kind: evaluate, policy_from: train, episodes: 1}
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(check, seconds: float, what: str, log: Path) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if check():
            return
        time.sleep(0.5)
    pytest.fail(f"{what} did not come up in {seconds:.0f} s; its log ends: {log.read_text()[-2000:]}")


def server_answers(url: str) -> bool:
    try:
        with urllib.request.urlopen(f"{url}/health", timeout=2) as response:
            return response.status == 200
    except OSError:
        return False


def stop(process: subprocess.Popen, seconds: float = 60.0) -> None:
    """SIGTERM to the process itself (`ray start --block` then drains and stops the processes it started), then
    SIGKILL to whatever of its process group is left."""
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(seconds)
        except subprocess.TimeoutExpired:
            pass
    try:
        os.killpg(process.pid, signal.SIGKILL)  # its own session (start_new_session): nothing of anyone else
    except ProcessLookupError:
        pass
    process.wait(10)


def processes_under(folder: Path) -> list[str]:
    """Command lines of the live processes that name ``folder`` (the cluster's temp dir, the server's store)."""
    found = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            text = cmdline.read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if str(folder) in text and (cmdline.parent / "stat").read_text().split(") ")[1][0] != "Z":
            found.append(text)
    return found


@pytest.fixture
def cluster(tmp_path):
    """(Ray address, tracking URI) of a Ray head and an MLflow server started for this test."""
    # A short root: Ray's unix sockets live under it, and a socket path may not exceed 107 characters.
    root = Path(tempfile.mkdtemp(prefix="ux-cluster-", dir="/tmp"))
    env = {**os.environ, **LOOPBACK_ENV}
    ray_port, mlflow_port = free_port(), free_port()
    head = subprocess.Popen(
        [BIN / "ray", "start", "--head", "--block", f"--port={ray_port}", "--node-ip-address=127.0.0.1",
         "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={root / 'ray'}"],
        stdout=(root / "ray.log").open("w"), stderr=subprocess.STDOUT, env=env, start_new_session=True,
    )  # fmt: skip
    server = subprocess.Popen(
        [BIN / "mlflow", "server", "--host", "127.0.0.1", "--port", str(mlflow_port), "--workers", "1",
         "--backend-store-uri", f"sqlite:///{root / 'mlflow.db'}",
         "--artifacts-destination", (root / "artifacts").as_uri(), "--serve-artifacts"],
        stdout=(root / "mlflow.log").open("w"), stderr=subprocess.STDOUT, env=env, start_new_session=True,
    )  # fmt: skip
    address, uri = f"127.0.0.1:{ray_port}", f"http://127.0.0.1:{mlflow_port}"
    try:
        wait_for(lambda: server_answers(uri), 180, "mlflow server", root / "mlflow.log")
        status = [BIN / "ray", "status", f"--address={address}"]
        ray_up = lambda: subprocess.run(status, env=env, capture_output=True).returncode == 0  # noqa: E731
        wait_for(ray_up, 120, "ray start --head", root / "ray.log")
        assert len(processes_under(root)) > 2  # the head's processes, found by its temp dir (so the check after works)
        yield address, uri, root
    finally:
        stop(head)
        stop(server)
    assert not processes_under(root), "processes of the test cluster survived its stop"
    shutil.rmtree(root, ignore_errors=True)


@pytest.mark.slow
def test_a_suite_runs_on_a_ray_cluster_against_a_tracking_server(cluster, tmp_path):
    address, uri, root = cluster
    (tmp_path / "suite.yaml").write_text(SUITE)
    env = {**os.environ, **LOOPBACK_ENV}
    run = subprocess.run(
        [sys.executable, "-m", "urbanexp.cli", "run-suite", "suite.yaml", "--address", address, "--tracking-uri", uri,
         "--no-report"],  # the report is built below, from the server
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-3000:]
    assert f"(MLflow UI: open {uri})" in " ".join(run.stderr.split())  # not `mlflow ui --backend-store-uri http…`
    assert not (tmp_path / "mlflow.db").exists() and not (tmp_path / "mlartifacts").exists()  # all on the server
    assert any((root / "artifacts").rglob("episodes.parquet"))  # proxied: the server wrote the artifacts
    report = subprocess.run(
        [sys.executable, "-m", "urbanexp.cli", "report", "cluster", "--tracking-uri", uri, "--out", "rebuilt"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert report.returncode == 0, report.stderr[-3000:]
    assert "eval" in (tmp_path / "rebuilt" / "index.html").read_text()
