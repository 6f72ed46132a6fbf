"""Checkpoints store the registered name an agent was built under, so plugins and subclasses round-trip."""

from dataclasses import dataclass

import numpy as np
import pytest
import torch

from urbanexp.agents import AGENTS, ActResult, Agent, AgentSpec, build_agent, load_agent
from urbanexp.agents.base import stack_observations
from urbanexp.agents.ppo_gnn import PPOGNNAgent
from urbanexp.envs import make_env
from urbanexp.platform.errors import ConfigError, UnknownNameError


@dataclass(frozen=True)
class NoConfig:
    pass


class Standalone(Agent):
    config_class = NoConfig

    def act(self, observations, deterministic=False):
        return ActResult(np.zeros((len(observations["telemetry"]), 2), dtype=np.float32))


class PPOSubclass(PPOGNNAgent):
    pass


@pytest.fixture
def register(monkeypatch):
    """Registers a class as an entry point does (``Registry.register``, no decorator) until the test ends."""
    return lambda name, cls: monkeypatch.setitem(AGENTS._items, name, cls)


@pytest.fixture(scope="module")
def env():
    return make_env("straight-road")


@pytest.mark.parametrize("cls", [Standalone, PPOSubclass])
def test_a_checkpoint_stores_the_registered_name_and_loads_the_same_class(cls, register, env, tmp_path):
    register("test-plugin", cls)
    agent = build_agent(AgentSpec("test-plugin"), env.observation_space, env.action_space, seed=1)
    path = agent.save(tmp_path / "agent.pt")
    assert torch.load(path, weights_only=True)["agent"] == "test-plugin"
    loaded = load_agent(path)
    assert type(loaded) is cls and loaded.name == "test-plugin"
    obs, _ = env.reset(seed=3)
    batch = stack_observations([obs])
    assert np.allclose(loaded.act(batch, True).actions, agent.act(batch, True).actions, atol=1e-6)


def test_an_alias_saves_the_name_it_was_built_under(register, env, tmp_path):
    register("test-alias", PPOGNNAgent)
    agent = build_agent(AgentSpec("test-alias"), env.observation_space, env.action_space)
    assert load_agent(agent.save(tmp_path / "agent.pt")).name == "test-alias"
    assert build_agent(AgentSpec("ppo-gnn"), env.observation_space, env.action_space).name == "ppo-gnn"


def test_an_agent_constructed_directly_is_saved_under_its_class_registration(register, env, tmp_path):
    register("test-plugin", PPOSubclass)
    agent = PPOSubclass(env.observation_space, env.action_space, PPOSubclass.config_class())
    assert type(load_agent(agent.save(tmp_path / "agent.pt"))) is PPOSubclass


def test_an_unregistered_class_cannot_write_a_checkpoint_it_could_not_load(env, tmp_path):
    agent = Standalone(env.observation_space, env.action_space, NoConfig())
    with pytest.raises(ConfigError, match="Standalone is registered under no name"):
        agent.save(tmp_path / "agent.pt")


def test_a_checkpoint_of_an_uninstalled_plugin_says_so(register, env, tmp_path):
    register("test-plugin", Standalone)
    path = build_agent(AgentSpec("test-plugin"), env.observation_space, env.action_space).save(tmp_path / "a.pt")
    del AGENTS._items["test-plugin"]
    with pytest.raises(UnknownNameError, match="unknown agent 'test-plugin'.*install the plugin that registers it"):
        load_agent(path)
