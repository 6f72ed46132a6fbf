"""The stock/fast equivalence harness at full length: ≥300 policy steps on each road network.

Usage: python bench/sim_equivalence.py [--steps 300] [--seed 0]
Exits non-zero if any network differs in any bit of a vehicle's position, heading or speed, in its vehicle
count or in a yield or collision event.
"""

from __future__ import annotations

import argparse
import sys

from highway_env.envs.intersection_env import ContinuousIntersectionEnv
from highway_env.envs.roundabout_env import RoundaboutEnv

from urbanexp.envs import ScenarioSpec
from urbanexp.envs.episode.town_env import TownEnv
from urbanexp.envs.sim.equivalence import FastIntersectionEnv, FastRoundaboutEnv, compare


def town(core: str, density: float):
    return lambda: TownEnv(ScenarioSpec("town-grid", {"simulation_core": core, "traffic_density": density}).resolve())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    cases = {
        "town-grid (density 4/km)": (town("stock", 4.0), town("fast", 4.0)),
        "intersection-v1": (ContinuousIntersectionEnv, FastIntersectionEnv),
        "roundabout-v0": (RoundaboutEnv, FastRoundaboutEnv),
    }
    ok = True
    for name, (stock, fast) in cases.items():
        r = compare(stock, fast, args.seed, args.steps)
        ok &= r.identical
        print(
            f"{name:26s} steps {r.steps:4d}  vehicle-steps {r.vehicles_compared:6d}  "
            f"max |dx| {r.max_position_error:.1e} m  |dh| {r.max_heading_error:.1e} rad  "
            f"|dv| {r.max_speed_error:.1e} m/s  "
            f"yield steps {r.yield_events}  crash steps {r.collision_events}  "
            f"mismatches: count {r.count_mismatches} state {r.state_mismatches} "
            f"yield {r.yield_mismatches} crash {r.collision_mismatches}"
        )
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
