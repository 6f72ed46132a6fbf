"""Simulation core speed: highway-env's stock road layer beside urbanexp's fast one, side by side.

Same scenario (town-grid with every sensor on), same seed, same background vehicle count (10, 20,
40); prints env steps/s of each core, the ratio, and how each grows with the vehicle count.
``--json`` prints one object with ``stock_steps_per_s``, ``fast_steps_per_s`` and ``ratio`` for the
20-vehicle case (and the full table under ``by_vehicles``).

Usage: python bench/sim_speed.py [--stock-steps 40] [--fast-steps 300] [--json]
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
    parser.add_argument("--stock-steps", type=int, default=40, help="env steps timed on the stock core")
    parser.add_argument("--fast-steps", type=int, default=300, help="env steps timed on the fast core")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    table = {
        n: {
            "stock_steps_per_s": steps_per_s("stock", n, args.stock_steps),
            "fast_steps_per_s": steps_per_s("fast", n, args.fast_steps),
        }
        for n in COUNTS
    }
    for row in table.values():
        row["ratio"] = row["fast_steps_per_s"] / row["stock_steps_per_s"]
    if args.json:
        print(json.dumps({**table[20], "by_vehicles": table}, indent=2))
        return
    print("vehicles  stock steps/s  fast steps/s  ratio   stock ms/step  fast ms/step")
    for n, row in table.items():
        print(
            f"{n:8d}  {row['stock_steps_per_s']:13.1f}  {row['fast_steps_per_s']:12.1f}  {row['ratio']:5.1f}x"
            f"  {1000 / row['stock_steps_per_s']:13.1f}  {1000 / row['fast_steps_per_s']:12.1f}"
        )
    lo, hi = table[COUNTS[0]], table[COUNTS[-1]]
    print(
        f"cost growth {COUNTS[0]}->{COUNTS[-1]} vehicles: "
        f"stock x{lo['stock_steps_per_s'] / hi['stock_steps_per_s']:.1f},"
        f" fast x{lo['fast_steps_per_s'] / hi['fast_steps_per_s']:.1f}"
    )


if __name__ == "__main__":
    main()
