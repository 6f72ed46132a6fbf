"""End-to-end training speed: ppo-gnn through urbanexp's training job (Ray rollout workers and the learner,
MLflow tracking) beside Stable-Baselines3 PPO with the same network and batch shape, in one command.

Both train on town-grid at the quick suite's traffic (1.5 vehicles/km, every sensor on) for the same
budget: ppo-gnn with ``--workers`` Ray workers × ``--envs`` envs each, SB3 with as many envs in a
``DummyVecEnv``; both with the same rollout length, minibatch size, epochs and hyperparameters (PPOConfig
defaults, or ``--agent-params``), and SB3's policy built from ppo-gnn's encoder and head sizes
(bench/sb3_extractor.py). ``learn_share`` is the learner's share of ppo-gnn's training wall time
(``perf/learn_s``). ``--json`` prints one object with ``ppo_gnn_steps_per_s``, ``sb3_steps_per_s``,
``ratio`` and ``learn_share``.

Usage: python bench/train_speed.py [--steps 8192] [--workers 2] [--envs 2] [--rollout 256] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")

import torch  # noqa: E402
import yaml  # noqa: E402
from sb3_extractor import DIFFERENCES, sb3_policy_kwargs, sb3_ppo_kwargs  # noqa: E402  (bench/)

from urbanexp.agents.ppo_gnn import PPOConfig  # noqa: E402
from urbanexp.envs import FlattenGraph, ScenarioSpec, make_env  # noqa: E402
from urbanexp.pipelines.run_suite import run_suite  # noqa: E402
from urbanexp.platform.config import from_dict  # noqa: E402
from urbanexp.suites.suite import load_suite  # noqa: E402

SCENARIO = {"name": "town-grid", "params": {"traffic_density": 1.5, "duration": 60.0}}


def ppo_gnn(steps: int, workers: int, envs: int, rollout: int, params: dict, store: Path) -> tuple[float, float]:
    """(env steps/s over the whole training job, the learner's share of its wall time)."""
    suite = {
        "name": "train-speed",
        "seed": 0,
        "workers": workers,
        "envs_per_worker": envs,
        "scenario": SCENARIO,
        "jobs": [
            {
                "name": "train",
                "kind": "train",
                "agent": {"name": "ppo-gnn", "params": params},
                "total_steps": steps,
                "rollout_steps": rollout,
            }
        ],
    }
    path = store / "suite.yaml"
    path.write_text(yaml.safe_dump(suite))
    uri = f"sqlite:///{store / 'mlflow.db'}"
    result = run_suite(load_suite(str(path)), tracking_uri=uri, fresh=True)
    from mlflow.tracking import MlflowClient

    client = MlflowClient(uri)
    run = client.search_runs(
        [client.get_experiment_by_name("urbanexp").experiment_id],
        f"tags.`mlflow.parentRunId` = '{result.run_id}'",
    )[0]
    learn = sum(m.value for m in client.get_metric_history(run.info.run_id, "perf/learn_s"))
    train_wall = (run.info.end_time - run.info.start_time) / 1000.0  # the job alone, not Ray's start
    return steps / train_wall, learn / train_wall


def sb3(steps: int, n_envs: int, rollout: int, params: dict) -> float:
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    torch.set_num_threads(os.cpu_count() or 1)
    config = from_dict(PPOConfig, params, "agent-params")
    venv = DummyVecEnv([lambda: FlattenGraph(make_env(ScenarioSpec(**SCENARIO))) for _ in range(n_envs)])
    model = PPO(
        "MultiInputPolicy",
        venv,
        n_steps=rollout,
        policy_kwargs=sb3_policy_kwargs(config),
        **sb3_ppo_kwargs(config),
        seed=0,
        device="cpu",
    )
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    return model.num_timesteps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=8192)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--envs", type=int, default=2, help="envs per worker (SB3: workers × envs envs)")
    parser.add_argument("--rollout", type=int, default=256, help="steps per env between updates")
    parser.add_argument("--agent-params", default="{}", help="PPOConfig overrides as JSON, for both")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    params = json.loads(args.agent_params)
    batch = args.steps // (args.workers * args.envs * args.rollout) * args.workers * args.envs * args.rollout
    with tempfile.TemporaryDirectory(prefix="urbanexp-train-speed-") as tmp:
        ours, learn_share = ppo_gnn(batch, args.workers, args.envs, args.rollout, params, Path(tmp))
    theirs = sb3(batch, args.workers * args.envs, args.rollout, params)
    result = {
        "ppo_gnn_steps_per_s": round(ours, 1),
        "sb3_steps_per_s": round(theirs, 1),
        "ratio": round(ours / theirs, 2),
        "learn_share": round(learn_share, 3),
        "steps": batch,
        "batch": {"envs": args.workers * args.envs, "rollout": args.rollout, **params},
        "differences": list(DIFFERENCES)
        + [f"ppo-gnn samples on {args.workers} Ray workers in parallel, SB3 steps its envs in one process"],
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"training {batch} steps: ppo-gnn {ours:.1f} steps/s (learner {learn_share:.0%} of wall), "
            f"SB3 PPO with ppo-gnn's network {theirs:.1f} steps/s; ratio {ours / theirs:.2f}"
        )


if __name__ == "__main__":
    main()
