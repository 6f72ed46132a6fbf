"""The learning ladder: train an agent on each rung, from a straight road to town-grid with traffic, and judge it
on the same rung's held-out seeds, so the first rung that fails is where to look.

Each rung trains ppo-gnn for ``--steps`` env steps (in this process: ``--envs`` envs in lockstep, ``--rollout``
steps each per update) and evaluates the deterministic policy on ``--episodes`` seeded episodes of the same
scenario (seeds 10000+, never trained on). It prints success, the termination counts and the wall time per
rung; ``--json`` prints one object per rung. ``--agent-params`` overrides PPOConfig fields (JSON).

``--learner`` picks who trains: ``ppo-gnn`` (ours), ``sb3`` (Stable-Baselines3 PPO with its own
``MultiInputPolicy`` over the graph-flattened observation, the anchor of the project's brief) or ``sb3-ours``
(SB3 PPO with ppo-gnn's network, bench/sb3_extractor.py). The SB3 learners run the same envs, seeds, rollout
shape, minibatch and epochs (from PPOConfig and ``--agent-params``), and are judged on the same episodes.

Usage: python bench/ladder.py [--rungs straight,one-turn,t-junction,empty-grid,grid] [--steps 20000]
                              [--learner ppo-gnn|sb3|sb3-ours] [--json]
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
from urbanexp.envs import FlattenGraph, ScenarioSpec, make_env  # noqa: E402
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


def climb(
    rung: str, steps: int, envs: int, rollout: int, episodes: int, params: dict, seed: int, learner: str = "ppo-gnn"
) -> dict:
    spec = RUNGS[rung]
    if learner != "ppo-gnn":
        return climb_sb3(rung, steps, envs, rollout, episodes, params, seed, learner)
    batch = [make_env(spec) for _ in range(envs)]
    agent = build_agent(AgentSpec("ppo-gnn", params), batch[0].observation_space, batch[0].action_space, seed=seed)
    agent.plan_training(steps)  # what a learning-rate schedule runs over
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
    outcomes = [(e.termination, e.metrics["route_completion"]) for e in judged]
    return _result(rung, "ppo-gnn", done, train_s, outcomes, curve[-1][1] if curve else None)


def _result(rung, learner, steps, train_s, outcomes, train_success_last) -> dict:
    return {
        "rung": rung,
        "learner": learner,
        "steps": steps,
        "train_s": round(train_s, 1),
        "steps_per_s": round(steps / train_s, 1),
        "success": float(np.mean([t == "success" for t, _ in outcomes])),
        "route_completion": float(np.mean([c for _, c in outcomes])),
        "terminations": dict(Counter(t for t, _ in outcomes)),
        "train_success_last": train_success_last,
    }


def climb_sb3(rung, steps, envs, rollout, episodes, params, seed, learner) -> dict:
    from sb3_extractor import sb3_policy_kwargs, sb3_ppo_kwargs  # bench/, beside this script
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from urbanexp.agents.ppo_gnn import PPOConfig
    from urbanexp.platform.config import from_dict

    config = from_dict(PPOConfig, params, "agent-params")
    spec = RUNGS[rung]
    venv = DummyVecEnv([lambda: FlattenGraph(make_env(spec)) for _ in range(envs)])
    venv.seed(seed)
    kwargs = sb3_ppo_kwargs(config)
    policy_kwargs = sb3_policy_kwargs(config) if learner == "sb3-ours" else {}
    model = PPO(
        "MultiInputPolicy", venv, n_steps=rollout, seed=seed, device="cpu", policy_kwargs=policy_kwargs, **kwargs
    )
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    train_s = time.perf_counter() - start
    env = FlattenGraph(make_env(spec))
    outcomes = []
    for episode_seed in range(EVAL_SEED, EVAL_SEED + episodes):
        obs, _ = env.reset(seed=episode_seed)
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                outcomes.append((info["termination"], info["episode_metrics"]["route_completion"]))
                break
    return _result(rung, learner, model.num_timesteps, train_s, outcomes, None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rungs", default=",".join(RUNGS))
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--envs", type=int, default=4)
    parser.add_argument("--rollout", type=int, default=128)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--agent-params", default="{}", help="PPOConfig overrides as JSON")
    parser.add_argument("--learner", default="ppo-gnn", choices=("ppo-gnn", "sb3", "sb3-ours"))
    parser.add_argument("--threads", type=int, default=0, help="torch threads (default: every core)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(args.threads or max(1, os.cpu_count() or 1))
    for rung in args.rungs.split(","):
        params = json.loads(args.agent_params)
        result = climb(rung, args.steps, args.envs, args.rollout, args.episodes, params, args.seed, args.learner)
        if args.json:
            print(json.dumps(result), flush=True)
        else:
            print(
                f"{rung:>11} ({args.learner}): success {result['success']:.2f} over {args.episodes} held-out episodes "
                f"(route {result['route_completion']:.2f}; {result['terminations']}) after {result['steps']} steps "
                f"in {result['train_s']:.0f} s ({result['steps_per_s']:.0f} steps/s)",
                flush=True,
            )


if __name__ == "__main__":
    main()
