"""The ablation switches change the network as stated, and the auxiliary heads learn on a fixed batch."""

import numpy as np
import pytest
import torch

from urbanexp.agents import AgentSpec, build_agent
from urbanexp.agents.auxiliary import collision_within
from urbanexp.agents.base import stack_observations
from urbanexp.agents.networks import to_tensors
from urbanexp.envs import make_env
from urbanexp.pipelines.rollout import RolloutLoop, collect
from urbanexp.platform.seeding import endless_seeds


@pytest.fixture(scope="module")
def env():
    return make_env("town-grid")


def _agent(env, **params):
    return build_agent(AgentSpec("ppo-gnn", params), env.observation_space, env.action_space, seed=0)


def _count(module) -> int:
    return sum(p.numel() for p in module.parameters())


def test_each_switch_removes_its_pathway(env):
    full = _agent(env, use_aux=False).model
    encoder = full.encoder
    for switch, part in (("use_graph", "graph"), ("use_camera", "camera"), ("use_lidar", "lidar")):
        ablated = _agent(env, use_aux=False, **{switch: False}).model
        assert getattr(ablated.encoder, part) is None
        dropped = _count(getattr(encoder, part))
        first_layer = full.actor[0][0].out_features  # the actor's and the critic's first layers lose 128 inputs each
        assert _count(full) - _count(ablated) == dropped + 2 * 128 * first_layer
    telemetry_only = _agent(env, use_aux=False, use_camera=False, use_lidar=False, use_graph=False).model
    assert telemetry_only.encoder.modalities == ("telemetry",)
    assert _agent(env).model.aux is not None and full.aux is None


def test_without_the_graph_the_graph_observation_does_not_matter(env):
    agent = _agent(env, use_graph=False)
    obs, _ = env.reset(seed=0)
    batch = stack_observations([obs])
    moved = stack_observations([obs])
    moved["graph"]["nodes"] = moved["graph"]["nodes"] + 5.0
    a = agent.act(batch, deterministic=True).actions
    b = agent.act(moved, deterministic=True).actions
    assert np.array_equal(a, b)
    assert not np.array_equal(
        _agent(env).act(batch, deterministic=True).actions, _agent(env).act(moved, deterministic=True).actions
    )


def test_collision_labels_look_ahead_within_the_episode_only():
    crashed = np.array([[0], [0], [0], [1], [0], [0]], dtype=float)
    dones = np.array([[0], [0], [0], [1], [0], [0]], dtype=float)
    assert collision_within(crashed, dones, horizon=2)[:, 0].tolist() == [0, 0, 1, 1, 0, 0]
    dones[1, 0] = 1  # an episode ended at step 1: step 0 and 1 cannot see step 3's crash
    assert collision_within(crashed, dones, horizon=4)[:, 0].tolist() == [0, 0, 1, 1, 0, 0]


def test_the_auxiliary_losses_fall_on_a_fixed_batch():
    torch.manual_seed(0)
    envs = [make_env("town-grid") for _ in range(2)]
    agent = _agent(envs[0], use_aux=True)
    rollout, _ = collect(RolloutLoop(envs, agent, endless_seeds(0)), 64)
    assert set(rollout.infos) == {"crashed"}
    dones = (rollout.terminated | rollout.truncated).astype(float)
    labels = agent._aux_labels(rollout, dones)
    assert labels["motion_mask"].sum() > 0  # town-grid's traffic gives vehicles to predict
    obs = to_tensors({k: v for k, v in rollout.observations.items()}, agent.device)
    flat = {k: torch.as_tensor(v.reshape(128, *v.shape[2:]), dtype=torch.float32) for k, v in labels.items()}
    flat_obs = {
        k: (
            {kk: vv.reshape(128, *vv.shape[2:]) for kk, vv in v.items()}
            if isinstance(v, dict)
            else v.reshape(128, *v.shape[2:])
        )
        for k, v in obs.items()
    }
    from urbanexp.agents.auxiliary import auxiliary_losses

    optimizer = torch.optim.Adam(agent.model.parameters(), lr=1e-3)
    history = []
    for _ in range(60):
        losses = auxiliary_losses(
            agent.model.aux, agent.model.encoder(flat_obs), flat["collision"], flat["motion"], flat["motion_mask"]
        )
        history.append({k: float(v) for k, v in losses.items()})
        optimizer.zero_grad()
        sum(losses.values()).backward()
        optimizer.step()
    for key in ("loss_aux_collision", "loss_aux_motion"):
        assert history[-1][key] < 0.5 * history[0][key], (key, history[0][key], history[-1][key])
