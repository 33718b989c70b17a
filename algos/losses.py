"""The losses of the regularised actor-critic, once, as pure functions (docs/paper.md section 1).

Brax's pattern: every function takes tensors shaped ``[K, batch, 1]`` (a critic's output, a
reward, a cost) for K members on a leading axis (one agent is a population of one, ``K = 1``) and
reduces over the batch only: ``[K]`` out, one loss per member, and summing those gives each member
exactly its own gradient. The coefficient, ``[K, 1, 1]``, broadcasts. SAC's cost is ``log pi(a|s)``,
CLAC's and MIRL's the information ``I(s, a)``; the functions do not care which.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch as th
from torch.nn import functional as F


def batch_mean(x: th.Tensor) -> th.Tensor:
    """The mean over the batch (the last two dimensions of ``[K, batch, 1]``), per member: ``[K]``."""
    return x.mean(dim=(-2, -1))


def min_q(qs: th.Tensor) -> th.Tensor:
    """``min_i Q_i``: ``qs`` holds the critics side by side in its last dimension, ``[..., batch, n_critics]``."""
    return th.min(qs, dim=-1, keepdim=True).values


def soft_value(qs: th.Tensor, coef: th.Tensor, cost: th.Tensor) -> th.Tensor:
    """``min_i Q_i(s, a) - coef * cost(s, a)``: the soft target's bootstrap at ``(s', a')`` with the target
    critics, and the value network's target at ``(s, a)`` with the critics (the v1 form)."""
    return min_q(qs) - coef * cost


def td_target(rewards: th.Tensor, dones: th.Tensor, discounts: th.Tensor | float, bootstrap: th.Tensor) -> th.Tensor:
    """``r + gamma (1 - d) * bootstrap`` (a soft value, or ``V'(s')`` in the v1 form)."""
    return rewards + (1 - dones) * discounts * bootstrap


def critic_loss(qs: Sequence[th.Tensor], target: th.Tensor) -> th.Tensor:
    """``0.5 * sum_i E[(Q_i(s, a) - target)^2]`` over the critics, per member: SB3 SAC's critic loss (its ``train``
    in stable_baselines3/sac/sac.py), so that SAC's update here is SB3's on the same batch (tested)."""
    return 0.5 * sum(regression(q, target) for q in qs)  # type: ignore[return-value]


def value_loss(value: th.Tensor, target: th.Tensor) -> th.Tensor:
    """``0.5 * E[(V(s) - target)^2]``, per member (the v1 form)."""
    return 0.5 * regression(value, target)


def regression(prediction: th.Tensor, target: th.Tensor) -> th.Tensor:
    return batch_mean(F.mse_loss(prediction, target, reduction="none"))


def policy_loss(coef: th.Tensor, cost: th.Tensor, q: th.Tensor) -> th.Tensor:
    """``E[coef * cost(s, a) - min_i Q_i(s, a)]`` at reparameterised ``a ~ pi(.|s)``, per member."""
    return batch_mean(coef * cost - q)


def coefficient_loss(log_coef: th.Tensor, cost: th.Tensor, budget: th.Tensor | float) -> th.Tensor:
    """``-log(coef) * (cost - budget)``, the cost detached, per member: the coefficient grows while the measured
    cost exceeds its budget (CLAC: information above the capacity C; SAC: log pi above -H_target).

    The log of the coefficient multiplies the loss, not the coefficient as in the SAC paper's equation 18: SB3's
    choice, kept so that this loss is SB3's to the bit for SAC (the two have the same fixed point; the
    maintainers' answer in DLR-RM/stable-baselines3#36, and the softlearning authors' in
    rail-berkeley/softlearning#37). The cost is detached so that this loss moves the coefficient only
    (rail-berkeley/softlearning#60, cited in SB3's code)."""
    return -batch_mean(log_coef * (cost - budget).detach())
