"""Simulation core speed: highway-env's stock road layer beside urbanexp's fast one, side by side.

Equal work on both cores: the same scenario (town-grid with every sensor on), the same background
vehicle count (10, 20, 40), the same seed, the same number of steps and the same seeded actions, so
both time the same window of the same episodes (the cores' traffic is bit-for-bit identical,
bench/sim_equivalence.py). Prints env steps/s of each core, the ratio, and how each grows with the
vehicle count. ``--json`` prints one object with ``stock_steps_per_s``, ``fast_steps_per_s`` and
``ratio`` for the 20-vehicle case (the full table under ``by_vehicles``, and ``steps`` and ``seed``).

Usage: python bench/sim_speed.py [--steps 200] [--seed 0] [--vehicles 10 20 40] [--json]
"""

from __future__ import annotations

import argparse
import json
import os

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")

from timing import env_steps_per_s  # noqa: E402  (bench/timing.py, beside this script)

from urbanexp.envs import ScenarioSpec, make_env  # noqa: E402
from urbanexp.envs.config import TownSpec  # noqa: E402
from urbanexp.envs.towns.builder import lane_kilometres  # noqa: E402
from urbanexp.envs.towns.layouts import build_town  # noqa: E402

COUNTS = (10, 20, 40)


def steps_per_s(core: str, vehicles: int, steps: int, seed: int = 0) -> float:
    density = vehicles / lane_kilometres(build_town(TownSpec()))
    return env_steps_per_s(
        make_env(ScenarioSpec("town-grid", {"simulation_core": core, "traffic_density": density})), steps, seed
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200, help="env steps timed on each core (the same ones)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the episodes and of the actions")
    parser.add_argument("--vehicles", type=int, nargs="+", default=list(COUNTS), help="background vehicle counts")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    counts = sorted(args.vehicles)
    table = {
        n: {
            "stock_steps_per_s": steps_per_s("stock", n, args.steps, args.seed),
            "fast_steps_per_s": steps_per_s("fast", n, args.steps, args.seed),
        }
        for n in counts
    }
    for row in table.values():
        row["ratio"] = row["fast_steps_per_s"] / row["stock_steps_per_s"]
    if args.json:
        headline = table.get(20, table[counts[len(counts) // 2]])
        print(json.dumps({**headline, "steps": args.steps, "seed": args.seed, "by_vehicles": table}, indent=2))
        return
    print(f"both cores: the same {args.steps} steps of town-grid, seed {args.seed}, the same seeded actions")
    print("vehicles  stock steps/s  fast steps/s  ratio   stock ms/step  fast ms/step")
    for n, row in table.items():
        print(
            f"{n:8d}  {row['stock_steps_per_s']:13.1f}  {row['fast_steps_per_s']:12.1f}  {row['ratio']:5.1f}x"
            f"  {1000 / row['stock_steps_per_s']:13.1f}  {1000 / row['fast_steps_per_s']:12.1f}"
        )
    if len(counts) < 2:
        return
    lo, hi = table[counts[0]], table[counts[-1]]
    print(
        f"cost growth {counts[0]}->{counts[-1]} vehicles: "
        f"stock x{lo['stock_steps_per_s'] / hi['stock_steps_per_s']:.1f},"
        f" fast x{lo['fast_steps_per_s'] / hi['fast_steps_per_s']:.1f}"
    )


if __name__ == "__main__":
    main()
