"""The lean acting path (agents/onnx_acting.py): the torch policy's actions to 1e-5, before and after new weights."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from urbanexp.agents import AgentSpec, build_agent, onnx_acting
from urbanexp.agents.base import stack_observations
from urbanexp.envs import ScenarioSpec, make_env
from urbanexp.pipelines.rollout import RolloutLoop

ACTION_TOLERANCE = 1e-5


@pytest.fixture(scope="module")
def env():
    return make_env("town-grid")


def twin(env, name: str, seed: int = 3):
    """Two agents built alike from the same seed: one on torch, one acting through onnxruntime."""
    on_torch = build_agent(AgentSpec(name), env.observation_space, env.action_space, seed=seed)
    lean = build_agent(AgentSpec(name), env.observation_space, env.action_space, seed=seed)
    assert lean.use_lean_acting()
    return on_torch, lean


def observations(env, count: int, seed: int = 1) -> dict:
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(count - 1):
        obs = env.step(env.action_space.sample())[0]
        out.append(obs)
    return stack_observations(out)


@pytest.mark.parametrize("deterministic", [True, False])  # stochastic: the same generator draws the same noise
@pytest.mark.parametrize("name", ["ppo-gnn", "sota-drl", "hrl"])
def test_lean_acting_gives_the_torch_actions(env, name, deterministic):
    on_torch, lean = twin(env, name)  # fresh: hrl decides on its first step only, then holds its option
    batch = observations(env, 4)
    for _ in range(2):
        a, b = on_torch.act(batch, deterministic=deterministic), lean.act(batch, deterministic=deterministic)
        assert lean._onnx is not None and on_torch._onnx is None  # each acted on its own path
        assert np.abs(a.actions - b.actions).max() <= ACTION_TOLERANCE
        for key in a.extras:
            assert np.abs(a.extras[key] - b.extras[key]).max() <= ACTION_TOLERANCE, key


def test_new_weights_reach_the_lean_path(env):
    on_torch, lean = twin(env, "ppo-gnn")
    batch = observations(env, 2)
    before = lean.act(batch, deterministic=True).actions
    gen = torch.Generator().manual_seed(0)
    weights = {
        k: v + 0.05 * torch.randn(v.shape, generator=gen) if v.is_floating_point() else v
        for k, v in on_torch.get_weights().items()
    }
    on_torch.set_weights(weights)
    lean.set_weights(weights)
    after = lean.act(batch, deterministic=True).actions
    assert np.abs(after - before).max() > 1e-3  # the weights changed what it does
    assert np.abs(after - on_torch.act(batch, deterministic=True).actions).max() <= ACTION_TOLERANCE


def test_a_rollout_acts_alike_on_both_paths():
    """Two envs in lockstep, 40 steps: each step's actions and values agree to the tolerance."""
    envs = [[make_env("town-grid") for _ in range(2)] for _ in range(2)]
    on_torch, lean = twin(envs[0][0], "ppo-gnn", seed=5)
    loops = [RolloutLoop(e, agent, iter(range(100))) for e, agent in zip(envs, (on_torch, lean), strict=True)]
    for _ in range(40):
        a, b = (loop.step() for loop in loops)
        assert np.abs(a.actions - b.actions).max() <= ACTION_TOLERANCE
        assert np.abs(a.extras["value"] - b.extras["value"]).max() <= ACTION_TOLERANCE


def test_an_agent_acts_through_torch_until_the_trace_pays(env):
    lean = build_agent(AgentSpec("ppo-gnn"), env.observation_space, env.action_space, seed=3)
    assert lean.use_lean_acting(after=6)
    batch = observations(env, 2)
    for _ in range(3):  # 6 rows: not yet
        lean.act(batch)
        assert lean._onnx is None
    lean.act(batch)
    assert lean._onnx is not None


def test_an_update_in_place_reaches_the_lean_path(env):
    """Weights changed without set_weights (an optimizer step, a fine-tune) are seen at the next decision."""
    on_torch, lean = twin(env, "ppo-gnn")
    batch = observations(env, 2)
    lean.act(batch, deterministic=True)
    with torch.no_grad():
        for p in lean.model.parameters():
            p.mul_(1.05)
        for p in on_torch.model.parameters():
            p.mul_(1.05)
    a, b = on_torch.act(batch, deterministic=True), lean.act(batch, deterministic=True)
    assert np.abs(a.actions - b.actions).max() <= ACTION_TOLERANCE


def test_an_update_and_replaced_weights_reach_the_lean_path(env):
    """The agent's own PPO update (torch's fused Adam, which does not count its in-place changes) and
    ``load_state_dict(assign=True)`` (new tensors) are both seen at the next decision."""
    from urbanexp.pipelines.rollout import collect

    on_torch, lean = twin(env, "ppo-gnn")
    loop = RolloutLoop([make_env("town-grid") for _ in range(2)], lean, iter(range(100)))
    rollout, _ = collect(loop, 16)
    assert lean._onnx is not None and not lean._onnx.stale
    lean.learn(rollout)
    assert lean._onnx.stale
    batch = observations(env, 2)
    on_torch.set_weights(lean.get_weights())
    a, b = on_torch.act(batch, deterministic=True), lean.act(batch, deterministic=True)
    assert np.abs(a.actions - b.actions).max() <= ACTION_TOLERANCE  # the rebuilt session acts on the new weights
    lean.model.load_state_dict({k: v.clone() for k, v in lean.model.state_dict().items()}, assign=True)
    assert lean._onnx.stale


def test_a_session_that_stops_matching_torch_falls_back_to_it(env, monkeypatch):
    on_torch, lean = twin(env, "ppo-gnn")
    batch = observations(env, 2)
    lean.act(batch)
    assert lean._onnx is not None
    monkeypatch.setattr(onnx_acting, "TOLERANCE", -1.0)  # nothing matches any more
    lean.set_weights(on_torch.get_weights())
    with pytest.warns(UserWarning, match="acts through torch from now on"):
        b = lean.act(batch, deterministic=True)
    assert lean._onnx is None
    assert np.abs(b.actions - on_torch.act(batch, deterministic=True).actions).max() == 0.0


def test_agents_without_a_lean_path_keep_theirs(env):
    astar = build_agent(AgentSpec("astar"), env.observation_space, env.action_space)
    assert astar.use_lean_acting() is False


def test_rollout_workers_act_lean_only_where_the_agent_asks():
    """Rollouts stay on torch by default (1e-8 grows into another policy over training); an evaluation task acts
    lean from its first decision."""
    from urbanexp.pipelines.workers import RolloutWorker

    scenario = ScenarioSpec("straight-road")
    default = RolloutWorker(scenario, AgentSpec("ppo-gnn"), 1, seed=0)
    asked = RolloutWorker(scenario, AgentSpec("ppo-gnn", {"lean_rollouts": True}), 1, seed=0)
    assert default.agent._lean_after is None and default.agent._onnx is None
    assert asked.agent._lean_after == onnx_acting.DECISIONS_BEFORE_TRACE
