"""The PPO maths on cases small enough to check by hand: GAE, the timeout bootstrap, the squashed log-density."""

import numpy as np
import pytest
import torch
from torch.distributions import Independent, Normal, TanhTransform, TransformedDistribution

from urbanexp.agents.ppo_gnn import squashed_log_prob
from urbanexp.agents.returns import bootstrap_timeouts, gae

GAMMA, LAM = 0.9, 0.5
# Two env slots over three steps; slot 1's episode ends (a terminal) at t = 1 and a new one starts.
REWARDS = np.array([[1.0, 1.0], [2.0, 0.0], [3.0, 1.0]])
VALUES = np.array([[0.5, 1.0], [1.0, 1.0], [1.5, 1.0]])
DONES = np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
LAST_VALUES = np.array([2.0, 4.0])


def test_gae_on_a_hand_computed_case():
    advantages, returns = gae(REWARDS, VALUES, DONES, LAST_VALUES, GAMMA, LAM)
    # slot 0, no done: δ2 = 3 + .9·2 − 1.5 = 3.3; δ1 = 2 + .9·1.5 − 1 = 2.35; δ0 = 1 + .9·1 − .5 = 1.4;
    # A2 = 3.3, A1 = 2.35 + .45·3.3 = 3.835, A0 = 1.4 + .45·3.835 = 3.12575.
    # slot 1, done at t = 1: A2 = 1 + .9·4 − 1 = 3.6; A1 = 0 − 1 = −1 (nothing from t = 2 crosses
    # the episode boundary); A0 = (1 + .9·1 − 1) + .45·(−1) = 0.45.
    expected = np.array([[3.12575, 0.45], [3.835, -1.0], [3.3, 3.6]])
    assert np.allclose(advantages, expected, atol=1e-12)
    assert np.allclose(returns, expected + VALUES, atol=1e-12)


def test_gae_with_lambda_one_is_the_discounted_return_and_with_zero_the_td_error():
    _, returns = gae(REWARDS, VALUES, DONES, LAST_VALUES, GAMMA, 1.0)
    slot0 = [1 + 0.9 * 2 + 0.81 * 3 + 0.729 * 2.0, 2 + 0.9 * 3 + 0.81 * 2.0, 3 + 0.9 * 2.0]
    slot1 = [1 + 0.9 * 0, 0.0, 1 + 0.9 * 4.0]
    assert np.allclose(returns, np.array([slot0, slot1]).T, atol=1e-12)
    advantages, _ = gae(REWARDS, VALUES, DONES, LAST_VALUES, GAMMA, 0.0)
    next_values = np.vstack([VALUES[1:], LAST_VALUES])
    assert np.allclose(advantages, REWARDS + GAMMA * next_values * (1 - DONES) - VALUES, atol=1e-12)


def test_a_timeout_bootstraps_from_the_value_of_the_observation_it_cut_off():
    # The same rollout, but slot 1's episode hit its time limit at t = 1 (done, yet not terminal):
    # V(final observation) = 5 stands in for the future the time limit cut off.
    rewards = bootstrap_timeouts(REWARDS, {(1, 1): 5.0}, GAMMA)
    assert np.array_equal(rewards, REWARDS + np.array([[0, 0], [0, GAMMA * 5.0], [0, 0]]))
    assert rewards is not REWARDS and REWARDS[1, 1] == 0.0  # the rollout's own rewards are left alone
    advantages, _ = gae(rewards, VALUES, DONES, LAST_VALUES, GAMMA, LAM)
    # A1 = 0 + .9·5 − 1 = 3.5 (V(final observation), not the next episode's first value, 1.0);
    # A0 = (1 + .9·1 − 1) + .45·3.5 = 2.475; slot 0 and t = 2 are as without the timeout.
    assert advantages[1, 1] == pytest.approx(3.5) and advantages[0, 1] == pytest.approx(2.475)
    assert np.allclose(advantages[:, 0], [3.12575, 3.835, 3.3]) and advantages[2, 1] == pytest.approx(3.6)
    assert np.array_equal(bootstrap_timeouts(REWARDS, {}, GAMMA), REWARDS)


def test_squashed_log_prob_matches_torch_tanh_transformed_normal():
    gen = torch.Generator().manual_seed(0)
    mean = torch.randn(64, 2, generator=gen, dtype=torch.float64)
    log_std = torch.tensor([-0.5, 0.3], dtype=torch.float64)
    raw = 1.5 * torch.randn(64, 2, generator=gen, dtype=torch.float64)
    reference = Independent(TransformedDistribution(Normal(mean, log_std.exp()), [TanhTransform()]), 1)
    expected = reference.log_prob(torch.tanh(raw))
    assert torch.allclose(squashed_log_prob(mean, log_std, raw), expected, atol=1e-9)


def test_squashed_density_integrates_to_one_over_the_action_range():
    y = torch.linspace(-1 + 1e-7, 1 - 1e-7, 400_001, dtype=torch.float64)  # the action, in (-1, 1)
    raw = torch.atanh(y)[:, None]
    for mean, log_std in ((0.0, -0.5), (1.2, 0.4), (-2.0, -1.0)):
        density = squashed_log_prob(torch.tensor([mean]), torch.tensor([log_std]), raw).exp()
        assert torch.trapezoid(density, y).item() == pytest.approx(1.0, abs=1e-3)
