"""The EpisodeRecord schema: one row per evaluated episode (docs/records.md mirrors these tables).

Evaluation writes these rows as ``episodes.parquet``; reports read nothing else. Every paper figure
is a group-by over them.
"""

from __future__ import annotations

from typing import Any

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
    # The right of way (platform/right_of_way.py): junction lanes entered, entered without giving way, and
    # collisions that began in a junction entered so.
    "junction_entries": "count",
    "yield_violations": "count",
    "violation_collisions": "count",
    "route_completion": "fraction",
    "route_length": "m",
    "steps": "count",
    "reroutes": "count",
    "route_efficiency": "fraction",
    # The safety KPIs of Fig. 4(c) (envs/episode/metrics.py EpisodeMetrics.kpis; docs/records.md): NaN where
    # the episode gave no occasion for one.
    "kpi_policy_compliance": "fraction",
    "kpi_mitigation": "fraction",
    "kpi_emergency_handling": "fraction",
    "kpi_early_response": "fraction",
}
KPI_COLUMNS = ("kpi_policy_compliance", "kpi_mitigation", "kpi_emergency_handling", "kpi_early_response")

# Context columns of every record: name -> (dtype, meaning), in three groups by who knows them.
# The job's: the evaluation job fills them in.
JOB_CONTEXT_COLUMNS = {
    "suite": ("string", "suite name"),
    "suite_run_id": ("string", "MLflow run id of the suite (parent) run"),
    "job": ("string", "job name within the suite"),
    "job_id": ("string", "hash of the job's resolved spec"),
    "agent": ("string", "registered agent name"),
    "stage": ("string", "the suite stage that ran the job: evaluate, grid, transfer, ablation, adapt or train"),
    "variant": ("string", "ablation variant (full, no-gnn, no-multimodal, no-aux, no-shaping, no-curriculum); ''"),
    "policy_job": ("string", "the train job whose policy was evaluated; '' for agents that do not learn"),
    "train_seed": ("int64", "that train job's seed; -1 for none"),
    "condition": ("string", "environment condition label (sunny, rain, fog, night); default the weather kind"),
}
# The env's: what the episode was, as run, and how its first collision happened (TownEnv.episode_context builds
# them with env_context).
ENV_CONTEXT_COLUMNS = {
    "scenario": ("string", "registered scenario name (with randomization: the town drawn for the episode)"),
    "town": ("string", "town layout and size, e.g. grid-2x2"),
    "lane_km": ("float64", "km of lane in the town, the base of the densities"),
    "weather": ("string", "weather kind: sunny, rain, fog or night"),
    "severity": ("int64", "weather severity 0-7"),
    "noise_level": ("int64", "sensor noise level 0-7 (the highest over the modalities)"),
    "traffic_density": ("float64", "target background vehicles per km of lane"),
    "traffic_vehicles": ("int64", "background vehicles placed at the start (can fall short of the target)"),
    "obstacle_density": ("float64", "target static obstacles per km of lane"),
    "obstacles_placed": ("int64", "static obstacles placed (can fall short of the target)"),
    "hazard": ("string", "scripted hazard placed: none, lead_brake or cut_in (none when it did not fit the road)"),
    "duration": ("float64", "time limit of the episode [s]"),
    "complexity_index": ("float64", "scenario complexity 0-1 from traffic, obstacles and layout (docs/records.md)"),
    "first_collision": ("string", "how the first collision happened, e.g. 'junction crossing' (docs/records.md); ''"),
}
# The episode's own: the rollout loop knows them.
EPISODE_CONTEXT_COLUMNS = {
    "seed": ("int64", "episode seed; env.reset(seed=seed) replays the episode"),
    "episode_index": ("int64", "index of the episode within its job"),
    "termination": ("string", "success, collision, off_road, off_route or time_limit"),
    "episode_return": ("float64", "sum of rewards"),
}
CONTEXT_COLUMNS = {**JOB_CONTEXT_COLUMNS, **ENV_CONTEXT_COLUMNS, **EPISODE_CONTEXT_COLUMNS}
# Not a record column: training reads it from the env's context to log the mean curriculum level.
CURRICULUM_LEVEL = "curriculum_level"

EPISODE_COLUMNS = list(CONTEXT_COLUMNS) + list(METRIC_UNITS)
EPISODES_ARTIFACT = "episodes.parquet"

_PYTHON_TYPES = {"string": str, "int64": int, "float64": float}


def env_context(**values) -> dict[str, Any]:
    """The env's part of a record, keyed and typed as ENV_CONTEXT_COLUMNS says, in its order.

    A missing or unknown key is a TypeError: a column added to the schema must reach the env.
    """
    missing, unknown = sorted(set(ENV_CONTEXT_COLUMNS) - set(values)), sorted(set(values) - set(ENV_CONTEXT_COLUMNS))
    if missing or unknown:
        raise TypeError(f"env_context: missing {missing or 'none'}, unknown {unknown or 'none'}")
    return {k: _PYTHON_TYPES[dtype](values[k]) for k, (dtype, _) in ENV_CONTEXT_COLUMNS.items()}


def read_records(path, run):
    """A run's ``episodes.parquet`` as a DataFrame; a file that parquet cannot read (cut short, damaged) is one
    line naming the run."""
    import pandas as pd

    from urbanexp.platform.errors import StoreError

    try:
        return pd.read_parquet(path)
    except (OSError, ValueError) as exc:  # pyarrow's ArrowInvalid is a ValueError
        raise StoreError(
            f"artifact '{EPISODES_ARTIFACT}' of run {run.info.run_id} ({run.info.run_name}) cannot be read as "
            f"parquet ({str(exc).splitlines()[0][:160]}); run the suite again with --fresh to record it anew"
        ) from None
