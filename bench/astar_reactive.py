"""A* with and without its reactive layer on seeded hazard and traffic episodes (issue 9, item 6).

    python bench/astar_reactive.py [--episodes 20]

Prints, per setting and variant, the success, collision and time-limit shares over the same seeds.
Runs in-process (two envs in lockstep), no Ray; about 10 minutes at 20 episodes on 2 cores.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

from urbanexp.agents import AgentSpec, build_agent
from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.pipelines.rollout import RolloutLoop, run_episodes
from urbanexp.platform.seeding import child_seeds

SETTINGS = {
    "cut_in": ScenarioSpec("town-grid", {"hazard": "cut_in", "traffic_density": 0.0}),
    "lead_brake": ScenarioSpec("town-grid", {"hazard": "lead_brake", "traffic_density": 0.0}),
    "traffic_1.5": ScenarioSpec("town-grid", {"traffic_density": 1.5, "duration": 60.0}),
}
VARIANTS = {"before": {"reactive": False}, "after": {}}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--settings", nargs="*", default=list(SETTINGS))
    parser.add_argument("--variants", nargs="*", default=list(VARIANTS))
    args = parser.parse_args()
    seeds = child_seeds(0, args.episodes, "evaluate")
    print("| setting | variant | success | collision | time_limit | other | s |")
    print("|---|---|---|---|---|---|---|")
    for setting in args.settings:
        envs = [make_env(SETTINGS[setting]) for _ in range(2)]
        for variant in args.variants:
            agent = build_agent(AgentSpec("astar", VARIANTS[variant]), envs[0].observation_space, envs[0].action_space)
            start = time.perf_counter()
            episodes = run_episodes(RolloutLoop(envs, agent, iter(seeds)))
            ends = Counter(e.termination for e in episodes)
            n = len(episodes)
            other = n - ends["success"] - ends["collision"] - ends["time_limit"]
            print(
                f"| {setting} | {variant} | {ends['success'] / n:.2f} | {ends['collision'] / n:.2f} | "
                f"{ends['time_limit'] / n:.2f} | {other / n:.2f} | {time.perf_counter() - start:.0f} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
