"""Traffic statistics from a nuScenes-format dataroot, as a scenario-distribution file for the sampler.

Reads the JSON tables directly (``scene``, ``sample``, ``sample_annotation``, ``instance``,
``category``, ``attribute`` under ``DATAROOT/VERSION/``), so nuscenes-devkit is not needed. Each vehicle
annotation's attribute says whether it is moving, stopped (in traffic, at a light) or parked; writes:

- ``agent_counts``: per group, the number of annotated agents in each sample (keyframe): mean and a
  histogram. ``vehicle`` is traffic (moving and stopped vehicles), ``parked`` the parked ones; then
  ``pedestrian``, ``cyclist`` and ``other``;
- ``speeds``: per group, speeds [m/s] from consecutive annotations of the same instance: mean, quantiles
  and a histogram; ``vehicle`` from moving vehicles only (a parked or stopped car says nothing about
  the speed traffic wants to drive), with ``desired_speed_quantiles``, p0 to p100 in 5% steps;
- ``hard_braking``: events where a vehicle's speed fell faster than HARD_BRAKING between consecutive
  speed estimates, per vehicle-second observed moving;
- ``night_share`` and ``rain_share``: the shares of scenes whose description mentions night or rain;
- ``simulated``: which groups the simulation has agents for. It has no pedestrians and no cyclists:
  their counts and speeds are recorded, and nothing in an episode uses them.

How the sampler uses it (RandomizationConfig.statistics, ``draw_recorded``): each episode's traffic
density is a vehicle count drawn from the ``vehicle`` histogram over NUSCENES_LANE_KM; its parked-car
density one from ``parked`` the same way (the obstacle density is set so that its parked-car share,
PARKED_CAR_SHARE, matches); each background vehicle's desired speed is drawn from the moving speeds
(capped by its lane's limit, envs/sim/traffic.py); the episode has a hard-braking lead (hazard
``lead_brake``) with the probability that one vehicle brakes hard within the episode's duration at the
recorded rate; its weather is night or rain with the recorded shares. That lane length is an
assumption: a keyframe annotates agents within about 50 m of the ego car, taken here as one km of lane.
"""

from __future__ import annotations

import json
import math
from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from urbanexp.envs.sim.obstacles import PARKED_CAR_SHARE
from urbanexp.platform.errors import UrbanexpError

NUSCENES_LANE_KM = 1.0  # [km] of lane a keyframe's annotations are taken to cover
TABLES = ("scene", "sample", "sample_annotation", "instance", "category", "attribute")
HARD_BRAKING = 3.0  # [m/s²] of deceleration between consecutive speed estimates that counts as hard braking
GROUP_NAMES = ("vehicle", "parked", "pedestrian", "cyclist", "other")
SIMULATED = {"vehicle": True, "parked": True, "pedestrian": False, "cyclist": False, "other": False}
QUANTILES = np.linspace(0.0, 1.0, 21)
GROUPS = {
    "vehicle.bicycle": "cyclist",
    "vehicle.motorcycle": "cyclist",
    "vehicle": "vehicle",
    "human.pedestrian": "pedestrian",
}
SPEED_BINS = np.arange(0.0, 31.0, 1.0)  # [m/s]


def category_group(name: str) -> str:
    for prefix, group in GROUPS.items():  # the longest prefixes come first
        if name.startswith(prefix):
            return group
    return "other"


def _load(dataroot: Path, version: str) -> dict[str, list[dict]]:
    folder = dataroot / version
    missing = [t for t in TABLES if not (folder / f"{t}.json").is_file()]
    if missing:
        raise UrbanexpError(
            f"'{folder}' is not a nuScenes-format dataroot: missing {', '.join(f'{t}.json' for t in missing)}; "
            f"give the dataroot (the folder that holds {version}/) as the first argument, and --version if the "
            "tables sit in another folder under it (e.g. v1.0-mini)"
        )
    try:
        return {t: json.loads((folder / f"{t}.json").read_text()) for t in TABLES}
    except json.JSONDecodeError as exc:
        raise UrbanexpError(f"'{folder}': a table is not valid JSON: {exc}") from None


