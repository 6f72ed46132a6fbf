"""Traffic statistics from a nuScenes-format dataroot, as a scenario-distribution file for the sampler.

Reads the JSON tables directly (``scene``, ``sample``, ``sample_annotation``, ``instance``,
``category`` under ``DATAROOT/VERSION/``), so nuscenes-devkit is not needed. Writes:

- ``agent_counts``: per category group (vehicle, pedestrian, cyclist, other), the number of annotated
  agents in each sample (keyframe): mean, and a histogram;
- ``speeds``: per group, speeds [m/s] from consecutive annotations of the same instance: mean,
  quantiles and a histogram;
- ``night_share`` and ``rain_share``: the shares of scenes whose description mentions night or rain.

How the sampler uses it (RandomizationConfig.statistics): each episode's traffic density is a
vehicle count drawn from the ``vehicle`` histogram divided by NUSCENES_LANE_KM, and its weather is
night or rain with these shares. That lane length is an assumption: a keyframe annotates agents
within about 50 m of the ego car, taken here as one km of lane.
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from urbanexp.platform.errors import UrbanexpError

NUSCENES_LANE_KM = 1.0  # [km] of lane a keyframe's annotations are taken to cover
TABLES = ("scene", "sample", "sample_annotation", "instance", "category")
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


def scenario_statistics(dataroot: str | Path, version: str = "v1.0-mini") -> dict:
    tables = _load(Path(dataroot), version)
    category = {c["token"]: category_group(c["name"]) for c in tables["category"]}
    group_of = {i["token"]: category[i["category_token"]] for i in tables["instance"]}
    timestamp = {s["token"]: s["timestamp"] for s in tables["sample"]}
    per_sample: dict[str, Counter] = defaultdict(Counter)
    annotations = {a["token"]: a for a in tables["sample_annotation"]}
    speeds: dict[str, list[float]] = defaultdict(list)
    for a in annotations.values():
        group = group_of[a["instance_token"]]
        per_sample[a["sample_token"]][group] += 1
        nxt = annotations.get(a.get("next") or "")
        if nxt is not None:
            dt = (timestamp[nxt["sample_token"]] - timestamp[a["sample_token"]]) / 1e6  # µs → s
            if dt > 0:
                speeds[group].append(
                    float(np.linalg.norm(np.subtract(nxt["translation"][:2], a["translation"][:2])) / dt)
                )
    groups = ("vehicle", "pedestrian", "cyclist", "other")
    counts = {g: [per_sample[s["token"]][g] for s in tables["sample"]] for g in groups}
    top = max(max(c, default=0) for c in counts.values()) + 2
    descriptions = [s.get("description", "").lower() for s in tables["scene"]]
    share = lambda word: float(np.mean([word in d for d in descriptions])) if descriptions else 0.0  # noqa: E731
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
        "speeds": {
            g: {
                "mean": float(np.mean(v)),
                "quantiles": dict(zip(("p10", "p50", "p90"), np.quantile(v, [0.1, 0.5, 0.9]).tolist(), strict=False)),
                **_histogram(v, SPEED_BINS),
            }
            for g, v in speeds.items()
            if v
        },
        "night_share": share("night"),
        "rain_share": share("rain"),
        "lane_km_per_sample": NUSCENES_LANE_KM,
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


def draw_density_and_weather(stats: dict, rng: np.random.Generator) -> tuple[float, str | None]:
    """A traffic density [vehicles/km of lane] from the vehicle-count histogram, and night, rain or None."""
    hist = stats["agent_counts"]["vehicle"]
    counts = np.asarray(hist["counts"], dtype=float)
    count = hist["edges"][int(rng.choice(len(counts), p=counts / counts.sum()))] if counts.sum() else 0
    u = rng.random()
    weather = (
        "night" if u < stats["night_share"] else "rain" if u < stats["night_share"] + stats["rain_share"] else None
    )
    return float(count) / stats.get("lane_km_per_sample", NUSCENES_LANE_KM), weather
