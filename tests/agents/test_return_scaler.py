import numpy as np
import pytest

from urbanexp.agents.returns import ReturnScaler


def test_return_scaler_tracks_the_variance_of_discounted_returns_across_rollouts():
    rng = np.random.default_rng(0)
    gamma = 0.9
    rewards = rng.normal(1.0, 3.0, size=(400, 3))
    dones = (rng.random((400, 3)) < 0.05).astype(float)
    scaler = ReturnScaler(gamma)
    for chunk in range(4):  # four rollouts of 100 steps: the running returns carry over between them
        scaled = scaler.scale(rewards[chunk * 100 : (chunk + 1) * 100], dones[chunk * 100 : (chunk + 1) * 100])
    returns, running = np.empty_like(rewards), np.zeros(3)
    for t in range(len(rewards)):
        running = running * gamma + rewards[t]
        returns[t] = running
        running = running * (1 - dones[t])
    assert scaler.var == pytest.approx(returns.var(), rel=1e-3)
    assert scaled == pytest.approx(rewards[300:] / np.sqrt(returns.var()), rel=1e-3)

    again = ReturnScaler(gamma)
    again.load_state(scaler.state())
    assert again.var == scaler.var and again.mean == scaler.mean
