"""The prioritized replay buffer of `adapt` (Eq. 12): draws by priority^alpha, weights undo the draw's bias."""

import numpy as np
import pytest
from scipy import stats

from urbanexp.agents.adaptation import AdaptConfig, PrioritizedReplay, failed_steps, fine_tune, priority, replay_items
from urbanexp.platform.config import from_dict
from urbanexp.platform.errors import ConfigError

PRIORITIES = np.array([0.1, 0.5, 1.0, 2.0, 4.0])


def filled(alpha):
    buffer = PrioritizedReplay(capacity=8, alpha=alpha)
    buffer.add({"obs": {"x": np.arange(5.0)[:, None]}, "ret": np.arange(5.0)}, PRIORITIES)
    return buffer


@pytest.mark.parametrize("alpha", [1.0, 0.6, 0.0])
def test_draws_follow_the_priorities(alpha):
    buffer = filled(alpha)
    expected = PRIORITIES**alpha / (PRIORITIES**alpha).sum()
    assert np.allclose(buffer.probabilities(), expected)
    index, _ = buffer.sample(20_000, np.random.default_rng(0), beta=0.4)
    counts = np.bincount(index, minlength=5)
    assert stats.chisquare(counts, 20_000 * expected).pvalue > 0.001


def test_draws_by_priority_are_not_uniform():
    index, _ = filled(1.0).sample(20_000, np.random.default_rng(1), beta=0.4)
    assert stats.chisquare(np.bincount(index, minlength=5)).pvalue < 1e-6


def test_importance_weights_are_the_normalised_inverse_draw_probability():
    buffer = filled(1.0)
    index, weights = buffer.sample(1000, np.random.default_rng(2), beta=0.5)
    p = PRIORITIES / PRIORITIES.sum()
    w = (5 * p) ** -0.5
    assert np.allclose(weights, w[index] / w.max())
    assert weights.max() <= 1.0 and np.isclose(weights[index == 0].max(), 1.0)  # the rarest draw weighs 1
    # beta 1: the weighted mean over prioritized draws estimates the uniform mean (unbiased)
    index, weights = buffer.sample(200_000, np.random.default_rng(3), beta=1.0)
    ret = buffer.items(index)["ret"]
    assert abs((weights * ret).sum() / weights.sum() - 2.0) < 0.02


def test_the_buffer_overwrites_its_oldest_rows_and_returns_them_by_index():
    buffer = filled(1.0)
    buffer.add({"obs": {"x": np.array([[5.0], [6.0], [7.0], [8.0]])}, "ret": np.array([5.0, 6, 7, 8])}, np.ones(4))
    assert len(buffer) == 8
    assert list(buffer.items(np.arange(8))["ret"]) == [8.0, 1, 2, 3, 4, 5, 6, 7]
    assert buffer.items(np.array([0]))["obs"]["x"].tolist() == [[8.0]]
    buffer.update(np.array([1]), np.array([10.0]))
    assert buffer.probabilities()[1] == pytest.approx(10.0 / (10.0 + 2 + 4 + 1 + 1 + 1 + 1 + 1))


def test_failed_episodes_mark_their_steps_and_weigh_more():
    dones = np.zeros((6, 2), dtype=bool)
    dones[2, 0] = dones[4, 0] = dones[3, 1] = True
    failed = failed_steps(dones, [[False, True], [True]])
    assert failed[:, 0].tolist() == [False, False, False, True, True, False]  # the running episode: unlabelled
    assert failed[:, 1].tolist() == [True, True, True, True, False, False]
    config = AdaptConfig(failure_weight=3.0, epsilon=0.5)
    assert priority(np.array([1.0, 1.0]), np.array([0.0, 1.0]), config).tolist() == [1.5, 4.5]


def test_bad_settings_are_rejected():
    with pytest.raises(ConfigError, match="threshold in"):
        from_dict(AdaptConfig, {"threshold": 1.5}, "adapt")


@pytest.fixture(scope="module")
def tuned():
    """A ppo-gnn agent, a buffer filled from a short rollout, and the buffer's priorities before tuning."""
    from urbanexp.agents import AgentSpec, build_agent
    from urbanexp.envs import make_env
    from urbanexp.pipelines.rollout import RolloutLoop, collect

    envs = [make_env("straight-road") for _ in range(2)]
    agent = build_agent(AgentSpec("ppo-gnn"), envs[0].observation_space, envs[0].action_space, seed=0)
    rollout, _ = collect(RolloutLoop(envs, agent, iter(range(10))), 8)
    config = AdaptConfig(updates=2, minibatch_size=8)
    items, priorities = replay_items(agent, rollout, np.zeros((8, 2), dtype=bool), config)
    buffer = PrioritizedReplay(64, config.alpha)
    buffer.add(items, priorities)
    return agent, buffer, config, priorities


def test_replayed_transitions_carry_the_gae_advantage_as_priority(tuned):
    _, buffer, config, priorities = tuned
    assert len(buffer) == 16 and np.allclose(priorities, np.abs(buffer.items(np.arange(16))["adv"]) + config.epsilon)


def test_the_weighted_loss_scales_each_sample_by_its_importance_weight(tuned):
    import torch

    from urbanexp.agents.networks import to_tensors

    agent, buffer, _, _ = tuned
    rows = buffer.items(np.arange(16))
    obs = to_tensors(rows.pop("obs"), agent.device)
    mb = {k: torch.as_tensor(v, dtype=torch.float32) for k, v in rows.items()}
    plain = agent._loss(obs, mb)
    for weight, factor in ((1.0, 1.0), (0.5, 0.5)):
        weighted = agent._loss(obs, {**mb, "weight": torch.full((16,), weight)})
        for term in ("loss_objective", "loss_critic"):
            assert torch.isclose(weighted[term], factor * plain[term], rtol=1e-5, atol=1e-7)


def test_fine_tuning_updates_the_weights_and_refreshes_the_drawn_priorities(tuned):
    agent, buffer, config, priorities = tuned
    before = {k: v.clone() for k, v in agent.get_weights().items()}
    stats = fine_tune(agent, buffer, config, np.random.default_rng(0))
    assert {"adapt/loss_objective", "adapt/loss_critic", "adapt/importance_weight"} <= set(stats)
    assert all(np.isfinite(v) for v in stats.values())
    assert any((agent.get_weights()[k] != v).any() for k, v in before.items())
    assert not np.allclose(buffer.priorities[:16], priorities)
