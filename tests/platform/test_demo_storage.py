"""The demonstration dataset: a Minari dataset that round-trips every modality and resumes by prefix."""

import minari
import numpy as np
import pytest

from urbanexp.agents.base import stack_observations
from urbanexp.envs import make_env
from urbanexp.platform.demos import DemoEpisode, DemoWriter, episode_summaries, read_episodes, select_episodes
from urbanexp.platform.errors import ConfigError

MANIFEST = {"agent": {"name": "astar", "params": {}}, "scenario": {"name": "town-grid", "params": {}}, "seed": 0}


@pytest.fixture(scope="module")
def env():
    return make_env("town-grid")


def episode(env, seed: int, termination: str, collisions: float = 0.0, steps: int = 3) -> DemoEpisode:
    obs, _ = env.reset(seed=seed)
    observations = [obs]
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, 2)).astype(np.float32)
    for a in actions:
        observations.append(env.step(a)[0])
    return DemoEpisode(
        seed=seed,
        observations=stack_observations(observations),
        actions=actions,
        rewards=np.arange(steps, dtype=np.float64),
        terminated=np.array([False] * (steps - 1) + [True]),
        truncated=np.zeros(steps, bool),
        termination=termination,
        episode_return=float(steps),
        metrics={"collisions": collisions, "success": float(termination == "success")},
        context={"town": "grid-2x2", "seed_note": seed},
    )


def test_every_modality_round_trips_exactly_and_minari_opens_the_folder(env, tmp_path):
    written = episode(env, 7, "success")
    DemoWriter(tmp_path, env.observation_space, env.action_space, MANIFEST).append(written)
    (read,) = read_episodes(tmp_path)
    for key in ("camera", "lidar", "telemetry", "valid"):
        assert np.array_equal(read.observations[key], written.observations[key]), key
    for key in ("nodes", "adjacency", "mask"):
        assert np.array_equal(read.observations["graph"][key], written.observations["graph"][key]), key
    assert np.array_equal(read.actions, written.actions) and np.array_equal(read.terminated, written.terminated)
    assert (read.seed, read.termination, read.context["town"]) == (7, "success", "grid-2x2")
    dataset = minari.MinariDataset(tmp_path)
    assert dataset.total_episodes == 1 and dataset.total_steps == 3


def test_a_reopened_dataset_continues_after_its_last_episode(env, tmp_path):
    DemoWriter(tmp_path, env.observation_space, env.action_space, MANIFEST).append(episode(env, 1, "success"))
    again = DemoWriter(tmp_path, env.observation_space, env.action_space, MANIFEST)
    assert again.done == 1
    again.append(episode(env, 2, "collision", collisions=1.0))
    again.append(episode(env, 3, "success", collisions=1.0))
    assert [r["seed"] for r in episode_summaries(tmp_path)] == [1, 2, 3]
    assert select_episodes(tmp_path, "success") == ([0], 3)  # the filter drops failures and collisions
    assert select_episodes(tmp_path, "all") == ([0, 1, 2], 3)


def test_reopening_with_another_collection_is_refused(env, tmp_path):
    DemoWriter(tmp_path, env.observation_space, env.action_space, MANIFEST)
    with pytest.raises(ConfigError, match="give another --out"):
        DemoWriter(tmp_path, env.observation_space, env.action_space, {**MANIFEST, "seed": 1})


def test_a_half_written_episode_is_written_again_not_twice(env, tmp_path):
    from minari.data_collector.episode_buffer import EpisodeBuffer

    writer = DemoWriter(tmp_path, env.observation_space, env.action_space, MANIFEST)
    writer.append(episode(env, 1, "success"))
    half = episode(env, 2, "success")  # its data is written, then the collection stops before its metadata
    writer.storage.update_episodes(
        [EpisodeBuffer(id=1, seed=2, observations=half.observations, actions=half.actions,
                       rewards=list(half.rewards), terminations=list(half.terminated),
                       truncations=list(half.truncated))]
    )  # fmt: skip
    again = DemoWriter(tmp_path, env.observation_space, env.action_space, MANIFEST)
    assert again.done == 1
    again.append(episode(env, 2, "collision", collisions=1.0, steps=4))
    rows = episode_summaries(tmp_path)
    assert [(r["seed"], r["steps"], r["termination"]) for r in rows] == [(1, 3, "success"), (2, 4, "collision")]
    assert minari.MinariDataset(tmp_path).total_steps == 7
    assert [len(e.actions) for e in read_episodes(tmp_path)] == [3, 4]