def _histogram(values: list[float], bins: np.ndarray) -> dict:
    counts, edges = np.histogram(np.asarray(values, dtype=float), bins=bins)
    return {"edges": edges.tolist(), "counts": counts.tolist()}


def _vehicle_state(annotation: dict, attribute: dict[str, str]) -> str:
    """moving, stopped or parked from the annotation's vehicle.* attribute; moving where it has none."""
    names = {attribute.get(t, "") for t in annotation.get("attribute_tokens", [])}
    return next((n.split(".", 1)[1] for n in ("vehicle.parked", "vehicle.stopped") if n in names), "moving")


def _track_speeds(annotations: dict[str, dict], timestamp: dict[str, int]) -> dict[str, tuple[float, float, float]]:
    """annotation token -> (speed [m/s] to its next annotation, mid time [s], dt [s]) of the same instance."""
    out = {}
    for token, a in annotations.items():
        nxt = annotations.get(a.get("next") or "")
        if nxt is None:
            continue
        t0, t1 = timestamp[a["sample_token"]] / 1e6, timestamp[nxt["sample_token"]] / 1e6  # µs → s
        if t1 > t0:
            distance = float(np.linalg.norm(np.subtract(nxt["translation"][:2], a["translation"][:2])))
            out[token] = (distance / (t1 - t0), (t0 + t1) / 2, t1 - t0)
    return out


def _hard_braking(moving: list[str], annotations: dict[str, dict], speed: dict[str, tuple]) -> dict:
    """Hard-braking events of moving vehicles: consecutive speed estimates of one instance falling faster than
    HARD_BRAKING; the rate is per vehicle-second observed moving."""
    events = 0
    seconds = sum(speed[t][2] for t in moving if t in speed)
    for token in moving:
        nxt = annotations[token].get("next") or ""
        if token in speed and nxt in speed:
            (v0, m0, _), (v1, m1, _) = speed[token], speed[nxt]
            events += int((v1 - v0) / (m1 - m0) <= -HARD_BRAKING)
    return {
        "threshold": HARD_BRAKING,
        "events": events,
        "vehicle_seconds": seconds,
        "rate_per_vehicle_s": events / seconds if seconds else 0.0,
    }


def _speed_summary(v: list[float]) -> dict:
    return {
        "mean": float(np.mean(v)),
        "quantiles": dict(zip(("p10", "p50", "p90"), np.quantile(v, [0.1, 0.5, 0.9]).tolist(), strict=True)),
        **_histogram(v, SPEED_BINS),
    }


def scenario_statistics(dataroot: str | Path, version: str = "v1.0-mini") -> dict:
    tables = _load(Path(dataroot), version)
    category = {c["token"]: category_group(c["name"]) for c in tables["category"]}
    attribute = {a["token"]: a["name"] for a in tables["attribute"]}
    group_of = {i["token"]: category[i["category_token"]] for i in tables["instance"]}
    timestamp = {s["token"]: s["timestamp"] for s in tables["sample"]}
    annotations = {a["token"]: a for a in tables["sample_annotation"]}
    speed = _track_speeds(annotations, timestamp)
    per_sample: dict[str, Counter] = defaultdict(Counter)
    speeds: dict[str, list[float]] = defaultdict(list)
    moving: list[str] = []
    for token, a in annotations.items():
        group = group_of[a["instance_token"]]
        state = _vehicle_state(a, attribute) if group == "vehicle" else "moving"
        per_sample[a["sample_token"]]["parked" if state == "parked" else group] += 1
        if state != "moving":  # parked and stopped vehicles stand: they would drag traffic's speeds to 0
            continue
        if group == "vehicle":
            moving.append(token)
        if token in speed:
            speeds[group].append(speed[token][0])
    counts = {g: [per_sample[s["token"]][g] for s in tables["sample"]] for g in GROUP_NAMES}
    top = max(max(c, default=0) for c in counts.values()) + 2
    descriptions = [s.get("description", "").lower() for s in tables["scene"]]
    share = lambda word: float(np.mean([word in d for d in descriptions])) if descriptions else 0.0  # noqa: E731
    summary = {g: _speed_summary(v) for g, v in speeds.items() if v}
    if "vehicle" in summary:
        summary["vehicle"]["desired_speed_quantiles"] = np.quantile(speeds["vehicle"], QUANTILES).tolist()
    return {
        "source": {
            "dataroot": str(dataroot),
            "version": version,
            "scenes": len(tables["scene"]),
            "samples": len(tables["sample"]),
            "annotations": len(annotations),
        },
        "agent_counts": {
            g: {"mean": float(np.mean(c)) if c else 0.0, **_histogram(c, np.arange(0, top))} for g, c in counts.items()
        },
        "speeds": summary,
        "hard_braking": _hard_braking(moving, annotations, speed),
        "night_share": share("night"),
        "rain_share": share("rain"),
        "lane_km_per_sample": NUSCENES_LANE_KM,
        "simulated": SIMULATED,
    }


