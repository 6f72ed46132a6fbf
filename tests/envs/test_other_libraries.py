"""Every registered id works with the RL libraries people use: Gymnasium's checker on what gym.make returns, SB3's
checker and MultiInputPolicy PPO on the flat Dict form, a plain MLP on the flat Box form, keys from the schema."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from urbanexp.envs import GYM_IDS, FlatBox, FlattenGraph
from urbanexp.platform import observations as schema
from urbanexp.platform.errors import UrbanexpError

SHORT = {"duration": 6.0, "traffic_density": 0.5}  # short episodes in light traffic: 256 steps span several resets
# randomized-towns draws each episode's traffic itself (a fixed density is refused there)
RANDOMIZED_SHORT = {"duration": 6.0}

IDS = sorted(GYM_IDS.values())


def _make(gym_id: str, **kwargs) -> gym.Env:
    params = RANDOMIZED_SHORT if gym_id == GYM_IDS["randomized-towns"] else SHORT
    return gym.make(gym_id, params=params, **kwargs)


def _wrapper(env: gym.Env, kind: type) -> gym.Wrapper:
    while not isinstance(env, kind):
        env = env.env
    return env


@pytest.mark.parametrize("gym_id", IDS)
def test_gymnasium_checks_what_gym_make_returns(gym_id):
    env = _make(gym_id)
    gym_check_env(env, skip_render_check=True)


@pytest.mark.parametrize("gym_id", IDS)
def test_sb3_trains_multi_input_ppo_on_the_flat_dict(gym_id):
    env = _make(gym_id, observation="flat-dict")
    sb3_check_env(env, warn=False)
    nested = _wrapper(env, FlattenGraph).env.observation_space
    expected = {k for k in nested.spaces if k != "graph"} | {
        f"graph{schema.LEAF_SEPARATOR}{k}" for k in nested["graph"].spaces
    }
    assert set(env.observation_space.spaces) == expected
    model = PPO("MultiInputPolicy", env, n_steps=128, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    assert model.num_timesteps == 256


@pytest.mark.parametrize("gym_id", IDS)
def test_a_plain_mlp_reads_the_flat_box(gym_id):
    env = _make(gym_id, observation="box")
    space = env.observation_space
    assert isinstance(space, gym.spaces.Box) and space.dtype == np.float32 and space.shape[0] > 0
    obs, _ = env.reset(seed=0)
    assert space.contains(obs)
    mlp = torch.nn.Sequential(torch.nn.Linear(space.shape[0], 64), torch.nn.Tanh(), torch.nn.Linear(64, 2))
    assert mlp(torch.as_tensor(obs[None])).shape == (1, 2)


def test_the_box_unflattens_to_the_nested_observation():
    nested_env = gym.make("urbanexp/TownGrid-v0", params=SHORT)
    box_env = gym.make("urbanexp/TownGrid-v0", params=SHORT, observation="box")
    nested, _ = nested_env.reset(seed=3)
    flat, _ = box_env.reset(seed=3)
    wrapper = _wrapper(box_env, FlatBox)
    assert list(wrapper.segments) == list(schema.leaf_spaces(nested_env.observation_space))
    back = wrapper.unflatten(flat)
    for key, value in schema.leaf_values(nested).items():
        restored = schema.leaf_values(back)[key]
        np.testing.assert_array_equal(restored, np.asarray(value, np.float32), err_msg=key)
    batch = wrapper.unflatten(np.stack([flat, flat]))
    assert batch["graph"]["nodes"].shape == (2, *nested["graph"]["nodes"].shape)


def test_an_unknown_observation_form_is_one_line():
    with pytest.raises(UrbanexpError, match="unknown observation form 'flat'; forms: dict, flat-dict, box"):
        gym.make("urbanexp/TownGrid-v0", observation="flat")
