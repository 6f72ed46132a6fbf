"""The chaos bench at its smallest: two SIGKILLs of the driver with two training jobs in flight, then the suite
finishes with nothing lost or doubled."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_two_kills_of_the_driver_lose_and_double_nothing(tmp_path):
    command = [sys.executable, str(REPO_ROOT / "bench" / "chaos.py"), "--kills", "2", "--seed", "1"]
    command += ["--steps", "200", "--min-delay", "2", "--max-delay", "8", "--dir", str(tmp_path)]
    result = subprocess.run(command, capture_output=True, text=True, timeout=600)
    summary = json.loads(result.stdout)
    assert result.returncode == 0 and summary["ok"], result.stdout + result.stderr
    assert summary["problems"] == [] and summary["ray_processes_left"] == 0
    assert summary["runs"].get("RUNNING", 0) == 0
    assert summary["train_runs_at_once"] == 2  # both training jobs were in flight together
