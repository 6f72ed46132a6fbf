"""ONNX export of the deterministic actor: same actions as torch, any batch size, clear refusals."""

import numpy as np
import onnxruntime
import pytest
from typer.testing import CliRunner

from urbanexp.agents import AgentSpec, build_agent
from urbanexp.agents.base import stack_observations
from urbanexp.agents.export import ExportError, export_onnx, flat_arrays, observation_keys, session_inputs
from urbanexp.cli import app
from urbanexp.envs import make_env


@pytest.fixture(scope="module")
def recorded():
    env = make_env("town-grid")
    env.action_space.seed(0)
    obs, _ = env.reset(seed=0)
    out = []
    for _ in range(24):
        out.append(obs)
        obs, *_ = env.step(env.action_space.sample())
    return env, out


def test_the_onnx_actor_matches_the_deterministic_torch_actions(recorded, tmp_path):
    env, observations = recorded
    agent = build_agent(AgentSpec("ppo-gnn"), env.observation_space, env.action_space, seed=3)
    error = export_onnx(agent, tmp_path / "policy.onnx", stack_observations(observations[:16]))
    assert error <= 1e-4

    held_out = stack_observations(observations[16:])  # other observations, another batch size
    keys = observation_keys(env.observation_space)
    session = onnxruntime.InferenceSession(str(tmp_path / "policy.onnx"), providers=["CPUExecutionProvider"])
    onnx_actions = session.run(["action"], session_inputs(session, keys, flat_arrays(held_out, keys)))[0]
    torch_actions = agent.act(held_out, deterministic=True).actions
    assert onnx_actions.shape == (8, 2)
    np.testing.assert_allclose(onnx_actions, torch_actions, atol=1e-4)


def test_an_agent_without_a_torch_actor_is_refused_and_nothing_is_written(recorded, tmp_path):
    env, observations = recorded
    agent = build_agent(AgentSpec("astar"), env.observation_space, env.action_space)
    with pytest.raises(ExportError, match="ppo-gnn"):
        export_onnx(agent, tmp_path / "policy.onnx", stack_observations(observations))
    assert not (tmp_path / "policy.onnx").exists()


def test_export_policy_with_an_unknown_run_says_so_in_one_line(tmp_path):
    uri = f"sqlite:///{tmp_path / 'store.db'}"
    from urbanexp.platform.tracking import Tracker

    Tracker(uri)  # an empty store
    result = CliRunner().invoke(app, ["export-policy", "0" * 32, "--tracking-uri", uri, "--out", str(tmp_path / "p")])
    assert result.exit_code == 2
    assert result.output.strip().count("\n") == 0 and "no run '000" in result.output
    assert not (tmp_path / "p").exists()


def test_an_ablated_policy_exports_too(recorded, tmp_path):
    env, observations = recorded
    params = {"use_camera": False, "use_graph": False}
    agent = build_agent(AgentSpec("ppo-gnn", params), env.observation_space, env.action_space, seed=1)
    assert export_onnx(agent, tmp_path / "policy.onnx", stack_observations(observations)) <= 1e-4