def write_statistics(dataroot: str | Path, out: str | Path, version: str = "v1.0-mini") -> Path:
    stats = scenario_statistics(dataroot, version)
    out = Path(out)
    out.write_text(json.dumps(stats, indent=2))
    return out


def load_statistics(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise UrbanexpError(
            f"scenario statistics file '{path}' does not exist; write one with "
            "`urbanexp scenarios import-nuscenes DATAROOT --out FILE`"
        )
    stats = json.loads(path.read_text())
    if "agent_counts" not in stats or "vehicle" not in stats["agent_counts"]:
        raise UrbanexpError(f"'{path}' is not a scenario statistics file (no agent_counts.vehicle)")
    return stats


def _draw_count(hist: dict, rng: np.random.Generator) -> float:
    counts = np.asarray(hist["counts"], dtype=float)
    return float(hist["edges"][int(rng.choice(len(counts), p=counts / counts.sum()))]) if counts.sum() else 0.0


@dataclass(frozen=True)
class RecordedDraw:
    """One episode's draw from a statistics file; None where the file has nothing to say (an older file)."""

    traffic_density: float  # moving and stopped vehicles per km of lane
    weather: str | None  # night, rain, or None (a dry kind, the sampler's choice)
    obstacle_density: float | None  # obstacles per km of lane whose parked cars match the recorded parked ones
    lead_brake: bool | None  # whether the episode has a hard-braking lead
    speed_quantiles: tuple[float, ...]  # [m/s] moving vehicles' speeds, p0 to p100; () where not recorded


def draw_recorded(stats: dict, rng: np.random.Generator, duration: float) -> RecordedDraw:
    """Draws an episode of ``duration`` seconds: densities from the count histograms, the weather from the shares,
    a hard-braking lead with probability 1 - exp(-rate · duration)."""
    lane_km = stats.get("lane_km_per_sample", NUSCENES_LANE_KM)
    density = _draw_count(stats["agent_counts"]["vehicle"], rng) / lane_km
    u = rng.random()
    night, rain = stats["night_share"], stats["rain_share"]
    weather = "night" if u < night else "rain" if u < night + rain else None
    parked = stats["agent_counts"].get("parked")
    obstacles = _draw_count(parked, rng) / lane_km / PARKED_CAR_SHARE if parked else None
    braking = stats.get("hard_braking")
    lead_brake = None
    if braking is not None:
        lead_brake = bool(rng.random() < 1.0 - math.exp(-braking["rate_per_vehicle_s"] * duration))
    quantiles = tuple(stats.get("speeds", {}).get("vehicle", {}).get("desired_speed_quantiles", ()))
    return RecordedDraw(density, weather, obstacles, lead_brake, quantiles)
