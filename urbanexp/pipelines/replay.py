"""Replays for the report: one episode seed that every agent of the suite's evaluation drove, run again
with each agent (``env.reset(seed)`` replays the episode), its ego positions recorded and a short GIF drawn.

The suite run gets them as ``replays/``: ``trajectories.parquet`` (agent, step, x, y [m], termination; the
planned route as ``kind == "route"``), ``town.png`` with ``town.json`` (its world extent [m]) and one
``<agent>.gif`` per agent. The report draws the overlay from these; it never builds an env itself.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from urbanexp.agents import AgentSpec, build_agent, load_agent
from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.envs.sensors.camera import PALETTE, WORLD_RESOLUTION, world_raster
from urbanexp.envs.tools.render import frame, save_gif
from urbanexp.pipelines.rollout import RolloutLoop
from urbanexp.pipelines.train import CHECKPOINT
from urbanexp.platform.errors import UrbanexpError
from urbanexp.platform.records import EPISODES_ARTIFACT, read_records
from urbanexp.platform.suite_runs import REPLAYS, client_for, resolve_suite_run
from urbanexp.platform.tracking import TAG_JOB_ID, TAG_KIND, Tracker, child_runs, download_artifact

REPLAY_STEPS = 150  # policy steps at most: enough to show each agent's way through the town
GIF_FRAMES = 24  # frames at most per GIF, evenly spaced over the replay


def _evaluation_jobs(client, run, tmp: Path) -> list[tuple[object, dict, pd.DataFrame]]:
    """The first finished plain evaluation run per agent: (run, its job config, its episode records)."""
    chosen: dict[str, tuple] = {}
    for child in sorted(child_runs(client, run.info.experiment_id, run.info.run_id), key=lambda r: r.info.start_time):
        if child.data.tags.get(TAG_KIND) != "evaluate" or child.info.status != "FINISHED":
            continue
        if child.data.params.get("stage", "evaluate") != "evaluate":
            continue
        folder = tmp / child.info.run_id
        config = json.loads(download_artifact(client, child.info.run_id, "config.json", folder).read_text())
        episodes = read_records(download_artifact(client, child.info.run_id, EPISODES_ARTIFACT, folder), child)
        if "stage" in episodes.columns and not (episodes["stage"] == "evaluate").all():
            continue  # grid, transfer and ablation jobs drive other episodes
        chosen.setdefault(config["agent"]["name"], (child, config, episodes))
    return list(chosen.values())


def _policy(client, run, config: dict, env, tmp: Path):
    """The evaluated policy: the trained checkpoint of the job's ``policy_from``, else the agent as specified."""
    if config.get("depends_on"):
        for child in child_runs(client, run.info.experiment_id, run.info.run_id):
            if child.data.tags.get(TAG_JOB_ID) == config["depends_on"] and child.info.status == "FINISHED":
                path = download_artifact(client, child.info.run_id, f"checkpoint/{CHECKPOINT}", tmp / "ckpt")
                return load_agent(path)
    return build_agent(AgentSpec(**config["agent"]), env.observation_space, env.action_space, seed=config["seed"])


def replay_episode(env, policy, seed: int, deterministic: bool, agent: str, steps: int = REPLAY_STEPS):
    """Drive one seeded episode; returns the ego's path rows, the GIF frames and the route at reset [m]."""
    loop = RolloutLoop([env], policy, iter([seed]))
    route = np.asarray(env.unwrapped.scene().route.points, dtype=np.float64)
    every = max(1, steps // GIF_FRAMES)
    path, frames, termination = [], [frame(env, f"{agent}, seed {seed}: t = 0.0 s")], "time_limit"
    for step in range(steps):
        result = loop.step(deterministic=deterministic)
        x, y = env.unwrapped.scene().ego_position
        path.append({"kind": "ego", "agent": agent, "step": step, "x": float(x), "y": float(y)})
        if result.finished:
            termination = result.finished[0].termination
        if result.finished or step % every == every - 1:
            frames.append(frame(env, f"{agent}, seed {seed}: t = {env.unwrapped.time:.1f} s"))
        if result.finished:
            break
    for row in path:
        row["termination"] = termination if result.finished else "replay cut"
    return path, frames, route


def replay_suite(suite: str, tracking_uri: str, steps: int = REPLAY_STEPS) -> list[str]:
    """Log ``replays/`` to the suite run unless it has them. Returns one line per agent left out (its policy
    cannot be rebuilt here, e.g. a plugin that is not installed) or why nothing was replayed."""
    client = client_for(tracking_uri)
    run = resolve_suite_run(client, suite)
    if "trajectories.parquet" in {Path(a.path).name for a in client.list_artifacts(run.info.run_id, REPLAYS)}:
        return []
    with tempfile.TemporaryDirectory(prefix="urbanexp-replay-") as tmp_name:
        tmp = Path(tmp_name)
        jobs = _evaluation_jobs(client, run, tmp)
        if not jobs:  # nothing evaluated: the report says so itself
            return []
        shared = set.intersection(*(set(e["seed"]) for _, _, e in jobs))
        if not shared:
            return ["replays: no episode seed that every agent's evaluation drove; no trajectory overlay"]
        first = jobs[0][2]
        seed = int(first[first["seed"].isin(shared)].sort_values("episode_index")["seed"].iloc[0])
        out = tmp / REPLAYS
        out.mkdir()
        rows, env, route, skipped = [], None, None, []
        for _, config, _ in jobs:
            try:
                env = make_env(ScenarioSpec(**config["scenario"]))
                policy = _policy(client, run, config, env, tmp)
            except UrbanexpError as error:
                skipped.append(f"replays: {config['agent']['name']} left out: {error}")
                continue
            path, frames, first_route = replay_episode(
                env, policy, seed, config.get("deterministic", True), config["agent"]["name"], steps
            )
            route = first_route if route is None else route
            rows += path
            save_gif(frames, out / f"{config['agent']['name']}.gif")
        if rows:
            _write_town(env, route, out, seed, jobs[0][1]["scenario"]["name"], rows)
            Tracker(tracking_uri).log_artifact(run.info.run_id, out, REPLAYS)
    return skipped


def _write_town(env, route_points: np.ndarray, out: Path, seed: int, scenario: str, rows: list[dict]) -> None:
    from PIL import Image

    scene = env.unwrapped.scene()
    raster = world_raster(scene.town.spec)
    Image.fromarray(PALETTE[raster.labels].transpose(1, 0, 2).astype(np.uint8)).save(out / "town.png")
    x0, y0 = (float(v) for v in raster.origin)
    x1 = x0 + raster.labels.shape[0] * WORLD_RESOLUTION
    y1 = y0 + raster.labels.shape[1] * WORLD_RESOLUTION
    (out / "town.json").write_text(json.dumps({"extent": [x0, x1, y1, y0]}))  # y grows downwards
    route = [
        {"kind": "route", "agent": "", "step": i, "x": float(x), "y": float(y), "termination": ""}
        for i, (x, y) in enumerate(route_points)
    ]
    frame_ = pd.DataFrame(route + rows).assign(seed=seed, scenario=scenario)
    frame_.to_parquet(out / "trajectories.parquet", index=False)
