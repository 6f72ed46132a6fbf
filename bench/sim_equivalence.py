"""The equivalence harness at full length: ≥300 policy steps on each road network, stock against fast and
fast against vector.

Usage: python bench/sim_equivalence.py [--steps 300] [--seed 0] [--json]
``--json`` prints, after the table, one JSON object on its last line: ``identical`` (all cases), ``steps``, ``seed``
and each case's report with its own ``identical``.
Exits non-zero if any pair of cores differs in any bit of a vehicle's position, heading or speed, in its vehicle
count, in a yield or collision event or in a vehicle's lane or target lane (lane-change decision).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from highway_env.envs.intersection_env import ContinuousIntersectionEnv
from highway_env.envs.roundabout_env import RoundaboutEnv

from urbanexp.envs import ScenarioSpec
from urbanexp.envs.episode.town_env import TownEnv
from urbanexp.envs.sim.equivalence import (
    FastIntersectionEnv,
    FastRoundaboutEnv,
    VectorIntersectionEnv,
    VectorRoundaboutEnv,
    compare,
)


def town(core: str, density: float):
    return lambda: TownEnv(ScenarioSpec("town-grid", {"simulation_core": core, "traffic_density": density}).resolve())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="one JSON object on the last line")
    args = parser.parse_args()
    cases = {
        "stock/fast town-grid (4/km)": (town("stock", 4.0), town("fast", 4.0)),
        "stock/fast intersection-v1": (ContinuousIntersectionEnv, FastIntersectionEnv),
        "stock/fast roundabout-v0": (RoundaboutEnv, FastRoundaboutEnv),
        "fast/vector town-grid (4/km)": (town("fast", 4.0), town("vector", 4.0)),
        "fast/vector town-grid (8/km)": (town("fast", 8.0), town("vector", 8.0)),
        "fast/vector intersection-v1": (FastIntersectionEnv, VectorIntersectionEnv),
        "fast/vector roundabout-v0": (FastRoundaboutEnv, VectorRoundaboutEnv),
    }
    ok, reports = True, {}
    for name, (stock, fast) in cases.items():
        r = compare(stock, fast, args.seed, args.steps)
        ok &= r.identical
        reports[name] = {**dataclasses.asdict(r), "identical": r.identical}
        print(
            f"{name:29s} steps {r.steps:4d}  vehicle-steps {r.vehicles_compared:6d}  "
            f"max |dx| {r.max_position_error:.1e} m  |dh| {r.max_heading_error:.1e} rad  "
            f"|dv| {r.max_speed_error:.1e} m/s  "
            f"yield steps {r.yield_events}  crash steps {r.collision_events}  "
            f"lane-change steps {r.lane_change_events}  "
            f"mismatches: count {r.count_mismatches} state {r.state_mismatches} "
            f"yield {r.yield_mismatches} crash {r.collision_mismatches} lane {r.lane_mismatches}"
        )
    if args.json:
        print(json.dumps({"identical": ok, "steps": args.steps, "seed": args.seed, "cases": reports}))
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
