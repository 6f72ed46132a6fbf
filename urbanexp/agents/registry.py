"""The agent registry: built-ins registered in code, plugins from the entry-point group ``urbanexp.agents``.

An agent carries the registered name it was built under, and its checkpoint stores that name, so
``load_agent`` rebuilds the same class through this registry, plugins and subclasses of built-ins included.
"""

from __future__ import annotations

from pathlib import Path

from urbanexp.agents import checkpoint
from urbanexp.agents.base import Agent, AgentSpec
from urbanexp.platform.config import from_dict
from urbanexp.platform.errors import ConfigError, StoreError, UnknownNameError
from urbanexp.platform.observations import check_signature
from urbanexp.platform.registry import Registry

AGENTS: Registry[type[Agent]] = Registry("agent", "urbanexp.agents")


def register_agent(name: str):
    def decorate(cls: type[Agent]) -> type[Agent]:
        return AGENTS.register(name, cls)

    return decorate


def build_agent(spec: AgentSpec, observation_space, action_space, seed: int = 0) -> Agent:
    agent = AGENTS.get(spec.name).from_spec(spec, observation_space, action_space, seed)
    agent.registered_name = spec.name
    return agent


def registered_name(cls: type[Agent]) -> str:
    """The one name ``cls`` itself is registered under (for an agent constructed without ``build_agent``)."""
    names = AGENTS.names_of(cls)
    if len(names) != 1:
        raise ConfigError(
            f"agent class {cls.__module__}.{cls.__qualname__} is registered under "
            f"{', '.join(repr(n) for n in names) if names else 'no name'}, so a checkpoint of it could not be "
            "loaded; register it once (register_agent or the urbanexp.agents entry point) and build it with "
            "build_agent(AgentSpec(name), ...)"
        )
    return names[0]


def validate_agent_spec(spec: AgentSpec, where: str) -> None:
    """Check the name and params of ``spec`` without building anything."""
    cls = AGENTS.get(spec.name)
    from_dict(cls.config_class, spec.params, f"{where}.params")


def load_agent(path: str | Path) -> Agent:
    """Rebuild an agent from a checkpoint written by ``Agent.save``."""
    data = checkpoint.read(path)  # weights_only: a crafted file cannot run code here
    name = data["agent"]
    if name not in AGENTS:
        raise UnknownNameError(
            "agent", name, AGENTS.names(), f"The checkpoint '{path}' names it: install the plugin that registers it."
        )
    try:
        observation_space = checkpoint.space_from_data(data["observation_space"])
        action_space = checkpoint.space_from_data(data["action_space"])
    except (KeyError, TypeError, AttributeError, ValueError) as exc:
        raise StoreError(f"agent checkpoint '{path}' is damaged: its spaces do not rebuild ({exc})") from None
    check_signature(data.get("observation_schema", {}), observation_space, f"agent checkpoint '{path}'")
    cls = AGENTS.get(name)
    agent = cls(observation_space, action_space, from_dict(cls.config_class, data["config"]), data.get("seed", 0))
    agent.registered_name = name
    agent.load_state(data["state"])
    return agent
