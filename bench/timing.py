"""The timed drive both env benchmarks use: a seeded stream of gentle throttle and steering."""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np


def env_steps_per_s(env: gym.Env, steps: int, seed: int = 0) -> float:
    """Env steps per second over ``steps`` steps; the k-th episode ending resets with ``seed + k``.

    The actions come from ``seed`` alone, so two envs timed with the same ``steps`` and ``seed`` get the
    same action stream and the same episode seeds: on equivalent cores, the same simulated steps.
    """
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    episode = 0
    start = time.perf_counter()
    for _ in range(steps):
        action = np.array([rng.uniform(0.0, 0.5), rng.uniform(-0.05, 0.05)], dtype=np.float32)
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            episode += 1
            env.reset(seed=seed + episode)
    return steps / (time.perf_counter() - start)
