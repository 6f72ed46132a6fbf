"""What capping oneDNN's instruction set costs: ppo-gnn's learner update and acting, with oneDNN free and at AVX2.

    python bench/onednn_isa.py [--samples 1024] [--repeats 3] [--threads 2] [--json]

On a CPU with AVX-512, oneDNN's convolution kernels round differently from its AVX2 kernels, and a ppo-gnn
training run follows another trajectory (docs/learning.md, "What moved quick's headline"); with
``ONEDNN_MAX_CPU_ISA=AVX2`` it computes as an AVX2 machine does. This bench times, in a fresh process per
setting (oneDNN reads the variable once), one PPO update of ``--samples`` samples (10 epochs of 64, on
``--threads`` torch threads: the driver's learner takes torch's default, one per core, 2 here) and one
batch-of-2 decision, best of ``--repeats``, and prints the installation
fingerprint's compute digest of each, so the two settings are seen to compute differently.
``--json`` prints one JSON object on its last line.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = {"free": "ALL", "avx2": "AVX2"}  # ALL: oneDNN unrestricted (urbanexp caps it at AVX2 by default)

WORKER = """
import json, os, sys, time
os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
import numpy as np, torch
torch.set_num_threads(int(sys.argv[3]))
from urbanexp.agents import AgentSpec, build_agent
from urbanexp.envs import make_env
from urbanexp.pipelines.rollout import RolloutLoop, collect
from urbanexp.pipelines.fingerprint import installation_fingerprint
from urbanexp.platform.seeding import endless_seeds
samples, repeats = int(sys.argv[1]), int(sys.argv[2])
envs = [make_env("town-grid") for _ in range(2)]
agent = build_agent(AgentSpec("ppo-gnn", {"use_aux": False}), envs[0].observation_space, envs[0].action_space, seed=0)
loop = RolloutLoop(envs, agent, endless_seeds(0))
rollout, _ = collect(loop, samples // 2)
batch = rollout.last_observations
learn, act = [], []
for _ in range(repeats):
    t = time.perf_counter(); agent.learn(rollout); learn.append(time.perf_counter() - t)
    t = time.perf_counter()
    for _ in range(50):
        agent.act(batch, deterministic=False)
    act.append((time.perf_counter() - t) / 50)
print(json.dumps({"learn_s": min(learn), "act_ms": 1e3 * min(act),
                  "compute": installation_fingerprint()["urbanexp.fingerprint.compute"]}))
"""


def measure(isa: str, samples: int, repeats: int, threads: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "ONEDNN_MAX_CPU_ISA": isa}
    done = subprocess.run(
        [sys.executable, "-c", WORKER, str(samples), str(repeats), str(threads)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1024)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    results = {name: measure(isa, args.samples, args.repeats, args.threads) for name, isa in SETTINGS.items()}
    summary = {
        "learn_s_free": round(results["free"]["learn_s"], 3),
        "learn_s_avx2": round(results["avx2"]["learn_s"], 3),
        "learn_ratio_avx2_over_free": round(results["avx2"]["learn_s"] / results["free"]["learn_s"], 3),
        "act_ms_free": round(results["free"]["act_ms"], 3),
        "act_ms_avx2": round(results["avx2"]["act_ms"], 3),
        "compute_free": results["free"]["compute"],
        "compute_avx2": results["avx2"]["compute"],
        "samples": args.samples,
        "threads": args.threads,
    }
    if not args.json:
        for key, value in summary.items():
            print(f"{key:28s} {value}")
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
