"""bench/sim_speed.py and bench/sim_equivalence.py at their smallest: the JSON object on the last line has every
figure the docs quote."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[3]


def test_sim_speed_json_shape():
    command = [
        sys.executable,
        str(REPO_ROOT / "bench" / "sim_speed.py"),
        *("--steps", "4", "--vehicles", "10", "--repeats", "1", "--worker-steps", "3", "--worker-envs", "2"),
        *("--worker-repeats", "1", "--json"),
    ]
    done = subprocess.run(
        command, capture_output=True, text=True, timeout=300, env={**os.environ, "SDL_VIDEODRIVER": "offscreen"}
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    for key in ("fast_steps_per_s", "stock_steps_per_s", "vector_steps_per_s", "worker_steps_per_s"):
        assert result[key] > 0, key
    assert result["vector_ratio"] == result["vector_steps_per_s"] / result["fast_steps_per_s"]
    assert result["kernel_ratio"] == result["vector_steps_per_s"] / result["vector-numpy_steps_per_s"]
    row = result["worker"]["2"]
    assert row["torch_steps_per_s"] > 0 and row["astar_steps_per_s"] > 0
    assert row["onnx_steps_per_s"] == result["worker_steps_per_s"]
    assert row["vector_onnx_steps_per_s"] == result["vector_worker_steps_per_s"] > 0
    assert row["vector_onnx_numpy_steps_per_s"] == result["vector_numpy_worker_steps_per_s"] > 0


def test_sim_equivalence_json_shape():
    """bench/sim_equivalence.py --json at a few steps: every case reported, identical, the object on the last line."""
    command = [sys.executable, str(REPO_ROOT / "bench" / "sim_equivalence.py"), "--steps", "3", "--json"]
    done = subprocess.run(
        command, capture_output=True, text=True, timeout=300, env={**os.environ, "SDL_VIDEODRIVER": "offscreen"}
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["identical"] is True and result["steps"] == 3 and len(result["cases"]) == 7
    for name, case in result["cases"].items():
        assert case["identical"] and case["steps"] == 3 and case["vehicles_compared"] > 0, name
