"""Agents: one contract (act, learn, save, load), a registry, and the built-in agents."""

from urbanexp.agents import astar, bc, hrl, ppo_gnn, random_agent, resnet_sl, sota_drl  # noqa: F401  (registers the built-ins)
from urbanexp.agents.base import ActResult, Agent, AgentSpec, Rollout
from urbanexp.agents.registry import AGENTS, build_agent, load_agent, validate_agent_spec

__all__ = ["AGENTS", "ActResult", "Agent", "AgentSpec", "Rollout", "build_agent", "load_agent", "validate_agent_spec"]
