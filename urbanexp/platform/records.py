"""The EpisodeRecord schema: one row per evaluated episode (docs/records.md mirrors these tables).

Evaluation writes these rows as ``episodes.parquet``; reports read nothing else. Every paper figure
is a group-by over them.
"""

from __future__ import annotations

# Episode metrics the env returns at the end of an episode: name -> unit.
METRIC_UNITS = {
    "success": "bool (0/1)",
    "completion_time": "s",
    "path_length": "m",
    "energy": "kJ",
    "collisions": "count",
    "near_misses": "count",
    "mean_abs_jerk": "m/s^3",
    "peak_lateral_acceleration": "m/s^2",
    "speeding_time": "s",
    "off_road_time": "s",
    "wrong_way_time": "s",
    "route_completion": "fraction",
    "route_length": "m",
    "steps": "count",
    "reroutes": "count",
}

# Context columns of every record: name -> (dtype, meaning).
CONTEXT_COLUMNS = {
    "suite": ("string", "suite name"),
    "suite_run_id": ("string", "MLflow run id of the suite (parent) run"),
    "job": ("string", "job name within the suite"),
    "job_id": ("string", "hash of the job's resolved spec"),
    "agent": ("string", "registered agent name"),
    "scenario": ("string", "registered scenario name"),
    "town": ("string", "town layout and size, e.g. grid-2x2"),
    "weather": ("string", "weather kind: sunny, rain, fog or night"),
    "severity": ("int64", "weather severity 0-7"),
    "noise_level": ("int64", "sensor noise level 0-7 (the highest over the modalities)"),
    "traffic_density": ("float64", "background vehicles per km of lane"),
    "obstacle_density": ("float64", "static obstacles per km of lane"),
    "hazard": ("string", "scripted hazard: none, lead_brake or cut_in"),
    "seed": ("int64", "episode seed; env.reset(seed=seed) replays the episode"),
    "episode_index": ("int64", "index of the episode within its job"),
    "termination": ("string", "success, collision, off_road, off_route or time_limit"),
    "episode_return": ("float64", "sum of rewards"),
}

EPISODE_COLUMNS = list(CONTEXT_COLUMNS) + list(METRIC_UNITS)
EPISODES_ARTIFACT = "episodes.parquet"
