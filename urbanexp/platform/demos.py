"""The demonstration dataset: expert episodes as a Farama Minari dataset (docs/records.md, "Demonstrations").

A folder written here is a Minari data path (``minari.MinariDataset(folder)`` opens it) in Minari's
parquet storage: every observation modality (the Dict observation, graph keys included, camera stored
losslessly), the action, reward, termination and truncation of every step, and T + 1 observations per
episode of T steps. Minari's per-episode metadata holds the episode's seed, and under ``urbanexp`` its
termination, return, metrics and the env's episode context; the dataset metadata holds, under
``urbanexp``, what collected it (agent, scenario, base seed), so a rerun can check it resumes the same
collection. Episode ``i`` is always the episode of seed ``i`` of that collection, written in order,
which is what makes a rerun resume without duplicating one.

It lives in the ground layer because pipelines write demonstrations and agents (the imitation
baselines) read them.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from urbanexp.platform.errors import ConfigError

DATA_FORMAT = "parquet"  # Minari's parquet storage: compressed columns, the camera kept lossless
URBANEXP_KEY = "urbanexp"  # where our keys sit in Minari's dataset and episode metadata
FORMAT_VERSION = 1
# The default training filter: what an imitation baseline may copy.
FILTERS = ("success", "all")


@dataclass(frozen=True)
class DemoEpisode:
    """One recorded episode, time-major: T steps, T + 1 observations."""

    seed: int
    observations: dict[str, Any]  # (T + 1, ...) arrays, nested as the Dict observation
    actions: np.ndarray  # (T, A) in [-1, 1]
    rewards: np.ndarray  # (T,)
    terminated: np.ndarray  # (T,) bool
    truncated: np.ndarray  # (T,) bool
    termination: str  # success, collision, off_road, off_route or time_limit
    episode_return: float
    metrics: dict[str, float]  # the env's episode metrics (platform/records.py METRIC_UNITS)
    context: dict[str, Any]  # the env's episode context (ENV_CONTEXT_COLUMNS)

    def kept_by(self, which: str) -> bool:
        return kept_by(which, self.termination, self.metrics)


def kept_by(which: str, termination: str, metrics: dict[str, float]) -> bool:
    """Whether the filter ``which`` keeps an episode: ``success`` keeps those that reached the goal without
    a collision (what an imitation baseline should copy), ``all`` keeps every one."""
    if which not in FILTERS:
        raise ConfigError(f"demo filter {which!r} is not one of {', '.join(FILTERS)}")
    return which == "all" or (termination == "success" and float(metrics.get("collisions", 0.0)) == 0.0)


def _minari():
    import minari.dataset.minari_storage as storage  # here: only demo commands pay for importing Minari

    return storage.MinariStorage


class DemoWriter:
    """Appends episodes, in order, to the dataset at ``folder``; creates it, or reopens it to resume."""

    def __init__(self, folder: str | Path, observation_space, action_space, manifest: dict[str, Any]) -> None:
        self.folder = Path(folder)
        storage_class = _minari()
        if (self.folder / "metadata.json").exists():
            self.storage = storage_class.read(self.folder)
            saved = self.storage.metadata.get(URBANEXP_KEY, {}).get("collection")
            if saved != manifest:
                raise ConfigError(
                    f"demos folder '{self.folder}' holds a collection of {saved}, not of {manifest}; "
                    "give another --out, or the same agent, scenario and seed to resume it"
                )
        else:
            self.folder.mkdir(parents=True, exist_ok=True)
            self.storage = storage_class.new(
                self.folder, observation_space, action_space, data_format=DATA_FORMAT, jpeg_encoding=False
            )
            from minari import __version__

            agent = str(manifest.get("agent", {}).get("name", "agent"))
            scenario = str(manifest.get("scenario", {}).get("name", "scenario"))
            self.storage.update_metadata(
                {
                    URBANEXP_KEY: {"format_version": FORMAT_VERSION, "collection": manifest},
                    # What minari.MinariDataset needs to open the folder.
                    "dataset_id": f"urbanexp/{scenario}-{agent}-v{FORMAT_VERSION}",
                    "minari_version": __version__,
                    "algorithm_name": agent,
                }
            )

    @property
    def done(self) -> int:
        """Episodes written completely (with their metadata); a rerun starts at this index."""
        return complete_episodes(self.storage)

    def append(self, episode: DemoEpisode) -> None:
        from minari.data_collector.episode_buffer import EpisodeBuffer

        index = self.done
        buffer = EpisodeBuffer(
            id=index,
            seed=int(episode.seed),
            observations=episode.observations,
            actions=np.asarray(episode.actions, dtype=np.float32),
            rewards=np.asarray(episode.rewards, dtype=np.float64).tolist(),
            terminations=np.asarray(episode.terminated, dtype=bool).tolist(),
            truncations=np.asarray(episode.truncated, dtype=bool).tolist(),
        )
        self.storage.update_episodes([buffer])
        # Written last: an episode without it counts as not done, and a rerun writes it again.
        self.storage.update_episode_metadata(
            [
                {
                    URBANEXP_KEY: {
                        "termination": episode.termination,
                        "episode_return": float(episode.episode_return),
                        "metrics": {k: float(v) for k, v in episode.metrics.items()},
                        "context": dict(episode.context),
                    }
                }
            ],
            [index],
        )
        steps = sum(int(m["total_steps"]) for m in self.storage.get_episode_metadata(range(index + 1)))
        self.storage.update_metadata({"total_episodes": index + 1, "total_steps": steps})


def complete_episodes(storage) -> int:
    """The length of the prefix of episodes whose urbanexp metadata was written."""
    count = 0
    for metadata in storage.get_episode_metadata(range(storage.total_episodes)):
        if URBANEXP_KEY not in metadata:
            break
        count += 1
    return count


def open_demos(folder: str | Path):
    """The Minari storage at ``folder`` (a ConfigError naming the folder if it holds none)."""
    folder = Path(folder)
    if not (folder / "metadata.json").is_file():
        raise ConfigError(
            f"'{folder}' holds no demonstrations (no Minari metadata.json); "
            "collect some with `urbanexp demos collect --out FOLDER`"
        )
    return _minari().read(folder)


def episode_summaries(folder: str | Path) -> list[dict[str, Any]]:
    """Per complete episode: index, seed, steps, termination, return, metrics and context (no arrays)."""
    storage = open_demos(folder)
    rows = []
    for metadata in storage.get_episode_metadata(range(complete_episodes(storage))):
        ours = metadata[URBANEXP_KEY]
        rows.append({"index": metadata["id"], "seed": metadata.get("seed"), "steps": metadata["total_steps"], **ours})
    return rows


def collection_of(folder: str | Path) -> dict[str, Any]:
    """What collected the demos at ``folder``: agent, scenario and base seed."""
    return open_demos(folder).metadata.get(URBANEXP_KEY, {}).get("collection", {})


def read_episodes(folder: str | Path, indices: list[int] | None = None) -> Iterator[DemoEpisode]:
    """The complete episodes at ``folder`` (or those of ``indices``), arrays included."""
    storage = open_demos(folder)
    indices = list(range(complete_episodes(storage))) if indices is None else list(indices)
    metadata = list(storage.get_episode_metadata(indices))
    for data, meta in zip(storage.get_episodes(indices), metadata, strict=True):
        ours = meta[URBANEXP_KEY]
        yield DemoEpisode(
            seed=int(meta.get("seed", -1)),
            observations=data["observations"],
            actions=np.asarray(data["actions"], dtype=np.float32),
            rewards=np.asarray(data["rewards"], dtype=np.float64),
            terminated=np.asarray(data["terminations"], dtype=bool),
            truncated=np.asarray(data["truncations"], dtype=bool),
            termination=ours["termination"],
            episode_return=float(ours["episode_return"]),
            metrics=ours["metrics"],
            context=ours["context"],
        )


def select_episodes(folder: str | Path, which: str) -> tuple[list[int], int]:
    """Indices of the episodes the filter ``which`` keeps (``success``: reached the goal without a
    collision; ``all``), and how many there are in all."""
    rows = episode_summaries(folder)
    return [r["index"] for r in rows if kept_by(which, r["termination"], r["metrics"])], len(rows)
