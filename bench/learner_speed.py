"""ppo-gnn's update on one and on two learner processes (PPOConfig.learner_processes), side by side.

One rollout of town-grid at the quick suite's traffic (1.5 vehicles/km, every sensor on; ``--envs`` envs x
``--rollout`` steps, 1,024 samples by default) is learned from by agents that start from the same seed and
differ only in ``learner_processes``; the updates alternate, ``--repeats`` times each, and the best time of
each is kept (the machine's other load only ever adds time). ``--json`` prints one object with
``one_process_s``, ``two_processes_s`` and ``ratio`` (one over two: above 1 is faster with two).

Usage: python bench/learner_speed.py [--envs 4] [--rollout 256] [--repeats 3] [--agent-params '{}'] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")

import torch  # noqa: E402

from urbanexp.agents import AgentSpec, build_agent  # noqa: E402
from urbanexp.envs import ScenarioSpec, make_env  # noqa: E402
from urbanexp.pipelines.rollout import RolloutLoop, collect  # noqa: E402

SCENARIO = ScenarioSpec("town-grid", {"traffic_density": 1.5, "duration": 60.0})
DEFAULTS = {"use_aux": False, "normalize_returns": False}  # quick's and town-ppo's ppo-gnn


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=4)
    parser.add_argument("--rollout", type=int, default=256, help="steps per env")
    parser.add_argument("--repeats", type=int, default=3, help="updates timed per setting (the best is kept)")
    parser.add_argument("--agent-params", default="{}", help="PPOConfig overrides as JSON, for both")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    params = {**DEFAULTS, **json.loads(args.agent_params)}
    torch.set_num_threads(min(2, os.cpu_count() or 1))
    envs = [make_env(SCENARIO) for _ in range(args.envs)]
    space, actions = envs[0].observation_space, envs[0].action_space
    actor = build_agent(AgentSpec("ppo-gnn", params), space, actions, seed=0)
    rollout, _ = collect(RolloutLoop(envs, actor, iter(range(10**6))), args.rollout)
    agents = {
        n: build_agent(AgentSpec("ppo-gnn", {**params, "learner_processes": n}), space, actions, seed=0) for n in (1, 2)
    }
    for agent in agents.values():
        agent.plan_training(10**9)
        agent.learn(rollout)  # warm-up: the optimizer's first build, the helper's start, the allocator
    best = {n: float("inf") for n in agents}
    for _ in range(args.repeats):
        for n, agent in agents.items():
            start = time.perf_counter()
            agent.learn(rollout)
            best[n] = min(best[n], time.perf_counter() - start)
    result = {
        "one_process_s": round(best[1], 3),
        "two_processes_s": round(best[2], 3),
        "ratio": round(best[1] / best[2], 2),
        "samples": rollout.steps,
        "threads_one_process": torch.get_num_threads(),
        "params": params,
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"one update of {rollout.steps} samples: one learner process ({result['threads_one_process']} threads) "
            f"{best[1]:.2f} s, two processes (one thread each) {best[2]:.2f} s; ratio {result['ratio']:.2f}"
        )


if __name__ == "__main__":
    main()
