"""MIRL: beta decays on schedule; exploration draws from the marginal at rate epsilon."""

import numpy as np
import pytest
import torch as th

import algos

SMALL = {"policy_kwargs": {"net_arch": [32, 32]}, "batch_size": 32}


def test_beta_follows_its_decay(chain):
    agent = algos.MIRL("MlpPolicy", chain, seed=0, mut_inf_coef=0.5, beta_decay=1e-3, learning_starts=50, **SMALL)
    agent.learn(250)
    decays = 250 - 50  # every environment step after learning_starts
    assert agent.coefficient.value.item() == pytest.approx(0.5 * (1 - 1e-3) ** decays, rel=1e-5)
    assert agent.logger.name_to_value["train/beta"] < 0.5


def test_epsilon_greedy_actions_come_from_the_marginal_at_the_stated_rate(chain):
    eps = 0.3
    # a marginal that stays put while we sample from it
    agent = algos.MIRL("MlpPolicy", chain, seed=0, epsilon=eps, learning_starts=20, marginal_lr=1e-7, **SMALL)
    agent.learn(40)
    obs = agent._last_obs
    with th.no_grad():
        mean, _, _ = agent.actor.get_action_dist_params(agent.policy.obs_to_tensor(obs)[0])
    greedy = np.tanh(mean.numpy())
    n = 4000
    taken = np.array([agent._sample_action(agent.learning_starts)[1] for _ in range(n)]).reshape(n)
    explored = ~np.isclose(taken, greedy.item(), atol=1e-6)
    assert abs(explored.mean() - eps) < 4 * np.sqrt(eps * (1 - eps) / n)
    # the exploratory ones are tanh of draws from N(mu_hat, sigma_hat^2)
    u = np.arctanh(np.clip(taken[explored], -0.999999, 0.999999))
    mu_hat, sigma_hat = agent.marginal.mean.item(), agent.marginal.std.item()
    assert abs(u.mean() - mu_hat) < 5 * sigma_hat / np.sqrt(explored.sum())
    assert u.std() == pytest.approx(sigma_hat, rel=0.1)


def test_bad_mirl_settings(chain):
    with pytest.raises(ValueError, match="epsilon"):
        algos.MIRL("MlpPolicy", chain, epsilon=1.5)
    with pytest.raises(ValueError, match="beta_decay"):
        algos.MIRL("MlpPolicy", chain, beta_decay=1.0)
