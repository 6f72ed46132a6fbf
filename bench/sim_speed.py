"""Simulation core speed: highway-env's stock road layer, urbanexp's fast one and the vector core, side by side.

Equal work on every core: the same scenario (town-grid with every sensor on), the same background
vehicle count (10, 20, 40), the same seed, the same number of steps and the same seeded actions, so
all time the same window of the same episodes (the cores' traffic is bit-for-bit identical,
bench/sim_equivalence.py). The fast and vector cores are alternated ``--repeats`` times and the best of each
kept (stock, 15-25x slower, runs once), and so is "vector-numpy", the vector core with its compiled loops off
(envs/kernels/: the same episodes, the speed before them; the fast core's collision pre-check is compiled too).
Prints env steps/s of each core, the ratios, and how each grows with the vehicle count.

The worker-shaped mode times what a training worker (and an evaluation task) does: 2 and 16 envs of
town-grid (its own traffic, every sensor) in lockstep in one process on one thread, an untrained ppo-gnn
acting on the whole batch through the rollout loop, through torch and through onnxruntime
(agents/onnx_acting.py, the rollout workers' path), on the fast core and (onnxruntime) on the vector core with
and without its compiled loops, the four alternated ``--worker-repeats`` times and the best of each kept (as
timeit does: the spread between repeats in one process was 10-25 %); and A* driving the same envs once on the
vector core (the default, which evaluations run on), the speed an evaluation of ppo-gnn is held to.
Env steps/s count every env's steps.

``--json`` prints one object on its last line with ``stock_steps_per_s``, ``fast_steps_per_s``,
``vector_steps_per_s``, ``vector-numpy_steps_per_s``, ``ratio`` (fast / stock), ``vector_ratio`` (vector / fast)
and ``kernel_ratio`` (vector / vector-numpy) for the 20-vehicle case (the full table under ``by_vehicles``),
``worker_steps_per_s`` (2 envs, onnxruntime, fast core), ``vector_worker_steps_per_s`` (the same on the vector
core) and ``vector_numpy_worker_steps_per_s`` (on the vector core, loops off), with the worker table under
``worker``.

Usage: python bench/sim_speed.py [--steps 200] [--seed 0] [--vehicles 10 20 40] [--repeats 2]
                                 [--worker-steps 200] [--worker-envs 2 16] [--worker-repeats 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from contextlib import contextmanager

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")

import torch  # noqa: E402
from timing import env_steps_per_s  # noqa: E402  (bench/timing.py, beside this script)

from urbanexp.agents import AgentSpec, build_agent  # noqa: E402
from urbanexp.envs import ScenarioSpec, kernels, make_env  # noqa: E402
from urbanexp.envs.config import TownSpec  # noqa: E402
from urbanexp.envs.towns.builder import lane_kilometres  # noqa: E402
from urbanexp.envs.towns.layouts import build_town  # noqa: E402

COUNTS = (10, 20, 40)
CORES = ("fast", "vector", "vector-numpy")  # alternated; stock runs once
WORKER_PATHS = {  # name: (simulation core, act through onnxruntime)
    "torch": ("fast", False),
    "onnx": ("fast", True),
    "vector_onnx": ("vector", True),
    "vector_onnx_numpy": ("vector-numpy", True),
}


@contextmanager
def core_named(core: str):
    """The simulation core of ``core``; "vector-numpy" is the vector core with its compiled loops off (every caller
    of envs/kernels/ on its numpy version: the same results, the speed before the loops)."""
    if core != "vector-numpy":
        yield core
        return
    with kernels.numpy_versions():
        yield "vector"


def steps_per_s(core: str, vehicles: int, steps: int, seed: int = 0) -> float:
    density = vehicles / lane_kilometres(build_town(TownSpec()))
    with core_named(core) as name:
        return env_steps_per_s(
            make_env(ScenarioSpec("town-grid", {"simulation_core": name, "traffic_density": density})), steps, seed
        )


def worker_steps_per_s(
    envs: int, steps: int, lean: bool, seed: int = 0, agent_name: str = "ppo-gnn", core: str = "fast"
) -> float:
    """Env steps/s of ``envs`` town-grid envs stepped in lockstep by the rollout loop, ``agent_name`` acting."""
    with core_named(core) as name:
        return _worker_steps_per_s(envs, steps, lean, seed, agent_name, name)


def _worker_steps_per_s(envs: int, steps: int, lean: bool, seed: int, agent_name: str, core: str) -> float:
    from urbanexp.pipelines.rollout import RolloutLoop

    torch.set_num_threads(1)
    batch = [make_env(ScenarioSpec("town-grid", {"simulation_core": core})) for _ in range(envs)]
    agent = build_agent(AgentSpec(agent_name), batch[0].observation_space, batch[0].action_space, seed=seed)
    if lean:
        agent.use_lean_acting()  # from the first decision: the timed steps are the steady state
    loop = RolloutLoop(batch, agent, iter(range(seed, seed + 10_000)))
    for _ in range(5):  # warm-up: first calls allocate
        loop.step()
    start = time.perf_counter()
    for _ in range(steps):
        loop.step()
    return steps * envs / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200, help="env steps timed on each core (the same ones)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the episodes and of the actions")
    parser.add_argument("--vehicles", type=int, nargs="+", default=list(COUNTS), help="background vehicle counts")
    parser.add_argument("--repeats", type=int, default=2, help="alternated runs of the fast and vector cores")
    parser.add_argument("--worker-steps", type=int, default=200, help="lockstep steps of the worker-shaped mode")
    parser.add_argument("--worker-envs", type=int, nargs="*", default=[2, 16], help="envs per worker process")
    parser.add_argument("--worker-repeats", type=int, default=2, help="alternated runs of each acting path")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    counts = sorted(args.vehicles)
    table = {}
    for n in counts:
        runs = [(core, steps_per_s(core, n, args.steps, args.seed)) for _ in range(args.repeats) for core in CORES]
        table[n] = {"stock_steps_per_s": steps_per_s("stock", n, args.steps, args.seed)}
        table[n].update({f"{c}_steps_per_s": max(r for q, r in runs if q == c) for c in CORES})
    for row in table.values():
        row["ratio"] = row["fast_steps_per_s"] / row["stock_steps_per_s"]
        row["vector_ratio"] = row["vector_steps_per_s"] / row["fast_steps_per_s"]
        row["kernel_ratio"] = row["vector_steps_per_s"] / row["vector-numpy_steps_per_s"]
    worker = {}
    for n in args.worker_envs:
        runs = [
            (path, worker_steps_per_s(n, args.worker_steps, lean, seed=args.seed, core=core))
            for _ in range(args.worker_repeats)
            for path, (core, lean) in WORKER_PATHS.items()
        ]
        worker[n] = {f"{p}_steps_per_s": max(r for q, r in runs if q == p) for p in WORKER_PATHS}
        # the reference an evaluation is held to: A* driving the same envs (it reads no network) on the default core
        worker[n]["astar_steps_per_s"] = worker_steps_per_s(n, args.worker_steps, False, args.seed, "astar", "vector")
    if args.json:
        headline = table.get(20, table[counts[len(counts) // 2]])
        two = worker.get(2, next(iter(worker.values()), {}))
        summary = {
            **headline,
            "worker_steps_per_s": two.get("onnx_steps_per_s"),
            "vector_worker_steps_per_s": two.get("vector_onnx_steps_per_s"),
            "vector_numpy_worker_steps_per_s": two.get("vector_onnx_numpy_steps_per_s"),
        }
        print(json.dumps({**summary, "steps": args.steps, "seed": args.seed, "by_vehicles": table, "worker": worker}))
        return
    print(f"every core: the same {args.steps} steps of town-grid, seed {args.seed}, the same seeded actions")
    print(
        "vehicles  stock steps/s  fast steps/s  vector steps/s  vector, loops off  fast/stock  vector/fast"
        "  vector/loops off  vector ms/step"
    )
    for n, row in table.items():
        print(
            f"{n:8d}  {row['stock_steps_per_s']:13.1f}  {row['fast_steps_per_s']:12.1f}"
            f"  {row['vector_steps_per_s']:14.1f}  {row['vector-numpy_steps_per_s']:17.1f}  {row['ratio']:9.1f}x"
            f"  {row['vector_ratio']:10.2f}x  {row['kernel_ratio']:15.2f}x  {1000 / row['vector_steps_per_s']:14.1f}"
        )
    if worker:
        print(f"worker-shaped: town-grid, every sensor, ppo-gnn acting, {args.worker_steps} lockstep steps")
        print(
            "envs  fast+torch steps/s  fast+onnxruntime steps/s  vector+onnxruntime steps/s  the same, loops off"
            "  astar steps/s"
        )
        for n, row in worker.items():
            print(
                f"{n:4d}  {row['torch_steps_per_s']:18.1f}  {row['onnx_steps_per_s']:24.1f}"
                f"  {row['vector_onnx_steps_per_s']:26.1f}  {row['vector_onnx_numpy_steps_per_s']:19.1f}"
                f"  {row['astar_steps_per_s']:13.1f}"
            )
    if len(counts) < 2:
        return
    lo, hi = table[counts[0]], table[counts[-1]]
    print(
        f"cost growth {counts[0]}->{counts[-1]} vehicles: "
        f"stock x{lo['stock_steps_per_s'] / hi['stock_steps_per_s']:.1f},"
        f" fast x{lo['fast_steps_per_s'] / hi['fast_steps_per_s']:.1f},"
        f" vector x{lo['vector_steps_per_s'] / hi['vector_steps_per_s']:.1f}"
    )


if __name__ == "__main__":
    main()
