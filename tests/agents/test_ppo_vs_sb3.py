"""One ppo-gnn update equals one Stable-Baselines3 PPO update on the same weights and the same rollout.

SB3 runs ppo-gnn's own network (bench/sb3_extractor.py) and collects a rollout; ppo-gnn gets SB3's
weights and that rollout, both update once, and the parameters must agree. ppo-gnn's critic loss is
``value_coef`` · ½ MSE and SB3's ``vf_coef`` · MSE, so SB3 runs with half of ppo-gnn's value_coef.
"""

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

pytest.importorskip("stable_baselines3")
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))

from sb3_extractor import sb3_policy_kwargs, sb3_ppo_kwargs  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from urbanexp.agents import AgentSpec, build_agent  # noqa: E402
from urbanexp.agents.base import Rollout  # noqa: E402
from urbanexp.agents.ppo_gnn import PPOConfig  # noqa: E402
from urbanexp.envs import FlattenGraph, ScenarioSpec, make_env  # noqa: E402
from urbanexp.platform.observations import LEAF_SEPARATOR  # noqa: E402

STEPS, ENVS = 16, 2
PARAMS = {"use_aux": False, "normalize_returns": False, "epochs": 1, "minibatch_size": STEPS * ENVS}
# ppo-gnn parameter prefix -> SB3 policy parameter prefix
NAMES = {
    "encoder.": "features_extractor.encoder.",
    "actor.0.": "mlp_extractor.policy_net.",
    "actor.1.": "action_net.",
    "critic.0.": "mlp_extractor.value_net.",
    "critic.1.": "value_net.",
    "log_std": "log_std",
}


def sb3_name(ours: str) -> str:
    prefix = next(p for p in NAMES if ours.startswith(p))
    return NAMES[prefix] + ours[len(prefix) :]


def nested(flat: dict, space) -> dict:
    """SB3's flattened, channel-first, float-cast buffer arrays as ppo-gnn's observation dict."""
    out: dict = {}
    for key, value in flat.items():
        outer, _, inner = key.partition(LEAF_SEPARATOR)
        target = space[outer][inner] if inner else space[outer]
        value = np.asarray(value)
        if value.ndim >= 4 and key == "camera":
            value = np.moveaxis(value, -3, -1)
        value = value.astype(target.dtype)
        if inner:
            out.setdefault(outer, {})[inner] = value
        else:
            out[key] = value
    return out


def test_one_update_matches_sb3_on_the_same_rollout_and_weights():
    torch.set_num_threads(1)
    spec = ScenarioSpec("straight-road", {})
    config = PPOConfig(**PARAMS)
    venv = DummyVecEnv([lambda: FlattenGraph(make_env(spec)) for _ in range(ENVS)])
    venv.seed(0)
    kwargs = {**sb3_ppo_kwargs(config), "vf_coef": config.value_coef / 2}
    model = PPO(
        "MultiInputPolicy", venv, n_steps=STEPS, seed=0, device="cpu", policy_kwargs=sb3_policy_kwargs(config), **kwargs
    )
    space = make_env(spec).observation_space
    agent = build_agent(AgentSpec("ppo-gnn", PARAMS), space, venv.action_space, seed=0)
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    agent.model.load_state_dict({k: before[sb3_name(k)].clone() for k in agent.model.state_dict()})

    _, callback = model._setup_learn(STEPS * ENVS, None, True, "test", False)
    callback.on_training_start(locals(), globals())
    model.collect_rollouts(model.env, callback, model.rollout_buffer, n_rollout_steps=STEPS)
    buf = model.rollout_buffer
    dones = np.zeros((STEPS, ENVS), bool)  # SB3 keeps episode starts: a done at t is a start at t + 1
    dones[:-1] = buf.episode_starts[1:].astype(bool)
    dones[-1] = np.asarray(model._last_episode_starts, bool)
    rollout = Rollout(
        observations=nested(buf.observations, space),
        actions=np.clip(buf.actions, -1, 1),
        rewards=buf.rewards.copy(),  # SB3 added the timeout bootstraps already
        terminated=dones,
        truncated=np.zeros_like(dones),
        extras={"raw_action": buf.actions.copy(), "log_prob": buf.log_probs.copy(), "value": buf.values.copy()},
        final_observations={},
        last_observations=nested(model._last_obs, space),
        infos={},
    )
    agent.learn(rollout)
    model.train()

    after = model.policy.state_dict()
    moved = max(float((after[sb3_name(k)] - before[sb3_name(k)]).abs().max()) for k in agent.model.state_dict())
    differ = max(float((v - after[sb3_name(k)]).abs().max()) for k, v in agent.model.state_dict().items())
    assert moved > 1e-4  # one Adam step of 3e-4 moved the weights ...
    assert differ < 1e-6  # ... and both learners moved them alike
