"""bench/sim_speed.py at its smallest: the JSON object on its last line has every figure the docs quote."""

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
        *("--steps", "4", "--vehicles", "10", "--worker-steps", "3", "--worker-envs", "2", "--json"),
    ]
    done = subprocess.run(
        command, capture_output=True, text=True, timeout=300, env={**os.environ, "SDL_VIDEODRIVER": "offscreen"}
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    for key in ("fast_steps_per_s", "stock_steps_per_s", "worker_steps_per_s"):
        assert result[key] > 0, key
    assert result["vector_steps_per_s"] is None  # no vector core yet: the bench says so rather than a number
    row = result["worker"]["2"]
    assert row["torch_steps_per_s"] > 0 and row["astar_steps_per_s"] > 0
    assert row["onnx_steps_per_s"] == result["worker_steps_per_s"]
