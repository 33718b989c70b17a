"""The information estimate and the marginal's update, against closed forms."""

import numpy as np
import pytest
import torch as th
from torch.distributions import Normal, kl_divergence

from algos.information import Marginal, diag_gaussian_log_prob, gaussian_kl, information, update_marginal


def test_log_prob_matches_torch():
    u, mean, var = th.randn(10, 3), th.randn(10, 3), th.rand(10, 3) + 0.1
    expected = Normal(mean, var.sqrt()).log_prob(u).sum(-1)
    th.testing.assert_close(diag_gaussian_log_prob(u, mean, var), expected)


def test_information_estimates_the_kl_to_the_marginal():
    g = th.Generator().manual_seed(0)
    mean, var = th.tensor([0.3, -1.0, 0.5]), th.tensor([0.2, 0.5, 1.5])
    m_mean, m_var = th.tensor([0.0, -0.5, 1.0]), th.tensor([1.0, 0.8, 2.0])
    n = 200_000
    u = mean + var.sqrt() * th.randn(n, 3, generator=g)
    samples = information(u, mean.expand(n, 3), var.expand(n, 3), m_mean, m_var)
    kl = gaussian_kl(mean, var, m_mean, m_var)
    th.testing.assert_close(kl, kl_divergence(Normal(mean, var.sqrt()), Normal(m_mean, m_var.sqrt())).sum())
    assert abs(samples.mean() - kl) < 4 * samples.std() / np.sqrt(n)
    assert kl > 0.5  # the case is not trivial


def test_information_is_zero_when_the_policy_is_the_marginal():
    u, mean, var = th.randn(5, 2), th.randn(5, 2), th.rand(5, 2) + 0.1
    assert th.allclose(information(u, mean, var, mean, var), th.zeros(5))


def mixture_moments(first, updates, rate):
    """Mean and variance of the mixture the marginal should be, computed from its weights directly."""
    components = [first, *updates]
    n = len(updates)
    weights = [(1 - rate) ** n] + [rate * (1 - rate) ** (n - k) for k in range(1, n + 1)]
    assert abs(sum(weights) - 1) < 1e-12
    mean = sum(w * m for w, (m, _) in zip(weights, components, strict=True))
    second = sum(w * (v + m**2) for w, (m, v) in zip(weights, components, strict=True))
    return mean, second - mean**2


def test_marginal_equals_the_exact_mixture_moments():
    rng = np.random.default_rng(0)
    rate, dim = 0.05, 4
    first = (rng.normal(size=dim), rng.uniform(0.1, 2, dim))
    updates = [(rng.normal(1.0, 2.0, dim), rng.uniform(0.01, 1, dim)) for _ in range(60)]
    marginal = Marginal(dim, rate)
    for m, v in [first, *updates]:
        marginal.update(th.tensor(m, dtype=th.float32), th.tensor(v, dtype=th.float32))
    mean, var = mixture_moments(first, updates, rate)
    np.testing.assert_allclose(marginal.mean.numpy(), [mean], rtol=1e-4, atol=1e-5)  # one member's
    np.testing.assert_allclose(marginal.var.numpy(), [var], rtol=1e-4, atol=1e-5)
    assert marginal.count.tolist() == [61]


def test_update_is_the_papers_formula():
    mh, vh, m, v = (th.rand(3, dtype=th.float64) for _ in range(4))
    a = 0.3
    new_mean, new_var = update_marginal(mh, vh, m, v, a)
    paper = a * v + (1 - a) * vh + (a * m**2 + (1 - a) * mh**2) - new_mean**2
    th.testing.assert_close(new_var, paper)


def test_marginal_starts_at_the_first_observation():
    marginal = Marginal(2, 2e-3)
    assert not marginal.started
    marginal.update(th.tensor([0.5, -0.5]), th.tensor([0.1, 0.2]))
    assert marginal.started
    th.testing.assert_close(marginal.mean, th.tensor([[0.5, -0.5]]))  # [members, act]
    th.testing.assert_close(marginal.var, th.tensor([[0.1, 0.2]]))


def test_small_variances_survive_large_means():
    marginal = Marginal(1, 0.5)
    marginal.update(th.tensor([1000.0]), th.tensor([1e-6]))
    marginal.update(th.tensor([1000.0]), th.tensor([1e-6]))
    assert marginal.var.item() == pytest.approx(1e-6, rel=1e-3)


@pytest.mark.parametrize("rate", [0.0, 1.5, -0.1])
def test_bad_rate(rate):
    with pytest.raises(ValueError, match="marginal_lr"):
        Marginal(2, rate)
