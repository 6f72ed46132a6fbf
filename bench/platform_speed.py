"""Platform speed, measured side by side in one run (ratios against baselines in the same process).

1. town-grid env steps/s with all sensors beside stock highway-env intersection-v1;
2. the cost of each sensor wrapper [ms per step];
3. rollout steps/s with 1 and 2 Ray workers;
4. ppo-gnn training steps/s beside Stable-Baselines3 PPO on the same env, budget, hyperparameters and
   network: SB3's MultiInputPolicy with ppo-gnn's encoder as its features extractor and ppo-gnn's head
   sizes (bench/sb3_extractor.py); what still differs is printed with the result.

Usage: python bench/platform_speed.py [--steps 300] [--train-steps 1024] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")

import gymnasium as gym  # noqa: E402
import highway_env  # noqa: E402, F401  (registers intersection-v1)
import numpy as np  # noqa: E402
import torch  # noqa: E402
from sb3_extractor import DIFFERENCES, sb3_policy_kwargs, sb3_ppo_kwargs  # noqa: E402  (bench/)
from timing import env_steps_per_s  # noqa: E402  (bench/timing.py, beside this script)

from urbanexp.agents import AgentSpec, build_agent  # noqa: E402
from urbanexp.agents.ppo_gnn import PPOConfig  # noqa: E402
from urbanexp.envs import FlattenGraph, ScenarioSpec, make_env  # noqa: E402
from urbanexp.envs.episode.town_env import TownEnv  # noqa: E402
from urbanexp.envs.sensors.camera import CameraObservation  # noqa: E402
from urbanexp.pipelines.rollout import RolloutLoop, collect  # noqa: E402
from urbanexp.platform.seeding import endless_seeds  # noqa: E402

SCENARIO = ScenarioSpec("town-grid")


def sensor_costs(steps: int) -> dict[str, float]:
    """ms per step of each sensor's measure(scene) over the scenes of a short drive."""
    env = make_env(SCENARIO)
    wrappers = {}
    layer = env
    while isinstance(layer, gym.Wrapper):
        if hasattr(layer, "measure"):
            wrappers[layer.key] = layer
        layer = layer.env
    base: TownEnv = env.unwrapped
    base.reset(seed=1)
    totals = dict.fromkeys(wrappers, 0.0)
    for _ in range(steps):
        _, _, te, tr, _ = base.step(np.array([0.3, 0.0]))
        scene = base.scene()
        for key, wrapper in wrappers.items():
            if isinstance(wrapper, CameraObservation):
                wrapper.measure(scene)  # the first call per route builds its route mask: keep it out of the timing
            t = time.perf_counter()
            wrapper.measure(scene)
            totals[key] += time.perf_counter() - t
        if te or tr:
            base.reset()
    return {k: 1000.0 * v / steps for k, v in totals.items()}


def ray_rollout(workers: int, steps: int) -> float:
    import ray

    from urbanexp.pipelines.workers import RolloutWorker
    from urbanexp.platform.execution import WORKER_ENV

    ray.init(
        num_cpus=max(workers, 2), include_dashboard=False, logging_level="ERROR", runtime_env={"env_vars": WORKER_ENV}
    )
    try:
        actor = ray.remote(num_cpus=1)(RolloutWorker)
        pool = [actor.remote(SCENARIO, AgentSpec("ppo-gnn"), 1, i) for i in range(workers)]
        ray.get([w.sample.remote(None, 5) for w in pool])  # warm up: envs built, first episode started
        start = time.perf_counter()
        results = ray.get([w.sample.remote(None, steps) for w in pool])
        return sum(r[0].steps for r in results) / (time.perf_counter() - start)
    finally:
        ray.shutdown()


def ppo_training(steps: int) -> tuple[float, float]:
    """Training steps/s (collect + update) of ppo-gnn and of SB3 PPO with ppo-gnn's network, one env each, on
    the CPU, with the same budget, rollout length and PPO hyperparameters."""
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    n_steps = 256
    iterations = max(1, steps // n_steps)
    steps = iterations * n_steps  # whole rollouts on both sides: SB3 would round a partial one up
    config = PPOConfig(device="cpu")
    env = make_env(SCENARIO)
    spec = AgentSpec("ppo-gnn", {"device": config.device})
    agent = build_agent(spec, env.observation_space, env.action_space, seed=0)
    loop = RolloutLoop([env], agent, endless_seeds(0))
    start = time.perf_counter()
    for _ in range(iterations):
        rollout, _ = collect(loop, n_steps)
        agent.learn(rollout)
    ours = steps / (time.perf_counter() - start)

    sb3 = PPO(
        "MultiInputPolicy",
        FlattenGraph(make_env(SCENARIO)),
        n_steps=n_steps,
        policy_kwargs=sb3_policy_kwargs(config),
        **sb3_ppo_kwargs(config),
        seed=0,
        device="cpu",
        verbose=0,
    )
    start = time.perf_counter()
    sb3.learn(total_timesteps=steps)
    theirs = steps / (time.perf_counter() - start)
    return ours, theirs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300, help="env steps per env measurement")
    parser.add_argument(
        "--train-steps", type=int, default=1024, help="training budget for each PPO (whole 256-step rollouts)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    args = parser.parse_args()

    results: dict[str, float] = {}
    ours = env_steps_per_s(make_env(SCENARIO), args.steps)
    stock = env_steps_per_s(gym.make("intersection-v1"), max(args.steps // 5, 20))
    results.update(
        {
            "town_grid_steps_per_s": ours,
            "intersection_v1_steps_per_s": stock,
            "town_grid_sim_s_per_s": ours / 5.0,
            "intersection_v1_sim_s_per_s": stock / 1.0,
        }
    )
    results.update({f"sensor_ms_{k}": v for k, v in sensor_costs(min(args.steps, 200)).items()})
    one, two = ray_rollout(1, args.steps), ray_rollout(2, args.steps)
    results.update({"ray_1_worker_steps_per_s": one, "ray_2_workers_steps_per_s": two})
    ppo, sb3 = ppo_training(args.train_steps)
    results.update({"ppo_gnn_train_steps_per_s": ppo, "sb3_ppo_train_steps_per_s": sb3})

    if args.json:
        print(json.dumps({**results, "sb3_ppo_differences": list(DIFFERENCES)}, indent=2))
        return
    print(
        f"env steps/s      town-grid (all sensors, 5 Hz)  {ours:8.1f}   intersection-v1 (stock, 1 Hz)  {stock:8.1f}"
        f"   ratio {ours / stock:5.2f}"
    )
    print(
        f"simulated s/s    town-grid                      {ours / 5:8.1f}   intersection-v1                {stock:8.1f}"
        f"   ratio {ours / 5 / stock:5.2f}"
    )
    for key in ("lidar", "camera", "telemetry", "graph"):
        print(f"sensor {key:<10}{results[f'sensor_ms_{key}']:8.2f} ms/step")
    print(f"ray rollout      1 worker {one:8.1f} steps/s   2 workers {two:8.1f} steps/s   ratio {two / one:5.2f}")
    print(
        f"ppo training     ppo-gnn {ppo:8.1f} steps/s   SB3 PPO, ppo-gnn's network {sb3:8.1f} steps/s"
        f"   ratio {ppo / sb3:5.2f}"
    )
    print("                 same network, hyperparameters and budget; still different:")
    for line in DIFFERENCES:
        print(f"                 - {line}")


if __name__ == "__main__":
    main()
