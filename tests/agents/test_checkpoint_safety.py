"""Checkpoints hold tensors and plain data only and are read with weights_only=True: a crafted one runs nothing."""

import os

import gymnasium as gym
import numpy as np
import pytest
import torch

from urbanexp.agents import AgentSpec, build_agent, load_agent
from urbanexp.agents.checkpoint import space_from_data, space_to_data
from urbanexp.envs import make_env
from urbanexp.platform.errors import ConfigError, StoreError


class RunsCode:
    """Unpickling this calls os.system: what a crafted checkpoint from a shared store could do."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.fixture(scope="module")
def env():
    return make_env("straight-road")


def test_a_crafted_pickle_checkpoint_is_refused_in_one_line_and_runs_nothing(tmp_path):
    marker = tmp_path / "ran"
    path = tmp_path / "evil.pt"
    torch.save({"format": 2, "agent": "ppo-gnn", "state": RunsCode(marker)}, path)
    with pytest.raises(StoreError) as caught:
        load_agent(path)
    message = str(caught.value)
    assert "\n" not in message and "could run code" in message and "system" in message
    assert caught.value.exit_code == 1
    assert not marker.exists()


@pytest.mark.parametrize("content", [b"", b"not a checkpoint at all \x00\xff", b"PK\x03\x04truncated zip"])
def test_a_garbage_checkpoint_is_one_line(content, tmp_path):
    path = tmp_path / "agent.pt"
    path.write_bytes(content)
    with pytest.raises(StoreError, match="cannot read agent checkpoint") as caught:
        load_agent(path)
    assert "\n" not in str(caught.value)


def test_a_checkpoint_of_the_old_pickled_format_is_refused(tmp_path):
    path = tmp_path / "agent.pt"
    torch.save({"agent": "ppo-gnn", "state": {}}, path)  # no format: written before spaces were plain data
    with pytest.raises(StoreError, match="not a format-2 urbanexp checkpoint"):
        load_agent(path)


def test_a_state_that_is_not_plain_data_is_refused_at_save(env, tmp_path):
    agent = build_agent(AgentSpec("ppo-gnn"), env.observation_space, env.action_space)
    agent.state = lambda: {"model": {}, "scaler": object()}
    with pytest.raises(ConfigError, match=r"checkpoint.state.scaler is a builtins.object"):
        agent.save(tmp_path / "agent.pt")
    assert not (tmp_path / "agent.pt").exists()


def test_a_saved_checkpoint_loads_with_weights_only_and_acts_the_same(env, tmp_path):
    agent = build_agent(AgentSpec("ppo-gnn"), env.observation_space, env.action_space, seed=2)
    path = agent.save(tmp_path / "agent.pt")
    data = torch.load(path, weights_only=True)
    assert data["observation_space"]["type"] == "Dict"
    loaded = load_agent(path)
    assert loaded.observation_space == env.observation_space and loaded.action_space == env.action_space
    obs, _ = env.reset(seed=1)
    batch = {k: v[None] if not isinstance(v, dict) else {a: b[None] for a, b in v.items()} for k, v in obs.items()}
    assert np.allclose(loaded.act(batch, True).actions, agent.act(batch, True).actions, atol=1e-6)


@pytest.mark.parametrize(
    "space",
    [
        gym.spaces.Box(-np.inf, np.inf, (3, 2), np.float32),
        gym.spaces.Box(0, 255, (4, 4, 3), np.uint8),
        gym.spaces.Discrete(5, start=1),
        gym.spaces.MultiDiscrete([3, 4]),
        gym.spaces.MultiBinary(6),
        gym.spaces.Dict({"a": gym.spaces.Box(0.0, 1.0, (2,)), "b": gym.spaces.Dict({"c": gym.spaces.Discrete(2)})}),
    ],
)
def test_spaces_round_trip_as_plain_data(space):
    assert space_from_data(space_to_data(space)) == space
