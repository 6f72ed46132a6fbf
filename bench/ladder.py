"""The learning ladder: train an agent on each rung, from a straight road to town-grid with traffic, and judge it
on the same rung's held-out seeds, so the first rung that fails is where to look.

Each rung trains ppo-gnn for ``--steps`` env steps (in this process: ``--envs`` envs in lockstep, ``--rollout``
steps each per update) and evaluates the deterministic policy on ``--episodes`` seeded episodes of the same
scenario (seeds 10000+, never trained on). It prints success, the termination counts and the wall time per
rung; ``--json`` prints one object per rung. ``--agent-params`` overrides PPOConfig fields (JSON).

Usage: python bench/ladder.py [--rungs straight,one-turn,t-junction,empty-grid,grid] [--steps 20000] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections import Counter

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from urbanexp.agents import AgentSpec, build_agent  # noqa: E402
from urbanexp.envs import ScenarioSpec, make_env  # noqa: E402
from urbanexp.pipelines.rollout import RolloutLoop, collect, run_episodes  # noqa: E402
from urbanexp.platform.seeding import endless_seeds  # noqa: E402

EMPTY = {"traffic_density": 0.0}
RUNGS = {
    "straight": ScenarioSpec("straight-road", {}),
    "one-turn": ScenarioSpec("t-junction", {**EMPTY, "min_route_turns": 1}),
    "t-junction": ScenarioSpec("t-junction", {}),
    "empty-grid": ScenarioSpec("town-grid", {**EMPTY, "duration": 60.0}),
    "grid": ScenarioSpec("town-grid", {"traffic_density": 1.5, "duration": 60.0}),
}
EVAL_SEED = 10_000


def climb(rung: str, steps: int, envs: int, rollout: int, episodes: int, params: dict, seed: int) -> dict:
    spec = RUNGS[rung]
    batch = [make_env(spec) for _ in range(envs)]
    agent = build_agent(AgentSpec("ppo-gnn", params), batch[0].observation_space, batch[0].action_space, seed=seed)
    loop = RolloutLoop(batch, agent, endless_seeds(seed))
    start, done, curve = time.perf_counter(), 0, []
    while done < steps:
        data, finished = collect(loop, rollout)
        agent.learn(data)
        done += data.steps
        if finished:
            curve.append((done, float(np.mean([e.metrics["success"] for e in finished]))))
    train_s = time.perf_counter() - start
    judged = run_episodes(RolloutLoop(batch, agent, iter(range(EVAL_SEED, EVAL_SEED + episodes))), deterministic=True)
    ends = Counter(e.termination for e in judged)
    return {
        "rung": rung,
        "steps": done,
        "train_s": round(train_s, 1),
        "steps_per_s": round(done / train_s, 1),
        "success": float(np.mean([e.metrics["success"] for e in judged])),
        "route_completion": float(np.mean([e.metrics["route_completion"] for e in judged])),
        "terminations": dict(ends),
        "train_success_last": curve[-1][1] if curve else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rungs", default=",".join(RUNGS))
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--envs", type=int, default=4)
    parser.add_argument("--rollout", type=int, default=128)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--agent-params", default="{}", help="PPOConfig overrides as JSON")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(max(1, os.cpu_count() or 1))
    for rung in args.rungs.split(","):
        result = climb(
            rung, args.steps, args.envs, args.rollout, args.episodes, json.loads(args.agent_params), args.seed
        )
        if args.json:
            print(json.dumps(result), flush=True)
        else:
            print(
                f"{rung:>11}: success {result['success']:.2f} over {args.episodes} held-out episodes "
                f"(route {result['route_completion']:.2f}; {result['terminations']}) after {result['steps']} steps "
                f"in {result['train_s']:.0f} s ({result['steps_per_s']:.0f} steps/s)",
                flush=True,
            )


if __name__ == "__main__":
    main()
