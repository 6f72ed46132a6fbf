"""The agent registry: built-ins registered in code, plugins from the entry-point group ``urbanexp.agents``."""

from __future__ import annotations

from pathlib import Path

import torch

from urbanexp.agents.base import Agent, AgentSpec
from urbanexp.platform.config import from_dict
from urbanexp.platform.errors import ConfigError
from urbanexp.platform.observations import check_signature
from urbanexp.platform.registry import Registry

AGENTS: Registry[type[Agent]] = Registry("agent", "urbanexp.agents")


def register_agent(name: str):
    def decorate(cls: type[Agent]) -> type[Agent]:
        cls.registered_name = name
        return AGENTS.register(name, cls)

    return decorate


def build_agent(spec: AgentSpec, observation_space, action_space, seed: int = 0) -> Agent:
    return AGENTS.get(spec.name).from_spec(spec, observation_space, action_space, seed)


def validate_agent_spec(spec: AgentSpec, where: str) -> None:
    """Check the name and params of ``spec`` without building anything."""
    cls = AGENTS.get(spec.name)
    from_dict(cls.config_class, spec.params, f"{where}.params")


def load_agent(path: str | Path) -> Agent:
    """Rebuild an agent from a checkpoint written by ``Agent.save``."""
    try:
        data = torch.load(Path(path), map_location="cpu", weights_only=False)
    except (OSError, RuntimeError) as exc:
        raise ConfigError(f"cannot read agent checkpoint '{path}': {exc}") from None
    check_signature(data.get("observation_schema", {}), data["observation_space"], f"agent checkpoint '{path}'")
    cls = AGENTS.get(data["agent"])
    agent = cls(
        data["observation_space"],
        data["action_space"],
        from_dict(cls.config_class, data["config"]),
        data.get("seed", 0),
    )
    agent.load_state(data["state"])
    return agent
