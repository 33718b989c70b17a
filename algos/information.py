"""The policy's information term and its marginal action distribution (docs/paper.md sections 1-2).

Pure functions over torch tensors, each checked against a closed form in the tests:

- :func:`information` estimates ``I(s, a) = log pi(u|s) - log pi_mu(u)`` at one pre-tanh
  sample ``u``; its expectation under ``pi`` is ``KL(pi(.|s) || pi_mu)``. Both densities are
  over pre-tanh actions, so the tanh Jacobian cancels and is never computed.
- :func:`update_marginal` moves the marginal ``N(mu_hat, sigma_hat^2)`` towards the policy's
  ``N(mu_n, sigma_n^2)`` in the state just visited with rate ``alpha_m``: the exact first two
  moments of the mixture ``alpha_m * new + (1 - alpha_m) * old``.
"""

from __future__ import annotations

import math

import numpy as np
import torch as th

_LOG_2PI = math.log(2.0 * math.pi)


def diag_gaussian_log_prob(u: th.Tensor, mean: th.Tensor, var: th.Tensor) -> th.Tensor:
    """``log N(u; mean, diag(var))`` summed over the last (action) dimension."""
    return -0.5 * (((u - mean) ** 2) / var + th.log(var) + _LOG_2PI).sum(dim=-1)


def information(
    u: th.Tensor, mean: th.Tensor, var: th.Tensor, marginal_mean: th.Tensor, marginal_var: th.Tensor
) -> th.Tensor:
    """Per-sample information ``log pi(u|s) - log pi_mu(u)`` of pre-tanh samples ``u`` (shape ``[batch]``)."""
    return diag_gaussian_log_prob(u, mean, var) - diag_gaussian_log_prob(u, marginal_mean, marginal_var)


def gaussian_kl(mean: th.Tensor, var: th.Tensor, other_mean: th.Tensor, other_var: th.Tensor) -> th.Tensor:
    """Closed-form ``KL(N(mean, var) || N(other_mean, other_var))`` of diagonal Gaussians, summed over dims."""
    return 0.5 * (th.log(other_var / var) + (var + (mean - other_mean) ** 2) / other_var - 1.0).sum(dim=-1)


def update_marginal(
    marginal_mean: th.Tensor, marginal_var: th.Tensor, mean: th.Tensor, var: th.Tensor, rate: float
) -> tuple[th.Tensor, th.Tensor]:
    """One step of the marginal: the mean and variance of ``rate * N(mean, var) + (1 - rate) * marginal``.

    ``sigma_hat_n^2 = a sigma_n^2 + (1 - a) sigma_hat^2 + (a mu_n^2 + (1 - a) mu_hat^2) - mu_hat_n^2``,
    elementwise per action dimension (docs/paper.md section 2).
    """
    new_mean = rate * mean + (1.0 - rate) * marginal_mean
    # The same expression rearranged: the paper's form subtracts two large second moments and
    # loses a small variance to float32 cancellation; this form has no subtraction.
    new_var = rate * var + (1.0 - rate) * marginal_var + rate * (1.0 - rate) * (mean - marginal_mean) ** 2
    return new_mean, new_var


class Marginal:
    """The marginal action distribution: a diagonal Gaussian over pre-tanh actions, per member.

    It holds ``members`` marginals side by side (``mean`` and ``var`` shaped ``[members, action_dim]``,
    ``count`` ``[members]``): one agent is a population of one (``members=1``, the default), the
    population trainer keeps K. Each starts at the first ``(mu, sigma^2)`` it is given (an all-zero
    start would give log density ``-inf``), then follows :func:`update_marginal`. Its tensors
    (``mean``, ``var``, ``count``) are saved and loaded with the model.
    """

    def __init__(
        self,
        action_dim: int,
        rate: float,
        device: th.device | str = "cpu",
        members: int = 1,
        dtype: th.dtype | None = None,
    ) -> None:
        if not 0.0 < rate <= 1.0:
            raise ValueError(f"marginal_lr must be in (0, 1]; got {rate}")
        self.rate = rate
        self.mean = th.zeros((members, action_dim), device=device, dtype=dtype)
        self.var = th.ones((members, action_dim), device=device, dtype=dtype)
        self.count = th.zeros(members, dtype=th.long, device=device)

    @classmethod
    def stack(cls, marginals: list[Marginal], device: th.device | str = "cpu") -> Marginal:
        """The members of several marginals (K agents' one each) as one (each member's values exactly its own)."""
        first = marginals[0]
        out = cls(first.mean.shape[-1], first.rate, device, members=sum(len(m.count) for m in marginals))
        out.mean = th.cat([m.mean for m in marginals]).to(device)
        out.var = th.cat([m.var for m in marginals]).to(device)
        out.count = th.cat([m.count for m in marginals]).to(device)
        return out

    @property
    def started(self) -> bool:
        """Whether every member has seen a state."""
        return bool((self.count > 0).all().item())

    def update(self, mean: th.Tensor, var: th.Tensor) -> None:
        """Fold in the policy's pre-tanh mean and variance in one visited state per member (shaped as ``mean``)."""
        mean, var = mean.detach().reshape(self.mean.shape), var.detach().reshape(self.var.shape)
        started = (self.count > 0).unsqueeze(-1)
        new_mean, new_var = update_marginal(self.mean, self.var, mean, var, self.rate)
        self.mean = th.where(started, new_mean, mean)
        self.var = th.where(started, new_var, var)
        self.count = self.count + 1

    @property
    def std(self) -> th.Tensor:
        return self.var.sqrt()

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The mean and standard deviation as numpy arrays (what exploration from the marginal draws with)."""
        return self.mean.cpu().numpy(), self.std.cpu().numpy()

    def member(self, k: int) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Member ``k``'s ``(mean, var, count)`` as a marginal of one member holds them (copies)."""
        one = slice(k, k + 1)
        return self.mean[one].detach().clone(), self.var[one].detach().clone(), self.count[one].detach().clone()
