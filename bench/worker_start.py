"""How long a fresh process takes to become a rollout worker: import, build an env and a ppo-gnn agent, act once.

Each sample is a new Python process, as a Ray actor or task worker is. ``lazy`` is the agent as shipped (Adam
is built on first use, so acting never builds it); ``eager`` also builds the optimizer, as every agent did
before, which imports torch._dynamo. The two alternate, so a slow moment of the machine hits both alike.

    python bench/worker_start.py --json      # {"lazy_s": ..., "eager_s": ..., "ratio": ..., "samples": ...}
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

CHILD = """
import time
start = time.perf_counter()
from urbanexp.pipelines import workers  # what a RolloutWorker's process imports
from urbanexp.agents import AgentSpec, build_agent
from urbanexp.agents.base import stack_observations
from urbanexp.envs import ScenarioSpec, make_env
env = make_env(ScenarioSpec("town-grid", {}))
agent = build_agent(AgentSpec("ppo-gnn"), env.observation_space, env.action_space, seed=0)
if EAGER:
    agent.optimizer
obs, info = env.reset(seed=0)
agent.on_episode_start(0, info)
agent.act(stack_observations([obs]), deterministic=True)
print(time.perf_counter() - start)
"""


def sample(eager: bool) -> float:
    env = {**os.environ, "SDL_VIDEODRIVER": "offscreen"}
    out = subprocess.run(
        [sys.executable, "-c", f"EAGER = {eager}\n{CHILD}"], capture_output=True, text=True, check=True, env=env
    )
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=5, help="processes per variant (default 5)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    times: dict[str, list[float]] = {"lazy": [], "eager": []}
    for _ in range(args.samples):
        for name in times:
            times[name].append(sample(eager=name == "eager"))
    lazy, eager = statistics.median(times["lazy"]), statistics.median(times["eager"])
    result = {"lazy_s": round(lazy, 3), "eager_s": round(eager, 3), "ratio": round(eager / lazy, 2)}
    result["samples"] = args.samples
    if args.json:
        print(json.dumps(result))
    else:
        print(f"worker start, median of {args.samples} processes: lazy optimizer {lazy:.2f} s, eager {eager:.2f} s")
        print(f"eager / lazy = {result['ratio']:.2f}")


if __name__ == "__main__":
    main()
