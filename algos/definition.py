"""What makes each agent itself, written once for both trainers (docs/agents.md).

An agent of capbench is the regularised actor-critic of :mod:`algos.update` plus a
:class:`Definition`: its **cost** (what the coefficient multiplies), its **action while collecting**
(after the warm-up: a sample from the policy, or MIRL's epsilon-greedy draw from the marginal), the
**marginal** it keeps (or none), its **per-step hook** (MIRL's decay of beta), its coefficient's
budget and its **logged names**. Every method works on tensors with a leading member axis, so the
SB3 classes call them with one member and the population trainer with K; neither trainer branches
on an agent's name. A fourth agent is one more :class:`Definition` (and an SB3 class that returns it
from ``definition``); both trainers then run it.

The three of the paper, each beside its SB3 class:

- :class:`algos.sac.Entropy` (SAC): cost ``log pi(a|s)`` of the squashed sample, coefficient alpha.
- :class:`algos.clac.Information` (CLAC): cost ``I(s, a) = log pi(u|s) - log pi_mu(u)`` against the marginal
  ``pi_mu``, which folds in the policy at every state acted in after the warm-up; coefficient beta.
- :class:`algos.mirl.DecayingInformation` (MIRL): CLAC's cost, beta decaying every step after the warm-up,
  and epsilon-greedy exploration from the marginal.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch as th

from algos.coefficient import Coefficient
from algos.information import Marginal

Noise = Callable[[], th.Tensor]  # standard normal noise from the agent's own generator, on demand
MarginalArrays = tuple[np.ndarray, np.ndarray] | None  # the marginal's mean and std, or none
Rng = np.random.Generator | None  # the agent's exploration generator (MIRL), or none
SQUASH_EPSILON = 1e-6  # SB3's SquashedDiagGaussianDistribution epsilon
LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))


def squashed_log_prob(u: th.Tensor, mean: th.Tensor, std: th.Tensor, actions: th.Tensor) -> th.Tensor:
    """``log pi(tanh(u)|s)`` of a pre-tanh sample, ``[..., batch]``: the arithmetic of SB3's
    ``SquashedDiagGaussianDistribution.log_prob`` (torch's Normal, then the tanh correction), op for op."""
    var = std**2
    log_prob = (-((u - mean) ** 2) / (2 * var) - std.log() - LOG_SQRT_2PI).sum(dim=-1)
    return log_prob - th.sum(th.log(1 - actions**2 + SQUASH_EPSILON), dim=-1)


@dataclass(frozen=True)
class Definition:
    """SAC's definition, and the base of the others: the maximum-entropy agent."""

    #: the names under which the coefficient and the mean cost are logged (``train/<name>``)
    coef_name: ClassVar[str] = "ent_coef"
    cost_name: ClassVar[str | None] = None
    #: whether the agent draws exploratory actions from a numpy generator of its own (MIRL)
    explores_with_rng: ClassVar[bool] = False

    @property
    def marginal_rate(self) -> float | None:
        """The marginal's rate ``alpha_m``, or ``None`` for an agent without a marginal."""
        return None

    def cost(
        self, u: th.Tensor, mean: th.Tensor, std: th.Tensor, actions: th.Tensor, marginal: Marginal | None
    ) -> th.Tensor:
        """The cost ``[..., batch, 1]`` of reparameterised samples ``u`` (pre-tanh) and ``actions = tanh(u)``."""
        return squashed_log_prob(u, mean, std, actions).unsqueeze(-1)

    def observe(self, marginal: Marginal | None, mean: th.Tensor, var: th.Tensor) -> None:
        """Before acting, after the warm-up: the policy's pre-tanh moments in the states about to be acted in,
        ``[n, K, act]``: ``n`` states for each of the ``K`` members (one agent in ``n`` environments is
        ``[n, 1, act]``, a population of K in one environment each ``[1, K, act]``)."""

    def explore(
        self, mean: th.Tensor, log_std: th.Tensor, noise: Noise, marginal: MarginalArrays, rng: Rng
    ) -> np.ndarray:
        """The actions in ``[-1, 1]`` while collecting after the warm-up, ``[n, act]`` for one agent's ``n``
        states: a sample ``tanh(mean + eps * std)``, ``eps = noise()`` from the agent's own generator."""
        return th.tanh(mean + noise() * log_std.exp()).float().cpu().numpy()

    def after_step(self, coefficient: Coefficient, num_timesteps: int, learning_starts: int, steps: int = 1) -> None:
        """After ``steps`` environment steps were collected (one per environment)."""

    def log_names(self) -> dict[str, str]:
        """The logged name of each quantity :func:`algos.update.gradient_step` returns."""
        names = {"coef": self.coef_name, "coef_loss": f"{self.coef_name}_loss"}
        if self.cost_name is not None:
            names["cost"] = self.cost_name
        return names

    def extra_logs(self, marginal: Marginal | None) -> dict[str, th.Tensor]:
        """What it tracks beyond the losses, one value per member (``[K]``; ``[1]`` for one agent)."""
        return {}
