"""The env's action and observation spaces are built once and survive every reset (gymnasium's convention)."""

import gymnasium as gym
import numpy as np
import pytest

import urbanexp.envs  # noqa: F401  (registers the Gymnasium ids)

GYM_ID = "urbanexp/TownGrid-v0"


def _layers(env: gym.Env) -> list[gym.Env]:
    """The env and every wrapper under it, outermost first."""
    layers = [env]
    while hasattr(layers[-1], "env"):
        layers.append(layers[-1].env)
    return layers


@pytest.mark.parametrize("level", ["gym.make", "unwrapped"])
def test_seeded_action_space_gives_the_same_stream_across_resets(level):
    env, fresh = gym.make(GYM_ID), gym.make(GYM_ID)
    target = env if level == "gym.make" else env.unwrapped
    reference = fresh if level == "gym.make" else fresh.unwrapped
    spaces_before = [(layer.action_space, layer.observation_space) for layer in _layers(env)]
    target.action_space.seed(7)
    reference.action_space.seed(7)

    drawn = []
    for seed in (1, 2, 3):
        drawn.append(target.action_space.sample())
        target.reset(seed=seed)
    drawn.append(target.action_space.sample())

    np.testing.assert_array_equal(np.stack(drawn), np.stack([reference.action_space.sample() for _ in drawn]))
    for layer, (action_space, observation_space) in zip(_layers(env), spaces_before, strict=True):
        assert layer.action_space is action_space, type(layer).__name__
        assert layer.observation_space is observation_space, type(layer).__name__


def test_the_kept_action_type_drives_the_new_episodes_ego():
    env = gym.make(GYM_ID)
    base = env.unwrapped
    env.reset(seed=1)
    old_ego = base.vehicle
    env.reset(seed=2)
    new_ego = base.vehicle
    assert new_ego is not old_ego
    old_steering = old_ego.action["steering"]

    env.step(np.array([0.0, 0.5], dtype=np.float32))

    assert new_ego.action["steering"] == pytest.approx(0.5 * base.scenario.max_steering)
    assert old_ego.action["steering"] == old_steering
